// The browser view's figures (docs/BENCHMARKS.md, "Browser view"):
//   bench_view render [--points N] [--budget B] [--keyframes K]
//     a finished run of N map points (synthetic keyframe clouds on a 1 km loop) served to
//     headless Chromium over the WebSocket: the page's time from navigation to its first frame
//     with everything in (drawn and read back), the page's JS heap, Chromium's resident memory.
//   bench_view live --log LOG --config C [--port P]
//     gcslam-view on the live LCM (run it in a private network namespace: bench/view_live.sh)
//     with a headless page open while lcm-logplayer plays LOG at 1x: the server's CPU use.
#include <CLI/CLI.hpp>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <thread>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/eval/resources.hpp"
#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/mapping/map_files.hpp"
#include "gcslam/mapping/mapper.hpp"
#include "gcslam/view/run_loader.hpp"
#include "gcslam/view/screenshot.hpp"
#include "gcslam/view/server.hpp"

namespace fs = std::filesystem;
using namespace gcslam;
using Clock = std::chrono::steady_clock;

namespace {

pid_t spawn(const std::vector<std::string>& argv, const fs::path& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);
    if (FILE* f = std::fopen(log.c_str(), "w")) {
      ::dup2(fileno(f), 1);
      ::dup2(fileno(f), 2);
    }
    std::vector<char*> a;
    for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    ::execvp(a[0], a.data());
    ::_exit(127);
  }
  return pid;
}

void stopGroup(pid_t pid, int sig = SIGKILL) {
  ::kill(-pid, sig);
  int st;
  ::waitpid(pid, &st, 0);
}

/// Resident memory [MiB] of every process whose command line names `marker` (Chromium's
/// browser, renderer and GPU processes share its profile folder).
double treeRssMib(const std::string& marker) {
  double mib = 0;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream cmd(e.path() / "cmdline");
    std::string c((std::istreambuf_iterator<char>(cmd)), {});
    if (c.find(marker) == std::string::npos) continue;
    if (const auto s = eval::sampleProcess(std::stoi(name))) mib += s->rss_mib;
  }
  return mib;
}

/// A finished run's folder: `keyframes` keyframes on a 1 km loop, each a cloud of ground, walls
/// and trees in its body frame, `points` in all.
fs::path syntheticRun(size_t points, size_t keyframes) {
  const fs::path dir = fs::temp_directory_path() / ("gcslam_bench_view_" + std::to_string(points) + "_" + std::to_string(keyframes));
  if (fs::exists(dir / "keyframes" / "poses.csv")) return dir;
  fs::create_directories(dir / "keyframes");
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  mapping::PoseMap poses;
  std::map<int64_t, int64_t> utimes;
  std::vector<StampedPose> track;
  const double radius = 1000 / (2 * M_PI);
  for (size_t k = 0; k < keyframes; ++k) {
    const double a = 2 * M_PI * k / keyframes;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 2 * std::sin(3 * a));
    T.linear() = Eigen::AngleAxisd(a + M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    mapping::StoredKeyframe kf;
    kf.id = int64_t(k);
    kf.utime = 1'700'000'000'000'000 + int64_t(k) * 1'000'000;
    const size_t n = points / keyframes + (k < points % keyframes ? 1 : 0);
    for (size_t i = 0; i < n; ++i) {
      const float r = 30 * std::abs(u(rng)), b = float(M_PI) * u(rng);
      const bool wall = i % 3 == 0;
      kf.points.push_back({r * std::cos(b), r * std::sin(b), wall ? -1.8f + 4 * std::abs(u(rng)) : -1.8f + 0.05f * u(rng),
                           100 * std::abs(u(rng))});
    }
    mapping::KeyframeStore::writeFile(mapping::KeyframeStore::fileOf(dir / "keyframes", kf.id), kf);
    poses[kf.id] = T;
    utimes[kf.id] = kf.utime;
    track.push_back(StampedPose{kf.utime, T});
  }
  mapping::writePoses(dir / "keyframes" / "poses.csv", poses, utimes);
  writeTum(dir / "pose.tum", track);
  return dir;
}

