// A real browser: headless Chromium opens the page on a finished simulated run; the picture is
// not blank and the optimised trajectory's colour lies along its projected path.
#include <gtest/gtest.h>
#include <png.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/mapping/map_files.hpp"
#include "gcslam/mapping/mapper.hpp"
#include "gcslam/view/run_loader.hpp"
#include "gcslam/view/screenshot.hpp"
#include "gcslam/view/server.hpp"
#include "process.hpp"

namespace fs = std::filesystem;
using namespace gcslam;
using gcslam::testdata::bin;
using gcslam::testdata::runCmd;

namespace {

struct Image {
  int w = 0, h = 0;
  std::vector<uint8_t> rgb;
  const uint8_t* at(int x, int y) const { return &rgb[3 * (size_t(y) * w + x)]; }
};

Image readPng(const fs::path& path) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, path.c_str())) throw std::runtime_error(path.string() + ": not a PNG");
  img.format = PNG_FORMAT_RGB;
  Image out;
  out.w = int(img.width);
  out.h = int(img.height);
  out.rgb.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, out.rgb.data(), 0, nullptr)) throw std::runtime_error(path.string() + ": unreadable");
  return out;
}

bool near(const uint8_t* px, int r, int g, int b, int tol) {
  return std::abs(px[0] - r) <= tol && std::abs(px[1] - g) <= tol && std::abs(px[2] - b) <= tol;
}

/// The page's framing of a picture from above (view.js frameOrtho, SHOT_MARGIN and SHOT_PAD_M):
/// the trajectories' box, grown by 1.25 and 5 m, widened to the view's aspect.
struct Framing {
  double cx, cy, hx, hy;
  int w, h;
  Eigen::Vector2d pixel(const Eigen::Vector3d& p) const {
    return {(p.x() - (cx - hx)) / (2 * hx) * w, (cy + hy - p.y()) / (2 * hy) * h};
  }
};

Framing topFraming(const std::vector<Eigen::Vector3d>& pts, int w, int h) {
  Eigen::Vector3d lo = pts.front(), hi = pts.front();
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  double hx = (hi.x() - lo.x()) / 2 * 1.25 + 5, hy = (hi.y() - lo.y()) / 2 * 1.25 + 5;
  const double aspect = double(w) / h;
  if (hx / hy < aspect) hx = hy * aspect; else hy = hx / aspect;
  return {(lo.x() + hi.x()) / 2, (lo.y() + hi.y()) / 2, hx, hy, w, h};
}

/// Share of `samples` with a pixel of the path's colour (#00e5ff) within 3 px.
double pathColourShare(const Image& img, const Framing& f, const std::vector<Eigen::Vector3d>& samples, Eigen::Vector2d shift) {
  int found = 0, inside = 0;
  for (const auto& p : samples) {
    const Eigen::Vector2d px = f.pixel(p) + shift;
    if (px.x() < 3 || px.y() < 3 || px.x() >= f.w - 3 || px.y() >= f.h - 3) continue;
    ++inside;
    bool hit = false;
    for (int dy = -3; dy <= 3 && !hit; ++dy)
      for (int dx = -3; dx <= 3 && !hit; ++dx) hit = near(img.at(int(px.x()) + dx, int(px.y()) + dy), 0, 229, 255, 60);
    found += hit;
  }
  return inside ? double(found) / inside : 0;
}

/// One finished simulated run for every test here (40 s of the demo, every module).
class ViewBrowser : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // ctest runs each test in its own process, two at once: each gets its own folder.
    dir_ = testdata::freshDir("view_browser_" + std::to_string(::getpid()));
    const auto run = runCmd(bin("gcslam") + " run --config " + GCSLAM_SOURCE_DIR "/configs/sim_demo.yaml --input "
                            "'sim:demo?duration=40&seed=3' --out " + (dir_ / "run").string());
    run_ok_ = run.code == 0;
    run_output_ = run.output;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  void SetUp() override { ASSERT_TRUE(run_ok_) << run_output_; }
  static fs::path dir_;
  static bool run_ok_;
  static std::string run_output_;
};
fs::path ViewBrowser::dir_;
bool ViewBrowser::run_ok_ = false;
std::string ViewBrowser::run_output_;

}  // namespace

