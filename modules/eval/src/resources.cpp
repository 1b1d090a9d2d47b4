#include "gcslam/eval/resources.hpp"

#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace gcslam::eval {

std::optional<ProcSample> sampleProcess(pid_t pid) {
  const std::string base = "/proc/" + (pid == 0 ? std::string("self") : std::to_string(pid));
  std::ifstream stat(base + "/stat");
  std::string line;
  if (!stat || !std::getline(stat, line)) return std::nullopt;
  // Fields after the command name in parentheses (which may contain spaces): utime is the 14th
  // field of the line, stime the 15th (proc(5)).
  const auto close = line.rfind(')');
  if (close == std::string::npos) return std::nullopt;
  std::istringstream ss(line.substr(close + 2));
  std::string f;
  unsigned long long ut = 0, st = 0;
  for (int i = 3; i <= 15 && ss >> f; ++i) {
    if (i == 14) ut = std::stoull(f);
    if (i == 15) st = std::stoull(f);
  }
  const double tick = static_cast<double>(::sysconf(_SC_CLK_TCK));
  ProcSample s;
  s.user_s = ut / tick;
  s.sys_s = st / tick;
  std::ifstream status(base + "/status");
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) s.rss_mib = std::stod(line.substr(6)) / 1024.0;
    if (line.rfind("VmHWM:", 0) == 0) s.peak_rss_mib = std::stod(line.substr(6)) / 1024.0;
  }
  return s;
}

nlohmann::ordered_json toJson(const Resources& r) {
  return {{"wall_s", r.wall_s},           {"user_s", r.user_s},
          {"sys_s", r.sys_s},             {"cpu_percent", r.cpu_percent},
          {"peak_rss_mib", r.peak_rss_mib}, {"mean_rss_mib", r.mean_rss_mib},
          {"samples", r.samples}};
}

ResourceMonitor::ResourceMonitor(pid_t pid) : pid_(pid), start_(std::chrono::steady_clock::now()) {
  sample();
}

void ResourceMonitor::sample() {
  const auto s = sampleProcess(pid_);
  if (!s) return;
  if (!have_first_) {
    first_ = *s;
    have_first_ = true;
  }
  last_ = *s;
  rss_sum_ += s->rss_mib;
  ++n_;
}

Resources ResourceMonitor::finish() {
  sample();
  Resources r;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  // For this process the CPU time since start; a child is measured from its own start.
  const bool self = pid_ == 0;
  r.user_s = last_.user_s - (self ? first_.user_s : 0);
  r.sys_s = last_.sys_s - (self ? first_.sys_s : 0);
  r.cpu_percent = r.wall_s > 0 ? 100.0 * (r.user_s + r.sys_s) / r.wall_s : 0;
  r.peak_rss_mib = last_.peak_rss_mib;
  r.mean_rss_mib = n_ ? rss_sum_ / n_ : 0;
  r.samples = n_;
  return r;
}

}  // namespace gcslam::eval
