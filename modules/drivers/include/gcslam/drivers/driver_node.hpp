#pragma once
// The LCM side shared by the drivers: a sensor event is checked (the same content checks as
// every recorded input, common/validate.hpp), encoded and published on its input channel, and
// counted; what was dropped and why goes on GCSLAM_STATUS with the driver's own figures.
#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/common/types.hpp"

namespace gcslam::drivers {

class DriverNode : public lcm::Node {
 public:
  DriverNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const std::string& name);
  /// Checks and publishes; false (and counted by reason) if the event failed its checks.
  bool publishEvent(SensorEvent e);
  /// A figure of the driver for its status (name with its unit suffix).
  void setValue(const std::string& name, double v) { values_[name] = v; }
  std::vector<std::pair<std::string, double>> statusValues() const override;
  int64_t published() const { return published_; }

 private:
  const lcm::Channels channels_;
  std::map<std::string, double> values_;
  std::map<std::string, int64_t> rejected_;
  int64_t published_ = 0;
};

class LineSource;

/// The loop of a line-protocol driver: reads `in` to its end or a stop request, calling
/// `on_line(line, line_no)` for each line (numbered from 1); while no line arrives the node's
/// status still goes out on its period. Returns the number of lines read.
int64_t forEachLine(LineSource& in, DriverNode& node,
                    const std::function<void(const std::string& line, int64_t line_no)>& on_line);

/// What every driver's main shares: --config, --lcm-url, --set; the stack config loaded; LCM
/// opened; SIGINT and SIGTERM setting `stopRequested()`.
struct DriverMain {
  std::string config_path, lcm_url;
  std::vector<std::string> overrides;
  /// Adds the shared options to a CLI11 app (declared as void* to keep CLI11 out of here).
  void addOptions(void* cli_app);
  /// Loads the config and opens LCM; throws with the reason.
  void open(const std::string& name);
  static bool stopRequested();
  lcm::StackConfig stack;
  std::unique_ptr<::lcm::LCM> lcm;
};

}  // namespace gcslam::drivers
