#include "gcslam/runtime/launch.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstring>
#include <ctime>
#include <thread>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/eval/resources.hpp"
#include "gcslam/runtime/modules.hpp"
#include "gcslam/common/stack_config.hpp"

namespace gcslam::runtime {
namespace fs = std::filesystem;

namespace {

constexpr auto kStopGrace = std::chrono::seconds(5);            ///< from SIGINT to SIGKILL
constexpr auto kReceiversHeadStart = std::chrono::milliseconds(500);  ///< before the source starts
constexpr auto kSupervisePeriod = std::chrono::milliseconds(50);
constexpr auto kResourceSamplePeriod = std::chrono::milliseconds(500);

volatile sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

struct Child {
  std::string name;
  std::vector<std::string> argv;
  fs::path log;
  bool is_source = false;  ///< replay or player: its end ends the launch
  pid_t pid = -1;
  bool running = false;
  int status = 0;
  // Resources from /proc while it ran (the last sample before it exited).
  std::chrono::steady_clock::time_point started{};
  eval::ProcSample last{};
  double rss_sum = 0;
  int64_t samples = 0;
};

void sampleChildren(std::vector<Child>& children) {
  for (auto& c : children) {
    if (!c.running) continue;
    if (const auto s = eval::sampleProcess(c.pid)) {
      c.last = *s;
      c.rss_sum += s->rss_mib;
      ++c.samples;
    }
  }
}

pid_t spawn(Child& c) {
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) {
    // Own process group, so that a terminal's Ctrl-C reaches only the launcher, which then
    // stops the children in order.
    ::setpgid(0, 0);
    const int fd = ::open(c.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, STDOUT_FILENO);
      ::dup2(fd, STDERR_FILENO);
      ::close(fd);
    }
    std::vector<char*> args;
    for (auto& a : c.argv) args.push_back(a.data());
    args.push_back(nullptr);
    ::execvp(args[0], args.data());
    std::fprintf(stderr, "cannot execute %s: %s\n", args[0], std::strerror(errno));
    ::_exit(127);
  }
  c.pid = pid;
  c.running = true;
  c.started = std::chrono::steady_clock::now();
  return pid;
}

void reap(std::vector<Child>& children) {
  for (auto& c : children) {
    if (!c.running) continue;
    int st = 0;
    if (::waitpid(c.pid, &st, WNOHANG) == c.pid) {
      c.running = false;
      c.status = st;
    }
  }
}

bool anyRunning(const std::vector<Child>& children) {
  for (const auto& c : children)
    if (c.running) return true;
  return false;
}

