# gcslam::eval: trajectory metrics, resources, plots, reports. No LCM.
gcslam_add_library(eval
  SOURCES src/evaluation.cpp src/metrics.cpp src/plots.cpp src/report.cpp src/resources.cpp
          src/significance.cpp
  PUBLIC gcslam::common nlohmann_json::nlohmann_json)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