TEST_F(ViewBrowser, ScreenshotOfAFinishedRunShowsThePathWhereItProjects) {
  const fs::path dir = dir_;
  for (const char* f : {"odometry.tum", "pose.tum", "gps.csv", "keyframes/poses.csv"})
    ASSERT_TRUE(fs::exists(dir / "run" / f)) << "the run wrote no " << f;

  const fs::path png = dir / "shot.png";
  const auto shot = runCmd(bin("gcslam") + " view --run " + (dir / "run").string() + " --port 0 --size 1280x800 --screenshot " + png.string());
  ASSERT_EQ(shot.code, 0) << shot.output;
  ASSERT_FALSE(fs::exists(png.string() + ".tmp"));
  const Image img = readPng(png);
  ASSERT_EQ(img.w, 1280);
  ASSERT_EQ(img.h, 800);

  // Not blank: the view (left of the 330 px panel) holds many colours beside the background.
  const int view_w = 1280 - 330;
  size_t drawn = 0;
  std::set<uint32_t> colours;
  for (int y = 0; y < img.h; ++y)
    for (int x = 0; x < view_w; ++x) {
      const uint8_t* p = img.at(x, y);
      colours.insert(uint32_t(p[0]) << 16 | uint32_t(p[1]) << 8 | p[2]);
      drawn += !near(p, 0x11, 0x14, 0x18, 6);
    }
  EXPECT_GT(drawn, size_t(view_w) * img.h / 10) << "the view is nearly empty";
  EXPECT_GT(colours.size(), 100u);

  // The optimised path (cyan), sampled every 0.25 m, where the page's framing projects it.
  const auto poses = mapping::readPoses(dir / "run" / "keyframes" / "poses.csv");
  std::vector<Eigen::Vector3d> path;
  for (const auto& [id, T] : poses) path.push_back(T.translation());
  std::vector<Eigen::Vector3d> bounds = path;
  for (const char* f : {"odometry.tum", "pose.tum"})
    for (const auto& p : readTum(dir / "run" / f)) bounds.push_back(p.T.translation());
  const Framing framing = topFraming(bounds, view_w, img.h);
  std::vector<Eigen::Vector3d> samples;
  for (size_t i = 1; i < path.size(); ++i) {
    const int n = std::max(1, int((path[i] - path[i - 1]).norm() / 0.25));
    for (int k = 0; k < n; ++k) samples.push_back(path[i - 1] + (path[i] - path[i - 1]) * (double(k) / n));
  }
  ASSERT_GT(samples.size(), 100u);
  const double on_path = pathColourShare(img, framing, samples, {0, 0});
  EXPECT_GT(on_path, 0.9) << "the path's colour is missing along its projection";
  // The same test 25 px beside the path fails: the colour is where the path is, not everywhere.
  const double beside = pathColourShare(img, framing, samples, {25, 25});
  EXPECT_LT(beside, 0.3) << "the path's colour is everywhere";
  std::printf("path colour along the projected path: %.1f %%, 25 px beside it: %.1f %%\n", 100 * on_path, 100 * beside);
}

TEST_F(ViewBrowser, ASessionInASavedMapShowsTheMapInGreyAndAMarkWhereItWasPlaced) {
  // The suite's run as the saved map; a session of the same world, other noise, started 12 s in
  // with no pose: it keeps no map of its own, so what the view draws of a map is the saved one.
  const fs::path map = dir_ / "run", session = dir_ / "session", png = dir_ / "session.png";
  const auto run = runCmd(bin("gcslam") + " run --no-progress --no-checkpoint --config " GCSLAM_SOURCE_DIR
                          "/configs/sim_demo.yaml --input 'sim:demo?world_seed=3&seed=8&start=12&duration=20' --out " +
                          session.string() + " --map " + map.string());
  ASSERT_EQ(run.code, 0) << run.output;
  const auto status = nlohmann::json::parse(readFile(session / "status.json"))["session"];
  ASSERT_TRUE(status["relocalised"].get<bool>()) << status.dump(1);
  const auto shot = runCmd(bin("gcslam") + " view --run " + session.string() + " --port 0 --size 1280x800 --screenshot " +
                           png.string());
  ASSERT_EQ(shot.code, 0) << shot.output;
  const Image img = readPng(png);
  const int view_w = 1280 - 330;

  // The saved map in greys (r = g = b between 0.28 and 0.78), nothing in the map's colour ramp.
  size_t grey = 0, coloured = 0;
  for (int y = 0; y < img.h; ++y)
    for (int x = 0; x < view_w; ++x) {
      const uint8_t* p = img.at(x, y);
      if (near(p, 0x11, 0x14, 0x18, 6)) continue;
      const int lo = std::min({p[0], p[1], p[2]}), hi = std::max({p[0], p[1], p[2]});
      if (hi - lo <= 6 && lo >= 60 && hi <= 205) ++grey;
      else if (!near(p, 0, 229, 255, 60) && !near(p, 255, 140, 0, 60) && !near(p, 255, 48, 48, 60) &&
               !near(p, 156, 255, 60, 60) && !near(p, 255, 255, 255, 30))
        ++coloured;  // neither grey nor a trajectory's, the GPS fixes', the vehicle's or the mark's
    }
  std::printf("grey (the saved map) %.1f %% of the view, other colours %.1f %%\n", 100.0 * grey / (view_w * img.h),
              100.0 * coloured / (view_w * img.h));
  EXPECT_GT(grey, size_t(view_w) * img.h / 20) << "the saved map is not drawn";
  EXPECT_LT(coloured * 10, grey) << "the saved map is drawn in the run's own colours";

  // The red mark at the keyframe that placed the session, where the page's framing projects it.
  const auto traj = readTum(session / "trajectory.tum");
  ASSERT_FALSE(traj.empty());
  std::vector<Eigen::Vector3d> bounds;
  for (const auto& p : traj) bounds.push_back(p.T.translation());
  for (const char* f : {"odometry.tum", "pose.tum"})
    for (const auto& p : readTum(session / f)) bounds.push_back(p.T.translation());
  const Framing framing = topFraming(bounds, view_w, img.h);
  const int64_t at = status["relocalised_at_utime"].get<int64_t>();
  const auto placed = std::min_element(traj.begin(), traj.end(), [&](const StampedPose& a, const StampedPose& b) {
    return std::llabs(a.utime - at) < std::llabs(b.utime - at);
  });
  auto redNear = [&](Eigen::Vector2d px) {
    int n = 0;
    for (int dy = -8; dy <= 8; ++dy)
      for (int dx = -8; dx <= 8; ++dx) {
        const int x = int(px.x()) + dx, y = int(px.y()) + dy;
        if (x >= 0 && y >= 0 && x < view_w && y < img.h) n += near(img.at(x, y), 255, 48, 48, 40);
      }
    return n;
  };
  const Eigen::Vector2d mark = framing.pixel(placed->T.translation());
  EXPECT_GE(redNear(mark), 20) << "no mark where the session was placed (" << mark.transpose() << ")";
  EXPECT_EQ(redNear(mark + Eigen::Vector2d(60, 60)), 0) << "red beside the mark too";
}

