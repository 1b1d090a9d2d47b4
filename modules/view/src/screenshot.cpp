#include "gcslam/view/screenshot.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <stdexcept>
#include <thread>
#include <vector>

#include "gcslam/common/fs.hpp"

namespace gcslam::view {
namespace fs = std::filesystem;
namespace {

std::string tail(const fs::path& log, size_t n) {
  std::string s;
  try {
    s = readFile(log);
  } catch (const std::exception&) {
    return "";
  }
  return s.size() > n ? "..." + s.substr(s.size() - n) : s;
}

}  // namespace

std::vector<std::string> headlessChromiumArgs(const ScreenshotParams& p, const fs::path& profile) {
  const char* env = std::getenv("GCSLAM_CHROMIUM");
  std::vector<std::string> args = {env && *env ? env : p.chromium,
                                   "--headless",
                                   "--hide-scrollbars",
                                   "--no-first-run",
                                   "--disable-extensions",
                                   "--mute-audio",
                                   // WebGL without a GPU: SwiftShader, asked for by name (its silent fallback is deprecated)
                                   "--use-angle=swiftshader",
                                   "--enable-unsafe-swiftshader",
                                   "--user-data-dir=" + profile.string(),
                                   "--window-size=" + std::to_string(p.width) + "," + std::to_string(p.height)};
  if (::geteuid() == 0) args.insert(args.begin() + 1, "--no-sandbox");  // Chromium refuses root otherwise
  return args;
}

void takeScreenshot(const std::string& url, const fs::path& out, const ScreenshotParams& p) {
  char tmpl[] = "/tmp/gcslam-view-chromium-XXXXXX";
  if (!::mkdtemp(tmpl)) throw std::runtime_error(std::string("cannot make a temporary folder: ") + std::strerror(errno));
  const fs::path work = tmpl;
  const fs::path png = work / "shot.png", log = work / "chromium.log";
  std::vector<std::string> args = headlessChromiumArgs(p, work / "profile");
  const std::string chromium = args[0];
  args.push_back("--virtual-time-budget=" + std::to_string(p.virtual_time_ms));
  args.push_back("--screenshot=" + png.string());
  args.push_back(url);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execvp(argv[0], argv.data());
    std::fprintf(stderr, "cannot start %s: %s\n", argv[0], std::strerror(errno));
    ::_exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(p.timeout_s);
  int status = 0;
  bool timed_out = false;
  while (::waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      timed_out = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const std::string said = tail(log, 1500);
  std::error_code ec;
  if (timed_out || !fs::exists(png) || fs::file_size(png, ec) == 0) {
    fs::remove_all(work, ec);
    if (WIFEXITED(status) && WEXITSTATUS(status) == 127)
      throw std::runtime_error("cannot run " + chromium + " (install chromium: scripts/setup): " + said);
    throw std::runtime_error(chromium + (timed_out ? " took longer than " + std::to_string(int(p.timeout_s)) + " s" :
                                                     std::string(" wrote no picture")) + ": " + said);
  }
  // Into the target's folder first, then renamed: atomic.
  const fs::path tmp = out.string() + ".tmp";
  fs::copy_file(png, tmp, fs::copy_options::overwrite_existing);
  fs::rename(tmp, out);
  fs::remove_all(work, ec);
}

}  // namespace gcslam::view
