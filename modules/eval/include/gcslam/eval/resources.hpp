#pragma once
// CPU and memory of a process from /proc (Linux): CPU use = (user + sys) / wall.
#include <sys/types.h>

#include <chrono>
#include <nlohmann/json_fwd.hpp>
#include <optional>

namespace gcslam::eval {

struct ProcSample {
  double user_s = 0, sys_s = 0;  ///< [s] CPU time so far
  double rss_mib = 0;            ///< [MiB] resident now
  double peak_rss_mib = 0;       ///< [MiB] VmHWM, the peak so far
};
/// Reads /proc/<pid>/stat and /proc/<pid>/status; nullopt if the process is gone.
std::optional<ProcSample> sampleProcess(pid_t pid);

struct Resources {
  double wall_s = 0, user_s = 0, sys_s = 0;
  double cpu_percent = 0;  ///< (user + sys) / wall x 100; 200 % = both cores busy
  double peak_rss_mib = 0, mean_rss_mib = 0;
  int64_t samples = 0;
};
nlohmann::ordered_json toJson(const Resources& r);

/// Samples one process (default: this one) while it runs.
class ResourceMonitor {
 public:
  explicit ResourceMonitor(pid_t pid = 0);  ///< 0: this process
  void sample();                             ///< cheap: two small /proc reads
  Resources finish();                        ///< takes a last sample

 private:
  pid_t pid_;
  std::chrono::steady_clock::time_point start_;
  ProcSample first_{}, last_{};
  bool have_first_ = false;
  double rss_sum_ = 0;
  int64_t n_ = 0;
};

}  // namespace gcslam::eval
