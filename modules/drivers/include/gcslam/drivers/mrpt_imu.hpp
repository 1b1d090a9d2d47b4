#pragma once
// The IMUs MRPT's hardware drivers read without a vendor SDK in Debian's build: the Xsens MTi
// family (CIMUXSens_MT4), configured by an MRPT INI section, polled with
// CGenericSensor::doProcess(). Observations other than 6-axis IMU samples are counted and
// skipped. No LCM.
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "gcslam/common/types.hpp"

namespace mrpt::hwdrivers {
class CGenericSensor;
}

namespace gcslam::drivers {

class MrptImuSource {
 public:
  /// Creates `sensor_class`, loads `ini_section` of `ini_file` and initialises the device;
  /// throws std::runtime_error with MRPT's reason (unknown class, missing device, ...).
  MrptImuSource(const std::string& sensor_class, const std::string& ini_file, const std::string& ini_section);
  ~MrptImuSource();
  /// The next sample, or nullopt when the device has none yet.
  std::optional<ImuSample> next();
  int64_t skipped() const { return skipped_; }  ///< observations that were not 6-axis samples

 private:
  std::shared_ptr<mrpt::hwdrivers::CGenericSensor> sensor_;
  std::deque<ImuSample> queue_;
  int64_t skipped_ = 0;
};

}  // namespace gcslam::drivers
