# gcslam::odometry (core, no LCM), gcslam::odometry_node and gcslam-odometry.
find_package(Ceres 2 REQUIRED)
find_package(nanoflann 1.4 REQUIRED)

add_library(gcslam_odometry
  src/features.cpp
  src/local_map.cpp
  src/odometry.cpp
  src/prediction.cpp
  src/preintegration.cpp
  src/registration.cpp)
add_library(gcslam::odometry ALIAS gcslam_odometry)
gcslam_set_target_options(gcslam_odometry)
target_include_directories(gcslam_odometry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gcslam_odometry PUBLIC gcslam::common PRIVATE Ceres::ceres nanoflann::nanoflann Threads::Threads)

add_library(gcslam_odometry_node src/node.cpp)
add_library(gcslam::odometry_node ALIAS gcslam_odometry_node)
gcslam_set_target_options(gcslam_odometry_node)
target_include_directories(gcslam_odometry_node PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                       ${CMAKE_SOURCE_DIR}/modules/runtime/include)
target_link_libraries(gcslam_odometry_node PUBLIC gcslam::odometry gcslam::lcm)

add_executable(gcslam-odometry app/main.cpp)
gcslam_set_target_options(gcslam-odometry)
target_link_libraries(gcslam-odometry PRIVATE gcslam::odometry_node gcslam::runtime CLI11::CLI11)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
