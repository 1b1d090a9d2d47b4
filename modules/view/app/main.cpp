// gcslam-view (`gcslam view`): serves a live 3D view of the stack, of an LCM log replayed, or
// of a finished run, to any browser; or writes the page as a PNG with headless Chromium.
#include <CLI/CLI.hpp>
#include <malloc.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <thread>

#include "gcslam/common/cli.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/view/node.hpp"
#include "gcslam/view/run_loader.hpp"
#include "gcslam/view/screenshot.hpp"
#include "gcslam/view/server.hpp"

using namespace gcslam;

namespace {

std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

struct Options {
  std::string config, url, replay, run, screenshot, size = "1280x800", shot_view = "top", layers;
  std::vector<std::string> overrides;
  double speed = 1.0, screenshot_after_s = 10;
  view::ServerParams server;
  view::SceneParams scene;
};

/// The page's URL for a picture: what to show and from where.
std::string shotUrl(const view::Server& s, const Options& o) {
  std::string q = "?shot=1&view=" + o.shot_view;
  if (!o.layers.empty()) q += "&layers=" + o.layers;
  return s.url() + q;
}

view::ScreenshotParams shotParams(const std::string& size) {
  view::ScreenshotParams p;
  if (std::sscanf(size.c_str(), "%dx%d", &p.width, &p.height) != 2 || p.width < 64 || p.height < 64 ||
      p.width > 8192 || p.height > 8192)
    throw std::invalid_argument("--size '" + size + "': want WIDTHxHEIGHT in pixels, each in [64, 8192]");
  return p;
}

void publishViewerFigures(view::Scene& scene, const view::Server& server) {
  const auto s = server.stats();
  scene.setViewerValues({{"pages", double(s.pages)},
                         {"frames_sent", double(s.frames_sent)},
                         {"mb_sent", double(s.bytes_sent) / 1e6},
                         {"scans_skipped", double(s.scans_skipped)},
                         {"pages_dropped", double(s.pages_dropped)}});
}

/// A finished run into the scene, before the server starts (a page never sees it half-read);
/// returns the page's description of it.
nlohmann::json loadFinishedRun(const std::string& dir, view::Assembler& assembler, view::Scene& scene) {
  const auto r = view::loadRun(dir, assembler, scene, [](size_t done, size_t total) {
    if (done == total || done % 500 == 0) std::fprintf(stderr, "\rgcslam view: keyframes %zu/%zu", done, total);
  });
  std::fprintf(stderr, "\rgcslam view: %s: %zu keyframes, %zu map points (%zu kept), %zu odometry and %zu corrected poses, "
               "%zu loops, %zu GPS fixes, %zu module statuses\n",
               dir.c_str(), r.keyframes, r.map_points, scene.stats().map_points, r.odometry, r.poses, r.loops, r.gps, r.modules);
  return view::runInfo(dir, r, scene);
}

/// Replays --replay into the node's memq:// on a thread of its own; marks the session complete
/// (and `done`) at the end of the log.
std::thread startReplay(const Options& o, const gcslam::lcm::StackConfig& sc, ::lcm::LCM& lcm, view::Scene& scene, nlohmann::json info,
                        std::atomic<bool>& done) {
  return std::thread([&o, &sc, &lcm, &scene, &done, info]() mutable {
    try {
      const auto r = view::replayLog(o.replay, lcm, o.speed, sc.runtime.maxRecordBytes(), g_stop,
                                     [](const view::ReplayProgress& p) {
                                       std::fprintf(stderr, "\rgcslam view: replay %3.0f %%", 100.0 * p.bytes / std::max<uint64_t>(p.size, 1));
                                     });
      std::fprintf(stderr, "\rgcslam view: replayed %llu events of %s (%.1f s of log)\n",
                   static_cast<unsigned long long>(r.events), o.replay.c_str(), (r.last_utime - r.first_utime) * 1e-6);
      info["complete"] = true;
      info["first_utime"] = r.first_utime;
      info["last_utime"] = r.last_utime;
      scene.setInfo(info);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "\ngcslam view: replay of %s stopped: %s\n", o.replay.c_str(), e.what());
    }
    done = true;
  });
}

