# gcslam::io: rawlog reader/writer and dataset importers. No LCM.
gcslam_add_library(io
  SOURCES src/cdr.cpp src/import.cpp src/kitti.cpp src/pointcloud.cpp src/rawlog.cpp src/ros2_mcap.cpp
          src/read_ahead.cpp src/ros2_messages.cpp src/ros2_sqlite.cpp src/ros2bag.cpp src/rosbag.cpp
  PUBLIC gcslam::common
  PRIVATE mrpt::maps mrpt::obs mrpt::io mrpt::serialization mrpt::poses mrpt::containers LibLZMA::LibLZMA ZLIB::ZLIB
          gcslam_rosbag_deps SQLite::SQLite3 PkgConfig::ZSTD PkgConfig::LZ4)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
