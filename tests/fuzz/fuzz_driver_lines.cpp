// The text the live drivers read from serial ports and UDP: every line goes through the NMEA
// decoder (checksum, MRPT's parser, our HDT and date handling) and the IMU line parser. Neither
// may throw or crash; a fix or a sample that comes out must be finite.
#include <cmath>
#include <cstdlib>
#include <string>

#include "gcslam/drivers/imu_csv.hpp"
#include "gcslam/drivers/nmea.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  gcslam::drivers::NmeaDecoder nmea;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(start, end - start);
    if (auto f = nmea.decodeLine(line)) {
      if (!std::isfinite(f->latitude_deg) || !std::isfinite(f->longitude_deg) || !std::isfinite(f->altitude_m) ||
          !f->cov_enu.allFinite())
        std::abort();
    }
    const auto imu = gcslam::drivers::parseImuLine(line, 1);
    if (imu.sample && (!imu.sample->angular_velocity.allFinite() || !imu.sample->specific_force.allFinite()))
      std::abort();
    start = end + 1;
  }
  return 0;
}
