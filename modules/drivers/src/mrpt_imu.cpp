#include "gcslam/drivers/mrpt_imu.hpp"

#include <mrpt/config/CConfigFile.h>
#include <mrpt/hwdrivers/CGenericSensor.h>
#include <mrpt/hwdrivers/registerAllClasses.h>
#include <mrpt/obs/CObservationIMU.h>

#include <filesystem>
#include <set>
#include <stdexcept>

#include "gcslam/common/log.hpp"
#include "gcslam/io/mrpt_convert.hpp"

namespace gcslam::drivers {

MrptImuSource::MrptImuSource(const std::string& sensor_class, const std::string& ini_file,
                             const std::string& ini_section) {
  // Of MRPT's IMU classes, Debian's MRPT 2.5.8 has one that works without a vendor SDK: the
  // Xsens MTi family (MRPT bundles Xsens' public device library). CIMUIntersense is compiled
  // out (BUILD_INTERSENSE=OFF: its constructor throws) and CGyroKVHDSP3000 is a single-axis
  // gyro (and crashes without a port); neither gives a 6-axis sample (docs/DECISIONS.md 67).
  static const std::set<std::string> kSupported = {"CIMUXSens_MT4"};
  if (!kSupported.count(sensor_class))
    throw std::runtime_error("MRPT IMU class '" + sensor_class +
                             "' is not supported: this MRPT build drives 6-axis IMUs with CIMUXSens_MT4 "
                             "(Xsens MTi) only; bridge any other IMU with the IMU line protocol");
  mrpt::hwdrivers::registerAllClasses_mrpt_hwdrivers();
  if (!std::filesystem::exists(ini_file)) throw std::runtime_error("MRPT sensor config " + ini_file + " does not exist");
  try {
    sensor_.reset(mrpt::hwdrivers::CGenericSensor::createSensor(sensor_class));
  } catch (const std::exception& e) {
    throw std::runtime_error(sensor_class + ": " + log::conciseMrptError(e.what()));
  }
  if (!sensor_) throw std::runtime_error("MRPT has no sensor class '" + sensor_class + "'");
  try {
    mrpt::config::CConfigFile cfg(ini_file);
    if (!cfg.sectionExists(ini_section))
      throw std::runtime_error("no section [" + ini_section + "] in " + ini_file);
    sensor_->loadConfig(cfg, ini_section);
    sensor_->initialize();
  } catch (const std::exception& e) {
    throw std::runtime_error(sensor_class + " (" + ini_file + " [" + ini_section +
                             "]): " + log::conciseMrptError(e.what()));
  }
}

MrptImuSource::~MrptImuSource() = default;

std::optional<ImuSample> MrptImuSource::next() {
  if (queue_.empty()) {
    sensor_->doProcess();
    for (auto& [t, obj] : sensor_->getObservations()) {
      const auto imu = std::dynamic_pointer_cast<mrpt::obs::CObservationIMU>(obj);
      std::optional<ImuSample> s = imu ? io::sampleFromImu(*imu) : std::nullopt;
      if (s) queue_.push_back(*s);
      else ++skipped_;
    }
  }
  if (queue_.empty()) return std::nullopt;
  ImuSample s = queue_.front();
  queue_.pop_front();
  return s;
}

}  // namespace gcslam::drivers
