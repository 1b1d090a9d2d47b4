// KITTI's parsers (io/kitti.hpp): the first byte picks one of scan .bin (with the time and ring
// assignment that follows), OXTS record, calibration and timestamps.
#include <sstream>
#include <stdexcept>

#include "gcslam/common/elevation.hpp"
#include "gcslam/io/kitti.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  std::istringstream in(text);
  try {
    switch (data[0] % 4) {
      case 0: {
        auto pts = gcslam::io::parseKittiScan(data + 1, size - 1, "scan.bin");
        gcslam::io::kittiPointTimesAndRings(pts, 0.1f);
        gcslam::raiseElevation(pts, 0.0036);
        break;
      }
      case 1: (void)gcslam::io::checkOxts(gcslam::io::parseOxtsRecord(in, 1, "oxts.txt")); break;
      case 2: (void)gcslam::io::parseImuToVelo(in, "calib_imu_to_velo.txt"); break;
      default: (void)gcslam::io::parseKittiTimestamps(in, "timestamps.txt"); break;
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
