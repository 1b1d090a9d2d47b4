# gcslam::drivers: live sensor input. The core (no LCM) reads Velodyne packets through MRPT's
# CVelodyneScanner, NMEA through CGPSInterface's parser, the IMU line protocol and MRPT's IMU
# drivers, and writes VLP-16 pcaps; gcslam::drivers_node publishes what they read. MRPT's
# hardware drivers are the heaviest part of MRPT: only this module links them.
find_package(mrpt-hwdrivers REQUIRED)

gcslam_add_library(drivers
  SOURCES src/drivers_config.cpp src/imu_csv.cpp src/line_source.cpp src/mrpt_imu.cpp src/nmea.cpp
          src/velodyne.cpp src/velodyne_packets.cpp
  PUBLIC gcslam::common
  PRIVATE gcslam::io mrpt::hwdrivers mrpt::obs)

gcslam_add_library(drivers_node
  SOURCES src/driver_node.cpp
  PUBLIC gcslam::drivers gcslam::lcm
  PRIVATE CLI11::CLI11)

foreach(d velodyne gps imu)
  add_executable(gcslam-driver-${d} app/${d}_main.cpp)
  gcslam_set_target_options(gcslam-driver-${d})
  target_link_libraries(gcslam-driver-${d} PRIVATE gcslam::drivers_node CLI11::CLI11)
endforeach()
add_executable(gcslam-driver-sim app/sim_main.cpp)
gcslam_set_target_options(gcslam-driver-sim)
target_link_libraries(gcslam-driver-sim PRIVATE gcslam::drivers_node gcslam::runtime CLI11::CLI11)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
