#pragma once
// What the live tests share (test_live.cpp, test_faults.cpp): private network namespaces for
// multicast (DESIGN.md: never on the host network), the processes of a launch, a launch run on
// a thread of its own, and ATE by gcslam eval.
#include <gtest/gtest.h>
#include <signal.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <thread>

#include "gcslam/common/fs.hpp"
#include "process.hpp"

namespace gcslam::testdata {
namespace live {
namespace fs = std::filesystem;

inline const std::string kConfig = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";
inline const std::string kNetnsSetup = "ip link set lo up && ip route add 224.0.0.0/4 dev lo";

inline bool haveNetns() {
  static const bool ok = runCmd("unshare --net sh -c '" + kNetnsSetup + "'").code == 0;
  return ok;
}

inline std::string inNetns(const std::string& cmd) { return "unshare --net sh -c '" + kNetnsSetup + " && " + cmd + "'"; }

inline std::string gcslamExe() { return bin("gcslam"); }

inline int processPid(const fs::path& run_dir, const std::string& name) {
  const auto manifest = nlohmann::json::parse(readFile(run_dir / "launch.json"));
  for (const auto& p : manifest["processes"])
    if (p["name"] == name) return p["pid"].get<int>();
  return -1;
}

/// ATE [m] of `est` against `ref` (both TUM), SE(3)-aligned, by gcslam eval.
inline double ate(const fs::path& ref, const fs::path& est, const fs::path& json) {
  const auto r = runCmd(gcslamExe() + " eval --gt " + ref.string() + " --est " + est.string() + " --json " + json.string());
  EXPECT_EQ(r.code, 0) << r.output;
  if (r.code != 0) return NAN;
  return nlohmann::json::parse(readFile(json))["ate"]["rmse"].get<double>();
}

/// Runs `cmd` on a thread of its own (the launch), for the test to act on the run meanwhile.
struct Background {
  explicit Background(std::string cmd) : thread([this, cmd] { result = runCmd(cmd); }) {}
  ~Background() {
    if (thread.joinable()) thread.join();
  }
  CmdResult wait() {
    thread.join();
    return result;
  }
  CmdResult result;
  std::thread thread;
};

/// Waits until the launch's recording has data (every process started) and `extra` more.
inline bool waitUntilRecording(const fs::path& run, double extra_s) {
  for (int i = 0; i < 300; ++i) {
    std::error_code ec;
    if (fs::exists(run / "launch.json") && fs::file_size(run / "run.lcmlog", ec) > 0 && !ec) {
      std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(extra_s * 1000)));
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

}  // namespace live
}  // namespace gcslam::testdata
