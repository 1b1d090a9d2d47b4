#include "gcslam/drivers/driver_node.hpp"

#include <CLI/CLI.hpp>

#include "gcslam/common/stop.hpp"
#include "gcslam/common/validate.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/drivers/line_source.hpp"

namespace gcslam::drivers {

DriverNode::DriverNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const std::string& name)
    : Node(lcm, name, sc.nodeOptions()), channels_(sc.channels) {}

bool DriverNode::publishEvent(SensorEvent e) {
  std::string why = checkUtime(eventUtime(e));
  int64_t removed = 0;
  if (why.empty()) why = checkEvent(e, &removed);
  if (removed > 0) values_["nonfinite_points"] += static_cast<double>(removed);
  if (!why.empty()) {
    ++rejected_[std::string(eventKind(e)) + ": " + why];
    drop(std::string(eventKind(e)) + " rejected: " + why);
    return false;
  }
  std::visit(
      [&](const auto& v) {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, LidarScan>) publish(channels_.lidar, lcm::toLcm(v));
        else if constexpr (std::is_same_v<T, ImuSample>) publish(channels_.imu, lcm::toLcm(v));
        else if constexpr (std::is_same_v<T, GpsFix>) publish(channels_.gps, lcm::toLcm(v));
        else publish(channels_.wheel, lcm::toLcm(v));
      },
      e);
  ++published_;
  maybePublishStatus();
  return true;
}

std::vector<std::pair<std::string, double>> DriverNode::statusValues() const {
  std::vector<std::pair<std::string, double>> v(values_.begin(), values_.end());
  v.emplace_back("published", static_cast<double>(published_));
  for (const auto& [reason, n] : rejected_) v.emplace_back("rejected " + reason, static_cast<double>(n));
  return v;
}

int64_t forEachLine(LineSource& in, DriverNode& node,
                    const std::function<void(const std::string& line, int64_t line_no)>& on_line) {
  int64_t line_no = 0;
  while (!DriverMain::stopRequested()) {
    const auto line = in.next(100);
    if (!line) {
      if (in.finished()) break;
      node.maybePublishStatus();
      continue;
    }
    on_line(*line, ++line_no);
  }
  return line_no;
}

void DriverMain::addOptions(void* cli_app) {
  auto& app = *static_cast<CLI::App*>(cli_app);
  app.add_option("--config", config_path, "the platform's YAML config (drivers section, channels)");
  app.add_option("--lcm-url", lcm_url, "LCM URL (default: runtime.lcm_url of the config)");
  app.add_option("--set", overrides, "override a config value, key=value (repeatable)");
}

void DriverMain::open(const std::string& name) {
  stack = lcm::loadStackConfig(config_path, overrides);
  log::setLevel(stack.runtime.logLevel());
  if (lcm_url.empty()) lcm_url = stack.runtime.lcm_url;
  lcm = std::make_unique<::lcm::LCM>(lcm_url);
  if (!lcm->good()) throw std::runtime_error("cannot open LCM " + lcm_url);
  stop::onSignals();
  GCSLAM_INFO(name, "publishing on " << lcm_url);
}

bool DriverMain::stopRequested() { return stop::requested(); }

}  // namespace gcslam::drivers
