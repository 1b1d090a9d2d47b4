// Figures of a live (multi-process) run from what gcslam launch left in its run folder
// (bench/live_stack.sh makes one): end-to-end latency from a scan's arrival to its GCSLAM_POSE,
// messages lost between the sensors and the stack, and CPU and memory per process.
//
// Latency: lcm-logger stamps every event with its own arrival time, so a scan's GCSLAM_LIDAR
// and the GCSLAM_POSE with the same utime, both seen by the logger, give arrival-to-pose on
// one clock (the logger's receive path is the same as the modules'). Lost messages: what
// gcslam-driver-sim (or gcslam-player) says it published per channel, against what the logger recorded and what
// the odometry counted in (its last GCSLAM_STATUS).
// Usage: bench_live RUN_DIR
#include <lcm/lcm-cpp.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <vector>

#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/pose_t.hpp"
#include "gcslam/status2_t.hpp"

namespace fs = std::filesystem;

namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p / 100.0 * (v.size() - 1) + 0.5));
  return v[i];
}

std::string readAll(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// What lcm-logger recorded: events per channel, the latency of every scan to its pose, and each
/// module's last status.
struct Recording {
  std::map<std::string, int64_t> events;
  std::vector<double> latency_ms, after_sweep_ms;
  std::vector<double> latency_at_s;  ///< [s] when each latency_ms scan arrived, from the first scan
  /// From the scan's stamp on the source's clock (the stamps offset by the smallest arrival minus
  /// stamp: the scan that came most on time), to its pose; and how late each scan arrived.
  std::vector<double> from_stamp_ms, arrived_late_ms;
  size_t scans = 0;
  std::map<std::string, gcslam::status2_t> last_status;
};

Recording readRecording(::lcm::LogFile& log, double speed) {
  Recording r;
  std::map<int64_t, int64_t> scan_arrival;  // scan utime -> logger time
  std::map<int64_t, double> sweep_us;       // scan utime -> its sweep duration
  std::vector<std::pair<int64_t, int64_t>> poses;  // (scan utime, logger time of its pose)
  while (const ::lcm::LogEvent* e = log.readNextEvent()) {
    ++r.events[e->channel];
    if (e->channel == "GCSLAM_LIDAR") {
      gcslam::lidar_scan_t m;
      if (m.decode(e->data, 0, e->datalen) >= 0) {
        scan_arrival[m.utime] = e->timestamp;
        sweep_us[m.utime] = m.sweep_duration * 1e6;
      }
    } else if (e->channel == "GCSLAM_POSE") {
      gcslam::pose_t m;
      if (m.decode(e->data, 0, e->datalen) < 0) continue;
      const auto it = scan_arrival.find(m.utime);
      if (it != scan_arrival.end()) {
        poses.emplace_back(m.utime, e->timestamp);
        r.latency_ms.push_back((e->timestamp - it->second) * 1e-3);
        r.latency_at_s.push_back((it->second - scan_arrival.begin()->second) * 1e-6);
        r.after_sweep_ms.push_back((e->timestamp - it->second - sweep_us[m.utime]) * 1e-3);
      }
    } else if (e->channel == "GCSLAM_STATUS") {
      gcslam::status2_t m;
      if (m.decode(e->data, 0, e->datalen) >= 0) r.last_status[m.module] = m;
    }
  }
  r.scans = scan_arrival.size();
  if (scan_arrival.empty()) return r;
  // At --speed s the source's clock runs s times the stamps' (0: as fast as it can, no clock).
  if (speed <= 0) return r;
  const int64_t u0 = scan_arrival.begin()->first;
  auto due = [&](int64_t utime) { return static_cast<double>(utime - u0) / speed; };
  double offset = INFINITY;
  for (const auto& [utime, at] : scan_arrival) offset = std::min(offset, static_cast<double>(at) - due(utime));
  for (const auto& [utime, at] : scan_arrival) r.arrived_late_ms.push_back((static_cast<double>(at) - due(utime) - offset) * 1e-3);
  for (const auto& [utime, at] : poses) r.from_stamp_ms.push_back((static_cast<double>(at) - due(utime) - offset) * 1e-3);
  return r;
}

void printLatency(const Recording& r) {
  std::printf("end-to-end latency, scan arrival -> its GCSLAM_POSE (%zu scans with a pose of %zu recorded):\n",
              r.latency_ms.size(), r.scans);
  std::printf("  median %.1f ms, p90 %.1f ms, p99 %.1f ms, max %.1f ms\n", percentile(r.latency_ms, 50),
              percentile(r.latency_ms, 90), percentile(r.latency_ms, 99), percentile(r.latency_ms, 100));
  // The simulated sensors publish a scan at its stamp, the start of its sweep; the odometry
  // de-skews with the IMU up to the sweep's end, which arrives a sweep later. A real sensor
  // sends the scan when its sweep ends: from then on the latency is this.
  std::printf("  of which waiting for the sweep's end; from the sweep's end: median %.1f ms, p99 %.1f ms, max %.1f ms\n",
              percentile(r.after_sweep_ms, 50), percentile(r.after_sweep_ms, 99), percentile(r.after_sweep_ms, 100));
  // Where the tail is: the start (the first keyframes), a loop's rebuild, or spread over the run.
  std::vector<size_t> order(r.latency_ms.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return r.latency_ms[a] > r.latency_ms[b]; });
  // A source that publishes a scan late (decoding it) makes arrival-to-pose look shorter.
  if (r.from_stamp_ms.empty()) std::printf("  (the source played as fast as it could: no clock to measure from the stamps)\n");
  else std::printf("  from the scan's stamp (on the source's clock, set by the scan that came most on time): median %.1f ms, "
              "p99 %.1f ms, max %.1f ms; the scans came late by median %.1f ms, p99 %.1f ms\n",
              percentile(r.from_stamp_ms, 50), percentile(r.from_stamp_ms, 99), percentile(r.from_stamp_ms, 100),
              percentile(r.arrived_late_ms, 50), percentile(r.arrived_late_ms, 99));
  std::vector<double> settled;  // a start-up transient (the first keyframes, caches) apart
  for (size_t i = 0; i < r.latency_ms.size(); ++i)
    if (r.latency_at_s[i] >= 1.0) settled.push_back(r.latency_ms[i]);
  std::printf("  from 1 s after the first scan on (%zu scans): median %.1f ms, p99 %.1f ms, max %.1f ms\n", settled.size(),
              percentile(settled, 50), percentile(settled, 99), percentile(settled, 100));
  std::printf("  the slowest:");
  for (size_t k = 0; k < std::min<size_t>(5, order.size()); ++k)
    std::printf(" %.0f ms at %.1f s%s", r.latency_ms[order[k]], r.latency_at_s[order[k]], k + 1 < 5 ? "," : "");
  std::printf("\n\n");
}

