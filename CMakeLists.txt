cmake_minimum_required(VERSION 3.22)
project(gcslam VERSION 0.1.0 LANGUAGES C CXX)

option(GCSLAM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GCSLAM_BUILD_BENCH "Build the benchmark programs under bench/" ON)
option(GCSLAM_WERROR "Treat compiler warnings as errors" OFF)
option(GCSLAM_FUZZ "Build the parsers' fuzz harnesses with libFuzzer, ASan and UBSan (clang; scripts/fuzz)" OFF)

if(GCSLAM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "GCSLAM_FUZZ needs clang (CC=clang-14 CXX=clang++-14): libFuzzer is clang's")
  endif()
  # Every target instrumented for coverage and checked by the sanitizers; only the harnesses
  # link libFuzzer's main (tests/fuzz).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(GcslamOptions)
include(GcslamLcm)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(mrpt-maps REQUIRED)
find_package(mrpt-obs REQUIRED)
find_package(mrpt-poses REQUIRED)
find_package(mrpt-io REQUIRED)
find_package(mrpt-serialization REQUIRED)
find_package(mrpt-containers REQUIRED)
find_package(mrpt-topography REQUIRED)
find_package(mrpt-system REQUIRED)
find_package(LibLZMA REQUIRED)
find_package(ZLIB REQUIRED)
# libyaml: the strict check of config files before MRPT's reader sees them (common/src/config.cpp).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBYAML REQUIRED IMPORTED_TARGET yaml-0.1)
# ROS 2 bags (issue 29): sqlite3 storage, zstd and lz4 compressed MCAP chunks and bags.
find_package(SQLite3 REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
include(GcslamRosbag)

if(GCSLAM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Real recordings used by tests and benchmarks: never copied into the tree (see README).
set(GCSLAM_DATA_DIR_DEFAULT "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH
    "Default location of the shared real data; GCSLAM_DATA_DIR overrides it at run time")

add_subdirectory(lcmtypes)
add_subdirectory(common)
add_subdirectory(lcm)
add_subdirectory(modules/io)
add_subdirectory(modules/eval)
add_subdirectory(modules/simulator)
add_subdirectory(modules/odometry)
add_subdirectory(modules/gravity)
add_subdirectory(modules/scancontext)
add_subdirectory(modules/graph)
add_subdirectory(modules/mapping)
add_subdirectory(modules/runtime)
add_subdirectory(modules/drivers)
add_subdirectory(modules/view)
add_subdirectory(examples/planner_client)
# Every module folder is in: the list of modules that each process accepts as config sections.
gcslam_write_stack_modules()

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(GCSLAM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
