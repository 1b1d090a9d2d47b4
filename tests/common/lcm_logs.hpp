#pragma once
// Reading the LCM logs that runs and launches record, in tests.
#include <lcm/lcm-cpp.hpp>

#include <filesystem>
#include <map>
#include <string>

namespace gcslam::testdata {

/// Events per channel of an LCM log (empty if it cannot be read).
inline std::map<std::string, int> channelCounts(const std::filesystem::path& log) {
  std::map<std::string, int> out;
  ::lcm::LogFile f(log.string(), "r");
  if (!f.good()) return out;
  while (const ::lcm::LogEvent* e = f.readNextEvent()) ++out[e->channel];
  return out;
}

}  // namespace gcslam::testdata
