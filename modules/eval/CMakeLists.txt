# gcslam::eval: trajectory metrics, resources, plots, reports. No LCM.
add_library(gcslam_eval
  src/evaluation.cpp
  src/metrics.cpp
  src/plots.cpp
  src/report.cpp
  src/resources.cpp
  src/significance.cpp)
add_library(gcslam::eval ALIAS gcslam_eval)
gcslam_set_target_options(gcslam_eval)
target_include_directories(gcslam_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gcslam_eval PUBLIC gcslam::common nlohmann_json::nlohmann_json)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