int render(size_t points, size_t budget, size_t keyframes) {
  const fs::path run = syntheticRun(points, keyframes);
  view::Scene scene(view::SceneParams{budget});
  view::Assembler assembler(scene);
  const auto t_load = Clock::now();
  const auto r = view::loadRun(run, assembler, scene);
  const double load_s = std::chrono::duration<double>(Clock::now() - t_load).count();
  scene.setInfo(view::runInfo(run, r, scene));
  view::ServerParams sp;
  sp.port = 0;
  view::Server server(scene, sp);
  char tmpl[] = "/tmp/gcslam-bench-view-XXXXXX";
  const fs::path work = ::mkdtemp(tmpl);
  auto args = view::headlessChromiumArgs(view::ScreenshotParams{}, work / "profile");
  args.push_back("--enable-precise-memory-info");
  args.push_back(server.url() + "?bench=1");
  const auto t0 = Clock::now();
  const pid_t chromium = spawn(args, work / "chromium.log");
  const auto report = server.waitForReport(0, 600);
  const double wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const double rss = treeRssMib((work / "profile").string());
  stopGroup(chromium);
  fs::remove_all(work);
  if (!report) {
    std::fprintf(stderr, "bench_view: the page sent no report within 600 s\n");
    return 1;
  }
  std::printf("run of %zu map points in %zu keyframes, budget %zu (run loaded in %.2f s)\n", points, keyframes, budget, load_s);
  std::printf("  points sent to the page        %.0f (%zu chunks, %.1f MB over the WebSocket)\n",
              report->value("points", 0.0), scene.stats().chunks, report->value("mb_in", 0.0));
  std::printf("  first render with everything   %.0f ms from navigation (page's clock)\n", report->value("first_render_ms", 0.0));
  std::printf("    page's HTML in                %.0f ms\n", report->value("dom_ms", 0.0));
  std::printf("    three.js in                   %.0f ms\n", report->value("three_loaded_ms", 0.0));
  std::printf("    page script starts            %.0f ms\n", report->value("script_ms", 0.0));
  std::printf("    WebGL context made            %.0f ms\n", report->value("renderer_ms", 0.0));
  std::printf("    page ready (WebSocket open)   %.0f ms\n", report->value("ws_open_ms", 0.0));
  std::printf("    first frame in                %.0f ms\n", report->value("first_frame_ms", 0.0));
  std::printf("    everything in                 %.0f ms\n", report->value("data_ms", 0.0));
  std::printf("  Chromium start to that frame   %.2f s (wall)\n", wall_s);
  std::printf("  page JS heap                   %.1f MiB\n", report->value("js_heap_mb", -1.0));
  std::printf("  Chromium resident, all procs   %.0f MiB\n", rss);
  return 0;
}

int live(const std::string& log, const std::string& config, int port, const std::string& url) {
  const fs::path bin = fs::read_symlink("/proc/self/exe").parent_path();
  char tmpl[] = "/tmp/gcslam-bench-view-XXXXXX";
  const fs::path work = ::mkdtemp(tmpl);
  const pid_t view = spawn({(bin / "gcslam-view").string(), "--config", config, "--lcm-url", url, "--port", std::to_string(port)},
                           work / "view.log");
  std::this_thread::sleep_for(std::chrono::seconds(2));
  auto args = view::headlessChromiumArgs(view::ScreenshotParams{}, work / "profile");
  args.push_back("http://127.0.0.1:" + std::to_string(port) + "/");
  const pid_t chromium = spawn(args, work / "chromium.log");
  std::this_thread::sleep_for(std::chrono::seconds(3));
  eval::ResourceMonitor mon(view);
  const pid_t player = spawn({"lcm-logplayer", "-l", url, "-s", "1", log}, work / "player.log");
  int st = 0;
  while (::waitpid(player, &st, WNOHANG) == 0) {
    mon.sample();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  const auto res = mon.finish();
  const double page_rss = treeRssMib((work / "profile").string());
  stopGroup(chromium);
  stopGroup(view, SIGINT);
  std::ifstream in(work / "view.log");
  std::string line, last;
  while (std::getline(in, line))
    if (line.find("stopped") != std::string::npos) last = line;
  std::printf("gcslam-view live with one headless page, %s played at 1x (%.0f s)\n", log.c_str(), res.wall_s);
  std::printf("  server CPU        %.1f %% of one core (user %.2f s, sys %.2f s)\n", res.cpu_percent, res.user_s, res.sys_s);
  std::printf("  server peak RSS   %.0f MiB\n", res.peak_rss_mib);
  std::printf("  page (Chromium)   %.0f MiB resident\n", page_rss);
  std::printf("  %s\n", last.c_str());
  fs::remove_all(work);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_view: the browser view's first render, memory and server CPU"};
  app.require_subcommand(1);
  size_t points = 1'000'000, budget = 1'000'000, keyframes = 200;
  auto* r = app.add_subcommand("render", "first render of a finished run's map in headless Chromium");
  r->add_option("--points", points, "map points of the synthetic run");
  r->add_option("--budget", budget, "the viewer's point budget");
  r->add_option("--keyframes", keyframes, "keyframes of the synthetic run");
  std::string log, config, url = "udpm://239.255.76.67:7667?ttl=0";
  int port = 18766;
  auto* l = app.add_subcommand("live", "server CPU while an LCM log plays live");
  l->add_option("--log", log, "LCM log of a run (gcslam run --record)")->required()->check(CLI::ExistingFile);
  l->add_option("--config", config, "the run's config")->required()->check(CLI::ExistingFile);
  l->add_option("--port", port, "viewer port");
  l->add_option("--lcm-url", url, "LCM URL");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    if (*r) return render(points, budget, keyframes);
    return live(log, config, port, url);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_view: %s\n", e.what());
    return 1;
  }
}