void stopAll(std::vector<Child>& children) {
  for (auto& c : children)
    if (c.running) ::kill(c.pid, SIGINT);
  const auto deadline = std::chrono::steady_clock::now() + kStopGrace;
  while (anyRunning(children) && std::chrono::steady_clock::now() < deadline) {
    reap(children);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  for (auto& c : children)
    if (c.running) {
      GCSLAM_WARN("launch", c.name << " did not stop within " << kStopGrace.count() << " s after SIGINT: killed");
      ::kill(c.pid, SIGKILL);
    }
  while (anyRunning(children)) {
    reap(children);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

std::string describeStatus(int st) {
  if (WIFEXITED(st)) return "exit code " + std::to_string(WEXITSTATUS(st));
  if (WIFSIGNALED(st)) return std::string("signal ") + strsignal(WTERMSIG(st));
  return "unknown status";
}

bool cleanExit(int st) {
  if (WIFEXITED(st)) return WEXITSTATUS(st) == 0;
  // Stopped by our own SIGINT or SIGTERM: clean.
  return WIFSIGNALED(st) && (WTERMSIG(st) == SIGINT || WTERMSIG(st) == SIGTERM);
}

std::string localRunName() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%d-%H%M%S", std::localtime(&t));
  return buf;
}


/// The processes of a launch, receivers first: lcm-logger, one per module, then the source.
std::vector<Child> planChildren(const LaunchOptions& o, const std::vector<std::string>& modules,
                                const std::string& url, const fs::path& dir, const fs::path& cfg_used) {
  std::vector<Child> children;
  if (o.record) {
    const fs::path log = dir / "run.lcmlog";
    children.push_back({"lcm-logger",
                        {"lcm-logger", "--lcm-url=" + url, "-f", "-q", log.string()},
                        dir / "lcm-logger.log"});
  }
  for (const auto& m : modules) {
    const fs::path exe = o.bin_dir / ("gcslam-" + m);
    children.push_back({m,
                        {exe.string(), "--config", cfg_used.string(), "--lcm-url", url, "--out", dir.string()},
                        dir / (m + ".log")});
  }
  if (!o.replay.empty()) {
    if (!fs::exists(o.replay)) throw std::runtime_error("replay log " + o.replay + " does not exist");
    children.push_back({"lcm-logplayer",
                        {"lcm-logplayer", "--lcm-url=" + url, "-s", std::to_string(o.speed),
                         o.replay},
                        dir / "lcm-logplayer.log", true});
  }
  if (!o.input.empty()) {
    const fs::path exe = o.bin_dir / "gcslam-player";
    children.push_back({"player",
                        {exe.string(), o.input, "--config", cfg_used.string(), "--lcm-url", url,
                         "--speed", std::to_string(o.speed)},
                        dir / "player.log", true});
  }
  return children;
}

/// Starts the receivers, gives them time to subscribe, then the source; writes launch.json.
void startAll(std::vector<Child>& children, const std::string& run, const std::string& url,
              const fs::path& dir) {
  auto start = [&](bool sources) {
    for (auto& c : children) {
      if (c.is_source != sources) continue;
      spawn(c);
      GCSLAM_INFO("launch", "started " << c.name << " (pid " << c.pid << "), log " << c.log.string());
    }
  };
  start(false);
  std::this_thread::sleep_for(kReceiversHeadStart);
  start(true);
  nlohmann::ordered_json manifest;
  manifest["run"] = run;
  manifest["lcm_url"] = url;
  for (const auto& c : children)
    manifest["processes"].push_back({{"name", c.name}, {"pid", c.pid}, {"argv", c.argv},
                                     {"log", c.log.string()}});
  writeFileAtomic(dir / "launch.json", manifest.dump(2) + "\n");
}

struct Outcome {
  int rc = 0;
  std::string reason;
};

/// Waits until a signal, a failed process, or `linger_s` after the source ended cleanly.
Outcome supervise(std::vector<Child>& children, double linger_s) {
  std::chrono::steady_clock::time_point source_done{};
  bool source_finished = false;
  auto last_sample = std::chrono::steady_clock::now();
  while (true) {
    std::this_thread::sleep_for(kSupervisePeriod);
    if (std::chrono::steady_clock::now() - last_sample > kResourceSamplePeriod) {
      sampleChildren(children);
      last_sample = std::chrono::steady_clock::now();
    }
    reap(children);
    if (g_stop) return {0, "interrupted"};
    bool failed = false;
    for (const auto& c : children) {
      if (c.running) continue;
      if (c.is_source && cleanExit(c.status)) {
        if (!source_finished) {
          source_finished = true;
          source_done = std::chrono::steady_clock::now();
          GCSLAM_INFO("launch", c.name << " finished; stopping in " << linger_s << " s");
        }
        continue;
      }
      GCSLAM_ERROR("launch", c.name << " stopped unexpectedly (" << describeStatus(c.status)
                                    << "); see " << c.log.string());
      failed = true;
    }
    if (failed) return {1, "a process failed"};
    if (source_finished &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - source_done).count() >= linger_s)
      return {0, "source finished"};
  }
}

/// resources.json: per process, from the /proc samples taken while it ran.
void writeResources(const std::vector<Child>& children, std::chrono::steady_clock::time_point stop_time,
                    const fs::path& dir) {
  nlohmann::ordered_json res;
  for (const auto& c : children) {
    eval::Resources r;
    r.wall_s = std::chrono::duration<double>(stop_time - c.started).count();
    r.user_s = c.last.user_s;
    r.sys_s = c.last.sys_s;
    r.cpu_percent = r.wall_s > 0 ? 100.0 * (r.user_s + r.sys_s) / r.wall_s : 0;
    r.peak_rss_mib = c.last.peak_rss_mib;
    r.mean_rss_mib = c.samples ? c.rss_sum / c.samples : 0;
    r.samples = c.samples;
    res[c.name] = eval::toJson(r);
  }
  writeFileAtomic(dir / "resources.json", res.dump(2) + "\n");
}

}  // namespace

int launch(const LaunchOptions& o) {
  const StackConfig sc = loadStackConfig(o.config, o.overrides);
  const std::string url = o.lcm_url.empty() ? sc.runtime.lcm_url : o.lcm_url;
  const std::vector<std::string> modules = o.modules_given ? o.modules : sc.modules;
  for (const auto& m : modules) findModule(m);
  if (!o.replay.empty() && !o.input.empty())
    throw std::runtime_error("--replay and --input are exclusive: give one source");
  if (modules.empty() && o.replay.empty() && o.input.empty() && !o.record)
    throw std::runtime_error("nothing to launch: no modules configured, and no --replay, "
                             "--input or --record");

  const std::string run = o.run_name.empty() ? localRunName() : o.run_name;
  const fs::path dir = o.logs_dir / run;
  fs::create_directories(dir);
  const fs::path cfg_used = dir / "config_used.yaml";
  writeFileAtomic(cfg_used, sc.config.toYaml());
  std::vector<Child> children = planChildren(o, modules, url, dir, cfg_used);

  struct sigaction sa {};
  sa.sa_handler = onSignal;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  g_stop = 0;
  startAll(children, run, url, dir);
  Outcome outcome = supervise(children, o.linger_s);
  sampleChildren(children);
  const auto stop_time = std::chrono::steady_clock::now();
  stopAll(children);
  writeResources(children, stop_time, dir);
  for (const auto& c : children)
    if (!cleanExit(c.status)) {
      GCSLAM_WARN("launch", c.name << " ended with " << describeStatus(c.status) << "; see "
                                   << c.log.string());
      outcome.rc = 1;
    }
  GCSLAM_INFO("launch", "stopped (" << outcome.reason << "); logs in " << dir.string());
  return outcome.rc;
}

}  // namespace gcslam::runtime