/// --screenshot: the exit code (1 when Chromium wrote no picture).
int writeScreenshot(const view::Server& server, const Options& o) {
  try {
    view::takeScreenshot(shotUrl(server, o), o.screenshot, shotParams(o.size));
    std::printf("wrote %s\n", o.screenshot.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam view: screenshot failed: %s\n", e.what());
    return 1;
  }
}

void printStopped(const view::ServerStats& s, const view::ViewNode& node) {
  std::fprintf(stderr, "gcslam view: stopped: %llu pages served, %llu frames (%.1f MB) sent, %llu scans skipped for slow pages, "
               "%llu pages dropped, %lld messages in, %lld dropped\n",
               static_cast<unsigned long long>(s.pages_served), static_cast<unsigned long long>(s.frames_sent),
               s.bytes_sent / 1e6, static_cast<unsigned long long>(s.scans_skipped),
               static_cast<unsigned long long>(s.pages_dropped), static_cast<long long>(node.messagesIn()),
               static_cast<long long>(node.drops()));
}

int run(const Options& o) {
  const gcslam::lcm::StackConfig sc = gcslam::lcm::loadStackConfig(o.config, o.overrides);
  log::setLevel(sc.runtime.logLevel());
  view::Scene scene(o.scene);
  view::Assembler assembler(scene);
  const std::string mode = !o.run.empty() ? "run" : !o.replay.empty() ? "replay" : "live";
  const std::string url = o.url.empty() ? sc.runtime.lcm_url : o.url;
  const std::string source = mode == "run" ? o.run : mode == "replay" ? o.replay : url;
  // A finished run is loaded before the server starts: a page never sees it half-read.
  nlohmann::json info = {{"mode", mode}, {"source", source}, {"complete", false}};
  if (mode == "run") info = loadFinishedRun(o.run, assembler, scene);
  scene.setInfo(info);

  view::Server server(scene, o.server);
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  std::fprintf(stderr, "gcslam view: %s on %s%s\n", mode.c_str(), server.url().c_str(),
               o.server.bind.rfind("127.", 0) == 0 ? " (this machine only; --bind 0.0.0.0 opens it to the network)" : "");

  ::lcm::LCM lcm(mode == "live" ? url : "memq://");
  if (!lcm.good()) throw std::runtime_error("cannot open LCM " + url);
  view::ViewNode node(lcm, sc.channels, assembler, o.scene.scan_points);
  std::thread replay;
  std::atomic<bool> replay_done{mode != "replay"};
  if (mode == "replay") replay = startReplay(o, sc, lcm, scene, info, replay_done);

  const auto t0 = std::chrono::steady_clock::now();
  auto last_figures = t0;
  int code = 0;
  while (!g_stop) {
    if (mode == "live")
      lcm.handleTimeout(100);
    else
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const auto now = std::chrono::steady_clock::now();
    if (now - last_figures > std::chrono::seconds(1)) {
      publishViewerFigures(scene, server);
      last_figures = now;
    }
    const bool data_ready = mode == "live" ? now - t0 > std::chrono::duration<double>(o.screenshot_after_s) : bool(replay_done);
    if (!o.screenshot.empty() && data_ready) {
      publishViewerFigures(scene, server);
      code = writeScreenshot(server, o);
      break;
    }
  }
  g_stop = true;
  if (replay.joinable()) replay.join();
  server.stop();
  printStopped(server.stats(), node);
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  // Every 64-beam scan is a 2.6 MB message: kept in the heap once freed, its buffers are reused
  // instead of being mapped afresh (and faulted in page by page) for every message. Measured:
  // docs/BENCHMARKS.md, "Browser view".
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  CLI::App app{"gcslam view: the map, trajectories, scan, loops and module health in a browser"};
  Options o;
  app.add_option("--config", o.config, "YAML config (channels, runtime.lcm_url)")->check(CLI::ExistingFile);
  app.add_option("--set", o.overrides, "override a config value, key=value (repeatable)");
  app.add_option("--lcm-url", o.url, "LCM URL of the live stack (default: runtime.lcm_url)");
  auto* replay = app.add_option("--replay", o.replay, "an LCM log to replay into the view")->check(CLI::ExistingFile);
  app.add_option("--speed", o.speed, "replay speed, 0 as fast as possible")->check(CLI::Range(0.0, 1000.0));
  app.add_option("--run", o.run, "a finished run's output folder")->check(CLI::ExistingDirectory)->excludes(replay);
  app.add_option("--bind", o.server.bind, "address to listen on (0.0.0.0: every interface, open to the network)");
  app.add_option("--port", o.server.port, "port (0: any free one)")->check(CLI::Range(0, 65535));
  app.add_option("--points", o.scene.point_budget, "map points sent to a page, at most")->check(CLI::Range(size_t(1000), size_t(50'000'000)));
  app.add_option("--scan-points", o.scene.scan_points, "points of the current scan sent, at most")->check(CLI::Range(size_t(100), size_t(2'000'000)));
  app.add_option("--screenshot", o.screenshot, "write the page as a PNG (headless Chromium) and exit");
  app.add_option("--size", o.size, "picture size, WIDTHxHEIGHT");
  app.add_option("--shot-view", o.shot_view, "picture from: top, side or 3d")->check(CLI::IsMember({"top", "side", "3d"}));
  app.add_option("--layers", o.layers, "picture layers, comma-separated (map,saved,scan,odometry,path,keyframes,loops,gps); default all");
  app.add_option("--screenshot-after", o.screenshot_after_s, "live: seconds of data before the picture")->check(CLI::Range(0.0, 3600.0));
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    if (!o.screenshot.empty()) shotParams(o.size);  // a bad size fails before any work
    return run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam view: %s\n", e.what());
    return 1;
  }
}