TEST_F(ViewBrowser, ThePageGetsTheWholeRunOverTheWebSocket) {
  // The interactive page (no picture mode): Chromium opens it, it takes everything over the
  // WebSocket, draws it and reports what it holds (the benchmark's report).
  view::Scene scene;
  view::Assembler assembler(scene);
  const auto r = view::loadRun(dir_ / "run", assembler, scene);
  scene.setInfo(view::runInfo(dir_ / "run", r, scene));
  view::ServerParams sp;
  sp.port = 0;
  view::Server server(scene, sp);
  const fs::path work = testdata::freshDir("view_browser_page");
  auto args = view::headlessChromiumArgs(view::ScreenshotParams{}, work / "profile");
  args.push_back(server.url() + "?bench=1");
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);
    std::freopen("/dev/null", "w", stderr);
    std::vector<char*> a;
    for (auto& x : args) a.push_back(x.data());
    a.push_back(nullptr);
    ::execvp(a[0], a.data());
    ::_exit(127);
  }
  const auto report = server.waitForReport(0, 300);
  ::kill(-pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  ASSERT_TRUE(report) << "the page never reported";
  EXPECT_EQ(report->value("points", 0.0), double(scene.stats().map_points));
  EXPECT_EQ(report->value("chunks", 0.0), double(scene.stats().chunks));
  EXPECT_GE(server.stats().pages_served, 1u);
  EXPECT_EQ(server.stats().page_messages_ignored, 0u);  // the page sends nothing back
}

TEST(ViewBrowserCli, AnotherHostIsRefusedUntilOpened) {
  if (runCmd("ip netns add gcslam_view_probe && ip netns del gcslam_view_probe").code != 0)
    GTEST_SKIP() << "cannot create named network namespaces (needs root)";
  const fs::path dir = testdata::freshDir("view_other_host");
  writeTum(dir / "pose.tum", {StampedPose{1'000'000, Eigen::Isometry3d::Identity()}, StampedPose{2'000'000, Eigen::Isometry3d::Identity()}});
  const auto r = runCmd("sh " + std::string(GCSLAM_SOURCE_DIR) + "/modules/view/tests/other_host.sh " + bin("gcslam-view") + " " +
                        dir.string());
  std::printf("%s", r.output.c_str());
  // Served on its own machine either way; another host only once opened.
  const size_t opened = r.output.find("--bind 0.0.0.0:");
  ASSERT_NE(opened, std::string::npos) << r.output;
  const std::string closed_part = r.output.substr(0, opened), open_part = r.output.substr(opened);
  EXPECT_NE(closed_part.find("-> 127.0.0.1: answered"), std::string::npos) << r.output;
  EXPECT_NE(closed_part.find("-> 10.78.0.1: refused"), std::string::npos) << r.output;
  EXPECT_NE(open_part.find("-> 127.0.0.1: answered"), std::string::npos) << r.output;
  EXPECT_NE(open_part.find("-> 10.78.0.1: answered"), std::string::npos) << r.output;
}

TEST(ViewBrowserCli, ANonRunFolderIsRefusedByName) {
  const fs::path dir = testdata::freshDir("view_not_a_run");
  const auto r = runCmd(bin("gcslam") + " view --run " + dir.string() + " --port 0 --screenshot " + (dir / "x.png").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("not a run's output folder"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(dir.string()), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "x.png"));
}
