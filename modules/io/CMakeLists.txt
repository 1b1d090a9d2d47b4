# gcslam::io: rawlog reader/writer and dataset importers. No LCM.
add_library(gcslam_io
  src/import.cpp
  src/kitti.cpp
  src/rawlog.cpp
  src/rosbag.cpp)
add_library(gcslam::io ALIAS gcslam_io)
gcslam_set_target_options(gcslam_io)
target_include_directories(gcslam_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gcslam_io
  PUBLIC gcslam::common
  PRIVATE mrpt::maps mrpt::obs mrpt::io mrpt::serialization mrpt::poses LibLZMA::LibLZMA ZLIB::ZLIB
          gcslam_rosbag_deps)

add_executable(gcslam-player app/player_main.cpp)
gcslam_set_target_options(gcslam-player)
target_link_libraries(gcslam-player PRIVATE gcslam::runtime CLI11::CLI11)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
