# gcslam::io: rawlog reader/writer and dataset importers. No LCM.
gcslam_add_library(io
  SOURCES src/import.cpp src/kitti.cpp src/rawlog.cpp src/rosbag.cpp
  PUBLIC gcslam::common
  PRIVATE mrpt::maps mrpt::obs mrpt::io mrpt::serialization mrpt::poses LibLZMA::LibLZMA ZLIB::ZLIB
          gcslam_rosbag_deps)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
