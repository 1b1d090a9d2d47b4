#pragma once
// The page as a picture: Debian's Chromium, headless, opens the viewer's URL and writes a PNG
// (written to a temporary file, then renamed: a failed run leaves nothing half-written).
#include <filesystem>
#include <string>
#include <vector>

namespace gcslam::view {

struct ScreenshotParams {
  std::string chromium = "chromium";  ///< executable (GCSLAM_CHROMIUM overrides)
  int width = 1280, height = 800;     ///< [px]
  int virtual_time_ms = 20000;        ///< page time Chromium lets pass before the picture (data loads pause it)
  double timeout_s = 300;             ///< [s] wall clock before Chromium is killed
};

/// Chromium's command line for a headless page of `p.width` x `p.height` with its profile in
/// `profile` (software WebGL; --no-sandbox as root); the caller adds its own flags and the URL.
std::vector<std::string> headlessChromiumArgs(const ScreenshotParams& p, const std::filesystem::path& profile);

/// Throws std::runtime_error with Chromium's own words when it fails or writes no picture.
void takeScreenshot(const std::string& url, const std::filesystem::path& out, const ScreenshotParams& p);

}  // namespace gcslam::view