/// The player's --speed from launch.json (1 without a player: the sensors' own clock).
double playerSpeed(const fs::path& launch_json) {
  if (!fs::exists(launch_json)) return 1;
  const auto j = nlohmann::json::parse(readAll(launch_json));
  for (const auto& p : j.value("processes", nlohmann::json::array())) {
    if (p.value("name", "") != "player") continue;
    const auto argv = p.value("argv", std::vector<std::string>{});
    for (size_t i = 0; i + 1 < argv.size(); ++i)
      if (argv[i] == "--speed") return std::stod(argv[i + 1]);
  }
  return 1;
}

/// What the source published per channel: gcslam-driver-sim's last line, or gcslam-player's
/// (gcslam launch --input).
std::map<std::string, int64_t> published(const fs::path& run) {
  std::map<std::string, int64_t> sent;
  const fs::path driver_log = fs::exists(run / "driver-sim.log") ? run / "driver-sim.log" : run / "player.log";
  const std::string text = readAll(driver_log);
  const std::regex kv("(GCSLAM_[A-Z_]+)=([0-9]+)");
  const size_t at = text.rfind("published ");
  if (at == std::string::npos) return sent;
  const std::string tail = text.substr(at);
  for (std::sregex_iterator it(tail.begin(), tail.end(), kv), end; it != end; ++it) sent[(*it)[1]] = std::stoll((*it)[2]);
  return sent;
}

