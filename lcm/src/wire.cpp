#include "gcslam/lcm/wire.hpp"

#include <cctype>
#include <cstring>
#include <vector>

#include "gcslam/gps_fix_t.hpp"
#include "gcslam/gravity_t.hpp"
#include "gcslam/imu_t.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/loop_t.hpp"
#include "gcslam/map_match_t.hpp"
#include "gcslam/octomap_t.hpp"
#include "gcslam/odometry_t.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/pose_t.hpp"
#include "gcslam/status2_t.hpp"
#include "gcslam/status_t.hpp"
#include "gcslam/wheel_odom_t.hpp"

namespace gcslam::lcm::wire {

// Layout language, one token per field separated by spaces:
//   b h i q f d  scalar of 1, 2, 4, 8, 4, 8 bytes (int8/bool/byte, int16, int32, int64, float,
//                double); a number after it is a fixed array length (d3 = double[3])
//   s            string (int32 length including the NUL, then the bytes); s[k] an array of them
//   N            int32 element count of later variable arrays, numbered 0, 1, ... in order
//   x[k]         variable array of type x with count N number k; x[k]*m is [count][m]
// The round-trip test in common/tests checks every layout against getEncodedSize().
template <> const char* layoutOf<gcslam::lidar_scan_t>() {
  return "q s f h d3 d4 N f[0] f[0] f[0] f[0] h[0] f[0]";
}
template <> const char* layoutOf<gcslam::imu_t>() { return "q s d3 d3 b d4"; }
template <> const char* layoutOf<gcslam::wheel_odom_t>() { return "q s d3 d3 d6"; }
template <> const char* layoutOf<gcslam::gps_fix_t>() { return "q s b h d d d d9 b d d"; }
template <> const char* layoutOf<gcslam::odometry_t>() { return "q s s d3 d4 d3 d3 d36 b"; }
template <> const char* layoutOf<gcslam::keyframe_t>() {
  return "q q d3 d4 d36 N f[0] f[0] f[0] f[0]";
}
template <> const char* layoutOf<gcslam::gravity_t>() {
  return "q q d3 d d i d d d d d b";
}
template <> const char* layoutOf<gcslam::loop_t>() { return "q q q d3 d4 d36 d d"; }
template <> const char* layoutOf<gcslam::map_match_t>() { return "q q q d3 d4 d3 d4 d36 d b d3 d4"; }
template <> const char* layoutOf<gcslam::path_t>() {
  return "q s N q[0] q[0] d[0]*3 d[0]*4";
}
template <> const char* layoutOf<gcslam::pose_t>() { return "q s s d3 d4 d36"; }
template <> const char* layoutOf<gcslam::octomap_t>() { return "q s d d3 d3 N b[0]"; }
template <> const char* layoutOf<gcslam::status_t>() { return "q s q q q q d d d d b s"; }
template <> const char* layoutOf<gcslam::status2_t>() { return "q s q q q q d d d d b s N s[0] d[0]"; }

namespace {

int64_t readBigEndian(const uint8_t* p, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | p[i];
  if (n == 4) return static_cast<int32_t>(static_cast<uint32_t>(v));
  return static_cast<int64_t>(v);
}

int scalarSize(char c) {
  switch (c) {
    case 'b': return 1;
    case 'h': return 2;
    case 'i': case 'f': return 4;
    case 'q': case 'd': return 8;
    default: return 0;
  }
}

Result fail(std::string why) { return Result{false, std::move(why), 0}; }

}  // namespace

Result check(const void* data, int64_t len, const char* layout, int64_t hash) {
  const auto* bytes = static_cast<const uint8_t*>(data);
  if (!data || len < 8) return fail("message shorter than its 8-byte type hash");
  if (readBigEndian(bytes, 8) != hash) return fail("type hash mismatch (wrong type or version)");
  int64_t pos = 8;
  std::vector<int64_t> counts;
  const char* p = layout;
  int field = 0;
  while (*p) {
    while (*p == ' ') ++p;
    if (!*p) break;
    const char c = *p++;
    const std::string name = "field " + std::to_string(field++);
    if (c == 's') {
      int64_t strings = 1;
      if (*p == '[') {
        ++p;
        const int k = static_cast<int>(std::strtol(p, const_cast<char**>(&p), 10));
        if (*p++ != ']' || k < 0 || k >= static_cast<int>(counts.size()))
          return fail("internal: bad count reference in layout");
        strings = counts[k];
      }
      // Every string takes at least 5 bytes: a forged count fails here, before any loop.
      if (strings > (len - pos) / 5)
        return fail(name + ": " + std::to_string(strings) + " strings cannot fit in the remaining " +
                    std::to_string(len - pos) + " bytes");
      for (int64_t i = 0; i < strings; ++i) {
        if (pos + 4 > len) return fail("truncated at " + name + " (string length)");
        const int64_t n = readBigEndian(bytes + pos, 4);
        pos += 4;
        if (n <= 0) return fail(name + ": invalid string length " + std::to_string(n));
        if (n > len - pos) return fail(name + ": string length " + std::to_string(n) +
                                       " exceeds the remaining " + std::to_string(len - pos) +
                                       " bytes");
        if (bytes[pos + n - 1] != 0) return fail(name + ": string not NUL-terminated");
        pos += n;
      }
      continue;
    }
    if (c == 'N') {
      if (pos + 4 > len) return fail("truncated at " + name + " (element count)");
      const int64_t n = readBigEndian(bytes + pos, 4);
      if (n < 0) return fail(name + ": negative element count " + std::to_string(n));
      counts.push_back(n);
      pos += 4;
      continue;
    }
    const int size = scalarSize(c);
    if (size == 0) return fail(std::string("internal: bad layout token '") + c + "'");
    int64_t elements = 1;
    if (*p == '[') {
      ++p;
      const int k = static_cast<int>(std::strtol(p, const_cast<char**>(&p), 10));
      if (*p++ != ']' || k < 0 || k >= static_cast<int>(counts.size()))
        return fail("internal: bad count reference in layout");
      elements = counts[k];
      if (*p == '*') {
        ++p;
        elements *= std::strtol(p, const_cast<char**>(&p), 10);
      }
    } else if (std::isdigit(static_cast<unsigned char>(*p))) {
      elements = std::strtol(p, const_cast<char**>(&p), 10);
    }
    // Divide rather than multiply so a forged count cannot overflow.
    if (elements > (len - pos) / size)
      return fail(name + ": " + std::to_string(elements) + " elements of " +
                  std::to_string(size) + " bytes exceed the remaining " +
                  std::to_string(len - pos) + " bytes");
    pos += elements * size;
  }
  if (pos != len)
    return fail("message has " + std::to_string(len - pos) + " trailing bytes");
  return Result{true, {}, pos};
}

}  // namespace gcslam::lcm::wire
