#include "gcslam/runtime/session.hpp"
#include "gcslam/runtime/launch.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <optional>
#include <cstring>
#include <ctime>
#include <thread>
#include <utility>

#include "gcslam/common/checkpoint.hpp"
#include "gcslam/common/cli.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/eval/resources.hpp"
#include "gcslam/runtime/modules.hpp"
#include "gcslam/runtime/recorder.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/lcm/node.hpp"
#include "gcslam/drivers/drivers_config.hpp"

namespace gcslam::runtime {
namespace fs = std::filesystem;

namespace {

constexpr double kStopGraceS = 5;  ///< [s] from SIGINT to SIGKILL for sources and the logger
constexpr auto kReceiversHeadStart = std::chrono::milliseconds(500);  ///< before the source starts
constexpr auto kSupervisePeriod = std::chrono::milliseconds(50);
constexpr auto kResourceSamplePeriod = std::chrono::milliseconds(500);
constexpr double kFirstBackoffS = 0.5;  ///< restart delay after the first crash, doubled after each
constexpr double kMaxBackoffS = 8.0;
/// A process that ran this long since its last start gets its backoff reset.
constexpr double kStableAfterS = 30.0;
/// [s] on --resume, how long the source waits for every module to say where it resumes from
constexpr double kResumeWaitS = 20.0;

volatile sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

/// What a process is to the launch: sources feed the stack (their end ends the launch and they
/// stop first), modules process, the logger records (it stops last).
enum class Role { Logger, Module, Source };

struct Child {
  std::string name;
  std::vector<std::string> argv;
  fs::path log;
  Role role = Role::Module;
  /// Restarted when it crashes: modules, drivers and the logger. A replay source is not (it
  /// would replay from the start).
  bool restartable = true;
  int nice = 0;  ///< niceness it runs at (runtime.backend_nice for deferrable modules)
  pid_t pid = -1;
  bool running = false;
  bool finished = false;  ///< a source that ended cleanly
  int status = 0;
  int restarts = 0;         ///< over the whole launch
  int quick_crashes = 0;    ///< in a row, each within kStableAfterS of its start
  double backoff_s = kFirstBackoffS;
  std::optional<std::chrono::steady_clock::time_point> restart_at;
  // Resources from /proc while it ran (the last sample before it exited).
  std::chrono::steady_clock::time_point started{}, first_started{};
  eval::ProcSample last{};
  double rss_sum = 0;
  int64_t samples = 0;
};

/// The launcher on GCSLAM_STATUS (module "launch"): per process whether it runs and how often it
/// was restarted.
class LaunchStatus : public lcm::Node {
 public:
  LaunchStatus(::lcm::LCM& lcm, const lcm::StackConfig& sc, const std::vector<Child>& children)
      : Node(lcm, "launch", sc.nodeOptions()), children_(children) {}
  std::vector<std::pair<std::string, double>> statusValues() const override {
    std::vector<std::pair<std::string, double>> v;
    double restarts = 0, running = 0;
    for (const auto& c : children_) {
      restarts += c.restarts;
      running += c.running ? 1 : 0;
      v.emplace_back("restarts " + c.name, c.restarts);
    }
    v.emplace(v.begin(), "processes_running", running);
    v.emplace(v.begin(), "restarts", restarts);
    return v;
  }