void printLost(const Recording& r, const std::map<std::string, int64_t>& sent) {
  std::printf("messages per input channel: published by the sensors / recorded by lcm-logger / lost\n");
  for (const auto& [ch, n] : sent) {
    const int64_t got = r.events.count(ch) ? r.events.at(ch) : 0;
    std::printf("  %-16s %8lld %8lld %6lld\n", ch.c_str(), static_cast<long long>(n), static_cast<long long>(got),
                static_cast<long long>(n - got));
  }
  if (sent.empty()) std::printf("  (no driver-sim.log or player.log with per-channel counts)\n");
  if (const auto it = r.last_status.find("odometry"); it != r.last_status.end()) {
    const auto& o = it->second;
    int64_t expected = 0;
    for (const char* ch : {"GCSLAM_LIDAR", "GCSLAM_IMU", "GCSLAM_WHEEL"})
      if (sent.count(ch)) expected += sent.at(ch);
    std::printf("  odometry counted in %lld of %lld LiDAR+IMU+wheel messages: %lld lost, %lld dropped as invalid\n",
                static_cast<long long>(o.messages_in), static_cast<long long>(expected),
                static_cast<long long>(expected - o.messages_in), static_cast<long long>(o.drops));
  }
}

void printModules(const Recording& r) {
  std::printf("\nper module (last GCSLAM_STATUS): in, out, dropped, errors, handler p50 / p99 ms\n");
  for (const auto& [name, m] : r.last_status)
    std::printf("  %-16s %8lld %8lld %6lld %6lld  %8.2f %8.2f\n", name.c_str(), static_cast<long long>(m.messages_in),
                static_cast<long long>(m.messages_out), static_cast<long long>(m.drops),
                static_cast<long long>(m.errors), m.latency_p50_ms, m.latency_p99_ms);
}

double value(const gcslam::status2_t& m, const std::string& name) {
  for (int i = 0; i < m.num_values; ++i)
    if (m.names[i] == name) return m.values[i];
  return NAN;
}

/// Overload: how far behind its input each module fell (the wait in LCM's queue of what it
/// handled: the longest, and at its last status, which says whether it caught up), what it
/// skipped as late or missed, and the rebuilds the mapping held back.
void printBehind(const Recording& r) {
  std::printf("\nbehind the input (last GCSLAM_STATUS): longest wait s, last wait s, late scans skipped, keyframes "
              "missed, mapping rebuild behind s\n");
  for (const auto& [name, m] : r.last_status) {
    const double longest = value(m, "behind_max_s");
    if (std::isnan(longest)) continue;
    std::printf("  %-16s %8.2f %8.2f %8.0f %8.0f %8.2f\n", name.c_str(), longest, value(m, "behind_s"),
                value(m, "late_skipped"), value(m, "keyframes_missed"), value(m, "rebuild_behind_s"));
  }
}

void printResources(const fs::path& resources_json) {
  if (!fs::exists(resources_json)) return;
  const auto res = nlohmann::json::parse(readAll(resources_json));
  std::printf("\nper process (launch's /proc samples): CPU %% of one core, peak RSS MiB, mean RSS MiB, restarts\n");
  for (const auto& [name, r] : res.items())
    std::printf("  %-16s %6.1f %8.1f %8.1f %3d\n", name.c_str(), r.value("cpu_percent", 0.0),
                r.value("peak_rss_mib", 0.0), r.value("mean_rss_mib", 0.0), r.value("restarts", 0));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: bench_live RUN_DIR (a gcslam launch run folder recorded with --record)\n");
    return 1;
  }
  const fs::path run = argv[1];
  ::lcm::LogFile log((run / "run.lcmlog").string(), "r");
  if (!log.good()) {
    std::fprintf(stderr, "bench_live: cannot read %s\n", (run / "run.lcmlog").c_str());
    return 1;
  }
  const double speed = playerSpeed(run / "launch.json");
  const Recording r = readRecording(log, speed);
  std::printf("run %s\n\n", run.c_str());
  printLatency(r);
  printLost(r, published(run));
  printModules(r);
  printBehind(r);
  printResources(run / "resources.json");
  return 0;
}
