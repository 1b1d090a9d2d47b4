#include "gcslam/common/types.hpp"

namespace gcslam {

const char* toString(FixType t) {
  switch (t) {
    case FixType::None: return "none";
    case FixType::Single: return "single";
    case FixType::Dgps: return "dgps";
    case FixType::Float: return "float";
    case FixType::Fixed: return "fixed";
  }
  return "unknown";
}

int64_t eventUtime(const SensorEvent& e) {
  return std::visit([](const auto& m) { return m.utime; }, e);
}

const char* eventKind(const SensorEvent& e) {
  struct Kind {
    const char* operator()(const LidarScan&) const { return "lidar"; }
    const char* operator()(const ImuSample&) const { return "imu"; }
    const char* operator()(const WheelOdom&) const { return "wheel"; }
    const char* operator()(const GpsFix&) const { return "gps"; }
  };
  return std::visit(Kind{}, e);
}

double fixTypeSigmaM(FixType t) {
  switch (t) {
    case FixType::Fixed: return 0.02;
    case FixType::Float: return 0.3;
    case FixType::Dgps: return 1.0;
    case FixType::Single: return 3.0;
    case FixType::None: return 100.0;
  }
  return 100.0;
}

}  // namespace gcslam