 private:
  const std::vector<Child>& children_;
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
  const pid_t launcher = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) {
    // Own process group, so that a terminal's Ctrl-C reaches only the launcher, which then
    // stops the children in order.
    ::setpgid(0, 0);
    // A launcher that dies (SIGKILL, a crash) leaves no orphan: the child gets SIGTERM, saves what
    // it holds and exits. Had the launcher died before this line, the child is already an orphan.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != launcher) ::_exit(1);
    // A restarted process appends to its log: what it printed before the crash stays.
    const int fd = ::open(c.log.c_str(), O_WRONLY | O_CREAT | (c.restarts > 0 ? O_APPEND : O_TRUNC), 0644);
    if (fd >= 0) {
      ::dup2(fd, STDOUT_FILENO);
      ::dup2(fd, STDERR_FILENO);
      ::close(fd);
    }
    if (c.nice > 0) {
      errno = 0;
      if (::nice(c.nice) == -1 && errno != 0)
        std::fprintf(stderr, "gcslam launch: cannot lower %s's priority (nice %d): %s\n", c.name.c_str(), c.nice,
                     std::strerror(errno));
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
  if (c.restarts == 0) c.first_started = c.started;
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

bool anyRunning(const std::vector<Child>& children, std::optional<Role> role = std::nullopt) {
  for (const auto& c : children)
    if (c.running && (!role || c.role == *role)) return true;
  return false;
}

/// SIGINT to every running process of `role`; SIGKILL to those still running after `grace_s`.
void stopRole(std::vector<Child>& children, Role role, double grace_s) {
  for (auto& c : children)
    if (c.running && c.role == role) ::kill(c.pid, SIGINT);
  const auto t0 = std::chrono::steady_clock::now();
  const auto deadline = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                 std::chrono::duration<double>(grace_s));
  auto next_note = t0 + std::chrono::seconds(5);
  while (anyRunning(children, role) && std::chrono::steady_clock::now() < deadline) {
    reap(children);
    if (std::chrono::steady_clock::now() > next_note) {
      // Modules write their outputs on SIGINT (the final maps can take a while): say who.
      for (const auto& c : children)
        if (c.running && c.role == role)
          GCSLAM_INFO("launch", "waiting for " << c.name << " to save its outputs ("
                                               << static_cast<int>(std::chrono::duration<double>(
                                                      std::chrono::steady_clock::now() - t0).count())
                                               << " of at most " << grace_s << " s)");
      next_note += std::chrono::seconds(10);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  for (auto& c : children)
    if (c.running && c.role == role) {
      GCSLAM_WARN("launch", c.name << " did not stop within " << grace_s << " s after SIGINT: killed");
      ::kill(c.pid, SIGKILL);
    }
  while (anyRunning(children, role)) {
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

/// Whether the supervisor starts a process again after a crash (a replaying source is not: it
/// would replay from the start).
enum class Restart { OnCrash, Never };

Child makeChild(std::string name, std::vector<std::string> argv, fs::path log, Role role,
                Restart restart = Restart::OnCrash) {
  Child c;
  c.name = std::move(name);
  c.argv = std::move(argv);
  c.log = std::move(log);
  c.role = role;
  c.restartable = restart == Restart::OnCrash;
  return c;
}

/// The processes of a launch, receivers first: lcm-logger, one per module, then the sources.
std::vector<Child> planChildren(const LaunchOptions& o, const std::vector<std::string>& modules,
                                const std::vector<std::string>& drivers, const std::string& url,
                                const fs::path& dir, const fs::path& cfg_used, const std::string& session,
                                int backend_nice) {
  std::vector<Child> children;
  if (o.record) {
    const fs::path log = dir / "run.lcmlog";
    // -f: a new run's log replaces an old one; a restarted logger, or one of a resumed launch,
    // appends (-a, see supervise).
    children.push_back(makeChild("lcm-logger",
                        {"lcm-logger", "--lcm-url=" + url, o.resume ? "-a" : "-f", "-q", log.string()},
                        dir / "lcm-logger.log", Role::Logger));
  }
  for (const auto& m : modules) {
    const fs::path exe = o.bin_dir / ("gcslam-" + m);
    children.push_back(makeChild(m,
                        {exe.string(), "--config", cfg_used.string(), "--lcm-url", url, "--out", dir.string(),
                         "--session", session},
                        dir / (m + ".log"), Role::Module));
    if (findModule(m).deferrable) children.back().nice = backend_nice;
  }
  for (const auto& d : drivers) {
    const fs::path exe = o.bin_dir / ("gcslam-driver-" + d);
    children.push_back(makeChild("driver-" + d,
                        {exe.string(), "--config", cfg_used.string(), "--lcm-url", url},
                        dir / ("driver-" + d + ".log"), Role::Source));
  }
  if (!o.replay.empty()) {
    if (!fs::exists(o.replay)) throw std::runtime_error("replay log " + o.replay + " does not exist");
    children.push_back(makeChild("lcm-logplayer",
                        {"lcm-logplayer", "--lcm-url=" + url, "-s", std::to_string(o.speed),
                         o.replay},
                        dir / "lcm-logplayer.log", Role::Source, Restart::Never));
  }
  if (!o.input.empty()) {
    const fs::path exe = o.bin_dir / "gcslam-player";
    children.push_back(makeChild("player",
                        {exe.string(), o.input, "--config", cfg_used.string(), "--lcm-url", url,
                         "--speed", std::to_string(o.speed), "--no-progress"},
                        dir / "player.log", Role::Source, Restart::Never));
  }
  return children;
}

/// What the launch is: its folder, bus, session and source, for launch.json.
struct Run {
  std::string name, url, session, input, replay;
  fs::path dir;
  lcm::RuntimeParams runtime;
};

void writeManifest(const std::vector<Child>& children, const Run& run) {
  nlohmann::ordered_json manifest;
  manifest["run"] = run.name;
  manifest["pid"] = ::getpid();  // the launcher
  manifest["lcm_url"] = run.url;
  manifest["session"] = run.session;
  manifest["input"] = run.input;
  manifest["replay"] = run.replay;
  for (const auto& c : children)
    manifest["processes"].push_back({{"name", c.name}, {"pid", c.pid}, {"argv", c.argv},
                                     {"log", c.log.string()}, {"restarts", c.restarts}, {"nice", c.nice}});
  writeFileAtomic(run.dir / "launch.json", manifest.dump(2) + "\n");
}

/// The launcher's ear on the bus: its status and what the modules publish, for the run folder's
/// outputs. Without a bus (no multicast route) the launch still runs, without them.
struct Bus {
  std::unique_ptr<::lcm::LCM> lcm;
  std::unique_ptr<LaunchStatus> status;
  std::unique_ptr<Recorder> recorder;
  /// Handles what arrived for up to `wait` (sleeps when there is no bus).
  void poll(std::chrono::milliseconds wait) {
    if (!lcm) {
      std::this_thread::sleep_for(wait);
      return;
    }
    const auto until = std::chrono::steady_clock::now() + wait;
    for (auto now = std::chrono::steady_clock::now(); now < until; now = std::chrono::steady_clock::now()) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - now).count();
      if (lcm->handleTimeout(static_cast<int>(std::max<int64_t>(1, left))) <= 0) break;
    }
  }
};

/// On --resume: the modules say on GCSLAM_STATUS where their checkpoints leave off
/// (resume_utime); the player starts at the oldest of these, and what a module saw already it
/// drops. Returns 0 when no module resumed (the player starts at the beginning).
int64_t resumePoint(const std::vector<Child>& children, Bus& bus) {
  if (!bus.recorder) return 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto reported = [&] {
    for (const auto& c : children)
      if (c.role == Role::Module && !bus.recorder->statuses().count(c.name)) return false;
    return true;
  };
  while (!reported() && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < kResumeWaitS)
    bus.poll(kSupervisePeriod);
  int64_t from = INT64_MAX;
  for (const auto& c : children) {
    if (c.role != Role::Module) continue;
    const auto it = bus.recorder->statuses().find(c.name);
    if (it == bus.recorder->statuses().end()) {
      GCSLAM_WARN("launch", c.name << " did not report within " << kResumeWaitS << " s; the source starts without it");
      continue;
    }
    for (const auto& [name, value] : it->second.values)
      if (name == "resume_utime") from = std::min(from, static_cast<int64_t>(value));
  }
  return from == INT64_MAX ? 0 : from;
}

/// Starts the receivers, gives them time to subscribe, then the sources (a resumed player from
/// where the modules' checkpoints leave off).
void startAll(std::vector<Child>& children, const LaunchOptions& o, Bus& bus) {
  auto start = [&](auto wanted) {
    for (auto& c : children) {
      if (!wanted(c.role)) continue;
      spawn(c);
      GCSLAM_INFO("launch", "started " << c.name << " (pid " << c.pid << "), log " << c.log.string());
    }
  };
  start([](Role r) { return r != Role::Source; });  // the logger and the modules
  bus.poll(kReceiversHeadStart);
  if (o.resume) {
    const int64_t from = resumePoint(children, bus);
    for (auto& c : children)
      if (c.name == "player" && from > 0) {
        c.argv.insert(c.argv.end(), {"--start-utime", std::to_string(from)});
        GCSLAM_INFO("launch", "the player starts at utime " << from << ", where the modules' checkpoints leave off");
      }
  }
  start([](Role r) { return r == Role::Source; });
}

struct Outcome {
  int rc = 0;
  std::string reason;
};

/// `--map-mode extend`, after a launch that read its whole source: the map and the session merged
/// into DIR/extended (session.hpp extendMap). False, and said, when it could not be.
bool extendLaunched(const lcm::RuntimeParams& runtime, const fs::path& dir) {
  try {
    extendMap(runtime, dir);
    return true;
  } catch (const std::exception& e) {
    GCSLAM_WARN("launch", e.what());
    return false;
  }
}

/// The run folder's trajectory.tum (the best trajectory: the graph's path, else the corrected
/// poses, else the odometry), pose.tum, odometry.tum and status.json, from what the modules
/// published; `complete` only at the clean end of every source.
void writeOutputs(const std::vector<Child>& children, const Run& run, const Recorder& rec,
                  const std::vector<std::string>& modules, bool resumed, bool complete, const std::string& stopped) {
  const auto [source, traj] = rec.trajectory();
  if (traj) writeTum(run.dir / "trajectory.tum", *traj);
  if (!rec.poses().empty()) writeTum(run.dir / "pose.tum", posesInMapFrame(run.runtime, rec));
  if (!rec.odometry().empty()) writeTum(run.dir / "odometry.tum", rec.odometry());
  nlohmann::ordered_json st;
  st["launch"]["run"] = run.name;
  st["launch"]["session"] = run.session;
  st["launch"]["resumed"] = resumed;
  for (const auto& c : children) st["launch"]["restarts"][c.name] = c.restarts;
  st["modules"] = modulesJson(modules, rec);
  if (!run.runtime.map.empty()) st["session"] = sessionJson(run.runtime, rec);
  // Live figures gcslam run leaves out of its status.json: the handlers' time per message.
  for (const auto& name : modules)
    if (const auto it = rec.statuses().find(name); it != rec.statuses().end() && st["modules"].contains(name))
      st["modules"][name]["latency_ms"] = {{"mean", it->second.latency_mean_ms},
                                           {"p50", it->second.latency_p50_ms},
                                           {"p99", it->second.latency_p99_ms},
                                           {"max", it->second.latency_max_ms}};
  st["trajectory"] = {{"source", source}, {"poses", traj ? traj->size() : 0}};
  st["complete"] = complete;
  if (!stopped.empty()) st["stopped"] = stopped;
  writeFileAtomic(run.dir / "status.json", st.dump(2) + "\n");
}

/// Watches the processes until a signal, a process that failed for good, or `linger_s` after
/// every source ended cleanly. A crashed restartable process is started again after its
/// backoff (0.5 s, doubled per crash up to 8 s), at most `max_restarts` times in a row; a
/// process that ran 30 s before it crashed starts the count and the backoff afresh. A module
/// that refuses to go on (exit 4: a checkpoint it cannot resume from, a gap it cannot bridge)
/// is not restarted: the launch fails, naming it. `tick` runs about every `outputs_period_s`.
Outcome supervise(std::vector<Child>& children, const LaunchOptions& o, const Run& run, Bus& bus,
                  const std::function<void()>& tick) {
  std::chrono::steady_clock::time_point sources_done{};
  bool sources_finished = false;
  const bool have_sources = std::any_of(children.begin(), children.end(),
                                        [](const Child& c) { return c.role == Role::Source; });
  auto last_sample = std::chrono::steady_clock::now(), last_tick = last_sample;
  while (true) {
    bus.poll(kSupervisePeriod);
    const auto now = std::chrono::steady_clock::now();
    if (now - last_sample > kResourceSamplePeriod) {
      sampleChildren(children);
      last_sample = now;
    }
    if (std::chrono::duration<double>(now - last_tick).count() >= o.outputs_period_s) {
      tick();
      last_tick = now;
    }
    reap(children);
    if (bus.status) bus.status->maybePublishStatus();
    if (g_stop) return {0, "interrupted"};
    for (auto& c : children) {
      if (c.running || c.finished || c.restart_at) continue;
      if (c.role == Role::Source && cleanExit(c.status)) {
        c.finished = true;
        GCSLAM_INFO("launch", c.name << " finished");
        continue;
      }
      GCSLAM_ERROR("launch", c.name << " stopped unexpectedly (" << describeStatus(c.status)
                                    << "); see " << c.log.string());
      if (!c.restartable) return {1, c.name + " failed"};
      if (c.role == Role::Module && WIFEXITED(c.status) && WEXITSTATUS(c.status) == cli::kExitRefused)
        return {1, c.name + " refused to go on (exit 4, the reason is in " + c.log.string() + ")"};
      // A process that ran a while before it crashed starts a new count: a rare crash on a long
      // drive is restarted every time, a crash loop fails the launch.
      if (std::chrono::duration<double>(now - c.started).count() > kStableAfterS) {
        c.backoff_s = kFirstBackoffS;
        c.quick_crashes = 0;
      }
      if (c.quick_crashes >= o.max_restarts)
        return {1, c.name + " failed " + std::to_string(c.quick_crashes + 1) + " times"};
      ++c.quick_crashes;
      c.restart_at = now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                               std::chrono::duration<double>(c.backoff_s));
      GCSLAM_WARN("launch", "restarting " << c.name << " in " << c.backoff_s << " s (restart "
                                          << c.quick_crashes << " of at most " << o.max_restarts << " in a row)");
      c.backoff_s = std::min(kMaxBackoffS, 2 * c.backoff_s);
    }
    for (auto& c : children)
      if (c.restart_at && now >= *c.restart_at) {
        c.restart_at.reset();
        ++c.restarts;
        if (c.role == Role::Logger) std::replace(c.argv.begin(), c.argv.end(), std::string("-f"), std::string("-a"));
        spawn(c);
        GCSLAM_WARN("launch", "restarted " << c.name << " (pid " << c.pid << ", restart " << c.restarts << ")");
        writeManifest(children, run);
        if (bus.status) bus.status->publishStatus();
      }
    if (have_sources && !sources_finished &&
        std::all_of(children.begin(), children.end(),
                    [](const Child& c) { return c.role != Role::Source || c.finished; })) {
      sources_finished = true;
      sources_done = now;
      GCSLAM_INFO("launch", "every source finished; stopping in " << o.linger_s << " s");
    }
    if (sources_finished && std::chrono::duration<double>(now - sources_done).count() >= o.linger_s)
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
    res[c.name]["restarts"] = c.restarts;
  }
  writeFileAtomic(dir / "resources.json", res.dump(2) + "\n");
}

/// Throws std::runtime_error naming the option that is wrong.
void checkOptions(const LaunchOptions& o, const std::vector<std::string>& modules,
                  const std::vector<std::string>& drivers) {
  for (const auto& m : modules) findModule(m);
  for (const auto& d : drivers)
    if (std::find(drivers::driverNames().begin(), drivers::driverNames().end(), d) == drivers::driverNames().end())
      throw std::runtime_error("--drivers: '" + d + "' is not a driver (velodyne, gps, imu, sim)");
  if (!o.replay.empty() && !o.input.empty())
    throw std::runtime_error("--replay and --input are exclusive: give one source");
  if (modules.empty() && drivers.empty() && o.replay.empty() && o.input.empty() && !o.record)
    throw std::runtime_error("nothing to launch: no modules or drivers configured, and no --replay, "
                             "--input or --record");
  if (o.max_restarts < 0) throw std::runtime_error("--max-restarts must be >= 0");
  if (!(o.stop_timeout_s > 0)) throw std::runtime_error("--stop-timeout must be > 0 seconds");
  if (!(o.linger_s >= 0)) throw std::runtime_error("--linger must be >= 0 seconds");
}

/// In order: the sources stop first; the modules get `linger` seconds to work through what is
/// queued (after a source's own end the linger has passed already); then the modules stop and
/// save their outputs; the logger stops last, having recorded their final status.
void stopInOrder(std::vector<Child>& children, const LaunchOptions& o, const Outcome& outcome, Bus& bus) {
  for (auto& c : children) c.restart_at.reset();
  stopRole(children, Role::Source, kStopGraceS);
  if (outcome.reason == "interrupted" && anyRunning(children, Role::Module)) {
    GCSLAM_INFO("launch", "sources stopped; modules drain for " << o.linger_s << " s");
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                              std::chrono::duration<double>(o.linger_s));
    while (std::chrono::steady_clock::now() < until && anyRunning(children, Role::Module)) {
      reap(children);
      bus.poll(kSupervisePeriod);
    }
  }
  stopRole(children, Role::Module, o.stop_timeout_s);
  bus.poll(std::chrono::milliseconds(300));  // the modules' last path and status
  if (bus.status) bus.status->publishStatus();
  stopRole(children, Role::Logger, kStopGraceS);
}

/// True if the run folder's checkpoint folder holds anything but its session file.
bool holdsCheckpoints(const fs::path& ckdir) {
  if (!fs::is_directory(ckdir)) return false;
  for (const auto& e : fs::directory_iterator(ckdir))
    if (e.path() != checkpoint::sessionFile(ckdir)) return true;
  return false;
}

/// The run's session: on --resume the folder's, else a new one. A folder holding the
/// checkpoints of a run that did not finish is refused unless --resume or --fresh says what to
/// do with them.
std::string prepareSession(const LaunchOptions& o, const fs::path& dir) {
  const fs::path ckdir = lcm::checkpointDir(dir);
  if (o.resume) {
    if (!fs::is_directory(dir)) throw std::runtime_error("--resume " + dir.string() + ": no such run folder");
    const auto session = checkpoint::readSession(ckdir);
    if (!session || !holdsCheckpoints(ckdir))
      throw std::runtime_error("--resume " + dir.string() + ": no checkpoint to resume from in " + ckdir.string() +
                               " (a launch that finished removes its checkpoints)");
    return *session;
  }
  if (holdsCheckpoints(ckdir)) {
    if (!o.fresh) {
      const auto session = checkpoint::readSession(ckdir);
      throw std::runtime_error(dir.string() + " holds the checkpoints of a launch that did not finish (session " +
                               session.value_or("unknown") + "): --resume continues it, --fresh discards them, "
                               "or give another --run-name");
    }
    GCSLAM_INFO("launch", "--fresh: the checkpoints in " << ckdir.string() << " discarded");
  }
  fs::remove_all(ckdir);
  const std::string session = checkpoint::newSessionId();
  checkpoint::writeSession(ckdir, session);
  return session;
}

/// On --resume, what the earlier launch wrote as it went: its corrected poses and odometry.
void preloadOutputs(const fs::path& dir, Recorder& rec) {
  auto read = [&](const char* name) {
    const fs::path p = dir / name;
    try {
      return fs::exists(p) ? readTum(p) : std::vector<StampedPose>{};
    } catch (const std::exception& e) {
      GCSLAM_WARN("launch", "the earlier " << p.string() << " is not readable (" << e.what() << "): not kept");
      return std::vector<StampedPose>{};
    }
  };
  rec.preload(read("odometry.tum"), read("pose.tum"));
}

}  // namespace

/// The launcher's own status and ear on the bus; without a bus (no multicast route) it still
/// runs, without the run folder's trajectory and status.
Bus openBus(const std::string& url, const lcm::StackConfig& sc, const std::vector<Child>& children, bool resume,
            const fs::path& dir) {
  Bus bus;
  bus.lcm = std::make_unique<::lcm::LCM>(url);
  if (bus.lcm->good()) {
    bus.status = std::make_unique<LaunchStatus>(*bus.lcm, sc, children);
    bus.recorder = std::make_unique<Recorder>(*bus.lcm, sc.channels, "launch");
    if (resume) preloadOutputs(dir, *bus.recorder);
  } else {
    GCSLAM_WARN("launch", "cannot open LCM " << url << ": no launch status on " << sc.channels.status
                                             << ", no trajectory.tum or status.json");
    bus.lcm.reset();
  }
  return bus;
}

int launch(const LaunchOptions& given) {
  LaunchOptions o = given;
  if (o.resume && o.fresh) throw std::runtime_error("--resume and --fresh are exclusive");
  const std::string run = o.run_name.empty() ? localRunName() : o.run_name;
  const fs::path dir = o.logs_dir / run;
  if (o.resume && o.input.empty() && o.replay.empty() && fs::exists(dir / "launch.json")) {
    // The source of the launch being resumed, unless another is given.
    const auto manifest = nlohmann::json::parse(readFile(dir / "launch.json"));
    o.input = manifest.value("input", "");
    o.replay = manifest.value("replay", "");
  }
  const lcm::StackConfig sc = lcm::loadStackConfig(o.config, o.overrides);
  const std::string url = o.lcm_url.empty() ? sc.runtime.lcm_url : o.lcm_url;
  const std::vector<std::string> modules = o.modules_given ? o.modules : sc.modules;
  std::vector<std::string> drivers =
      o.drivers_given ? o.drivers : drivers::DriversParams::fromYaml(sc.config.section("drivers")).start;
  checkOptions(o, modules, drivers);
  checkMapPrior(sc, modules);

  fs::create_directories(dir);
  const std::string session = prepareSession(o, dir);
  const fs::path cfg_used = dir / "config_used.yaml";
  writeFileAtomic(cfg_used, sc.config.toYaml());
  std::vector<Child> children = planChildren(o, modules, drivers, url, dir, cfg_used, session,
                                               sc.runtime.backend_nice);
  const Run r{run, url, session, o.input, o.replay, dir, sc.runtime};

  Bus bus = openBus(url, sc, children, o.resume, dir);
  int64_t written = -1;
  bool failing = false;  // warned once while the outputs cannot be written (a full disk)
  auto writeSoFar = [&](bool complete, const std::string& stopped) {
    if (!bus.recorder) return;
    try {
      writeOutputs(children, r, *bus.recorder, modules, o.resume, complete, stopped);
      if (std::exchange(failing, false)) GCSLAM_INFO("launch", "outputs written again in " << dir.string());
    } catch (const std::exception& e) {
      if (!std::exchange(failing, true))
        GCSLAM_WARN("launch", "outputs not written (the previous complete ones stay): " << e.what());
    }
    written = bus.recorder->received();
  };

  struct sigaction sa {};
  sa.sa_handler = onSignal;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  g_stop = 0;
  GCSLAM_INFO("launch", (o.resume ? "resuming session " : "session ") << session << " in " << dir.string());
  startAll(children, o, bus);
  writeManifest(children, r);
  Outcome outcome = supervise(children, o, r, bus, [&] {
    if (bus.recorder && bus.recorder->received() != written) writeSoFar(false, "running");
  });
  sampleChildren(children);
  const auto stop_time = std::chrono::steady_clock::now();
  stopInOrder(children, o, outcome, bus);
  writeResources(children, stop_time, dir);
  writeManifest(children, r);
  int restarts = 0;
  for (const auto& c : children) {
    restarts += c.restarts;
    if (!cleanExit(c.status)) {
      GCSLAM_WARN("launch", c.name << " ended with " << describeStatus(c.status) << "; see "
                                   << c.log.string());
      outcome.rc = 1;
    }
  }
  const bool complete = outcome.rc == 0 && outcome.reason == "source finished";
  writeSoFar(complete, complete ? "" : outcome.reason);
  // A launch that read its whole source needs its checkpoints no more; a stopped or failed one
  // keeps them for --resume.
  if (complete) fs::remove_all(lcm::checkpointDir(dir));
  if (complete && !extendLaunched(sc.runtime, dir)) outcome.rc = 1;
  GCSLAM_INFO("launch", "stopped (" << outcome.reason << "), " << restarts << " restart"
                                    << (restarts == 1 ? "" : "s") << "; logs in " << dir.string());
  return outcome.rc;
}

}  // namespace gcslam::runtime
