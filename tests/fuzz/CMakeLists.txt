# Fuzz harnesses of every parser (docs/BENCHMARKS.md, "Hardening"). With GCSLAM_FUZZ (clang,
# libFuzzer, ASan and UBSan: scripts/fuzz) each runs as a fuzzer; in the normal build each is a
# plain program that replays its seeds and the committed regression inputs (tests/fuzz/regressions).
set(harnesses lcm_log lcm_decode rawlog kitti rosbag mcap ros2_sqlite cdr config trajectory driver_lines checkpoint)
set(libs_lcm_log gcslam::common)
set(libs_lcm_decode gcslam::lcm)
set(libs_rawlog gcslam::io)
set(libs_kitti gcslam::io)
set(libs_rosbag gcslam::io gcslam_rosbag_deps)
set(libs_mcap gcslam::io)
set(libs_ros2_sqlite gcslam::io)
set(libs_cdr gcslam::io)
set(libs_config gcslam::lcm)
set(libs_trajectory gcslam::eval)
set(libs_driver_lines gcslam::drivers)
set(libs_checkpoint gcslam::odometry gcslam::gravity gcslam::scancontext gcslam::mapping gcslam::run_cut)

set(GCSLAM_FUZZ_SECONDS 20 CACHE STRING "seconds of fuzzing per harness in the fuzz build's tests")

add_executable(gcslam-fuzz-seeds fuzz_seeds.cpp ${CMAKE_SOURCE_DIR}/lcm/tests/fixture_messages.cpp)
gcslam_set_target_options(gcslam-fuzz-seeds)
target_include_directories(gcslam-fuzz-seeds PRIVATE ${CMAKE_SOURCE_DIR}/lcm/tests)
target_compile_definitions(gcslam-fuzz-seeds PRIVATE GCSLAM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(gcslam-fuzz-seeds PRIVATE gcslam::io gcslam::lcm gcslam::drivers gcslam_rosbag_deps gcslam_ros2_bag_writer
                      gcslam::odometry gcslam::gravity gcslam::scancontext gcslam::mapping gcslam::run_cut)

set(seeds ${CMAKE_BINARY_DIR}/fuzz/seeds)
add_test(NAME FuzzSeeds COMMAND gcslam-fuzz-seeds ${seeds} ${GCSLAM_DATA_DIR_DEFAULT})
set_tests_properties(FuzzSeeds PROPERTIES FIXTURES_SETUP fuzz_seeds LABELS fuzz)

add_custom_target(gcslam_fuzzers)
add_dependencies(gcslam_fuzzers gcslam-fuzz-seeds)
foreach(h ${harnesses})
  if(GCSLAM_FUZZ)
    add_executable(fuzz_${h} fuzz_${h}.cpp)
    target_link_options(fuzz_${h} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(fuzz_${h} fuzz_${h}.cpp fuzz_main.cpp)
  endif()
  gcslam_set_target_options(fuzz_${h})
  target_link_libraries(fuzz_${h} PRIVATE ${libs_${h}})
  add_dependencies(gcslam_fuzzers fuzz_${h})
  set(regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${h})
  # What libFuzzer saves (crash-*, leak-*, oom-*, timeout-*) goes into the build tree, never
  # into the working directory of ctest or the source tree.
  set(artifacts ${CMAKE_BINARY_DIR}/fuzz/artifacts/${h}/)
  if(GCSLAM_FUZZ AND h STREQUAL "rawlog")
    # The rawlog harness reaches two open bugs inside MRPT within seconds (tests/fuzz/open):
    # the suite replays its seeds and regression inputs; scripts/fuzz fuzzes it.
    file(MAKE_DIRECTORY ${regressions} ${artifacts})
    add_test(NAME Fuzz.${h} COMMAND fuzz_${h} -runs=0 -rss_limit_mb=2048 -artifact_prefix=${artifacts}
                                    ${seeds}/${h} ${regressions})
  elseif(GCSLAM_FUZZ)
    # A short bounded run from the seeds and the regression inputs; new inputs go to the
    # build's own corpus folder, never into the tree.
    set(corpus ${CMAKE_BINARY_DIR}/fuzz/corpus/${h})
    file(MAKE_DIRECTORY ${corpus} ${regressions} ${artifacts})
    add_test(NAME Fuzz.${h}
             COMMAND fuzz_${h} -max_total_time=${GCSLAM_FUZZ_SECONDS} -timeout=20 -rss_limit_mb=2048
                     -max_len=65536 -print_final_stats=1 -artifact_prefix=${artifacts}
                     ${corpus} ${seeds}/${h} ${regressions})
  else()
    add_test(NAME FuzzRegressions.${h} COMMAND fuzz_${h} ${regressions} ${seeds}/${h})
  endif()
endforeach()
foreach(h ${harnesses})
  if(GCSLAM_FUZZ)
    set_tests_properties(Fuzz.${h} PROPERTIES FIXTURES_REQUIRED fuzz_seeds LABELS fuzz TIMEOUT 600
                         ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1;LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
  else()
    set_tests_properties(FuzzRegressions.${h} PROPERTIES FIXTURES_REQUIRED fuzz_seeds LABELS fuzz)
  endif()
endforeach()
if(NOT GCSLAM_FUZZ)
  # A replay that found nothing to replay fails (fuzz_main.cpp): checked once on a path that
  # does not exist, so a FuzzRegressions test cannot pass by running nothing.
  add_test(NAME FuzzRegressions.FailWhenNothingRan COMMAND fuzz_config ${CMAKE_BINARY_DIR}/fuzz/no-such-folder)
  set_tests_properties(FuzzRegressions.FailWhenNothingRan PROPERTIES WILL_FAIL TRUE LABELS fuzz)
endif()
