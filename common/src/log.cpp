#include "gcslam/common/log.hpp"

#include <atomic>
#include <cstdio>
#include <mutex>
#include <stdexcept>

namespace gcslam::log {
namespace {
std::atomic<int> g_level{static_cast<int>(Level::Info)};
std::mutex g_mutex;
const char* name(Level l) {
  switch (l) {
    case Level::Debug: return "debug";
    case Level::Info: return "info";
    case Level::Warn: return "WARN";
    case Level::Error: return "ERROR";
  }
  return "?";
}
}  // namespace

void setLevel(Level level) { g_level = static_cast<int>(level); }
Level level() { return static_cast<Level>(g_level.load()); }

Level parseLevel(const std::string& text) {
  if (text == "debug") return Level::Debug;
  if (text == "info") return Level::Info;
  if (text == "warn") return Level::Warn;
  if (text == "error") return Level::Error;
  throw std::invalid_argument("unknown log level '" + text + "' (debug, info, warn, error)");
}

void write(Level level, const std::string& module, const std::string& text) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "[%s] %s: %s\n", name(level), module.c_str(), text.c_str());
}

bool Throttle::ready(int64_t* suppressed) {
  const auto now = std::chrono::steady_clock::now();
  if (first_ || std::chrono::duration<double>(now - last_).count() >= period_) {
    first_ = false;
    last_ = now;
    if (suppressed) *suppressed = held_;
    held_ = 0;
    return true;
  }
  ++held_;
  return false;
}

std::string conciseMrptError(const std::string& what) {
  std::string out;
  size_t pos = 0;
  while ((pos = what.find("Message:", pos)) != std::string::npos) {
    const size_t end = what.find('\n', pos);
    std::string line = what.substr(pos + 9, end == std::string::npos ? end : end - pos - 9);
    while (!line.empty() && line.front() == ' ') line.erase(0, 1);
    out += (out.empty() ? "" : ": ") + line;
    pos = end == std::string::npos ? what.size() : end;
  }
  return out.empty() ? what : out;
}

}  // namespace gcslam::log
