// What the input validation costs per KITTI scan (docs/BENCHMARKS.md, "Hardening"): the checks
// every recorded scan goes through in gcslam run (header and timestamp checks, removal of
// non-finite points) and the wire-size check every node makes before decoding, against the
// time to read the scan. Usage: bench_validation [DRIVE_DIR] (default: KITTI 0013 of the data).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "data_dir.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/lcm/wire.hpp"
#include "gcslam/common/validate.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/lidar_scan_t.hpp"

using namespace gcslam;
using Clock = std::chrono::steady_clock;

namespace {
double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  const auto drive = argc > 1 ? std::filesystem::path(argv[1]) : testdata::kittiDrive0013();
  if (!std::filesystem::exists(drive)) {
    std::fprintf(stderr, "bench_validation: %s not found (set GCSLAM_DATA_DIR)\n", drive.c_str());
    return 1;
  }
  io::KittiDrive d(drive);
  std::vector<double> read_ms, check_ms, wire_ms;
  size_t points = 0;
  for (size_t i = 0; i < d.numScans(); ++i) {
    auto t0 = Clock::now();
    LidarScan s = d.readScan(i);
    read_ms.push_back(ms(Clock::now() - t0));
    points += s.points.size();
    // The checks of ValidatingInput on a scan (its timestamp filter is a few comparisons).
    t0 = Clock::now();
    const std::string bad = checkScanHeader(s);
    const size_t removed = removeNonFinitePoints(s);
    check_ms.push_back(ms(Clock::now() - t0));
    if (!bad.empty() || removed) std::fprintf(stderr, "scan %zu: %s, %zu removed\n", i, bad.c_str(), removed);
    // The node side: the size walk before decode().
    const auto m = gcslam::lcm::toLcm(s);
    std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
    m.encode(b.data(), 0, static_cast<int>(b.size()));
    t0 = Clock::now();
    const auto c = gcslam::lcm::wire::check<gcslam::lidar_scan_t>(b.data(), static_cast<int64_t>(b.size()));
    wire_ms.push_back(ms(Clock::now() - t0));
    if (!c.ok) std::fprintf(stderr, "scan %zu: wire check failed: %s\n", i, c.error.c_str());
  }
  std::printf("%zu scans, %.0f points per scan\n", d.numScans(), double(points) / d.numScans());
  std::printf("read a scan (decode .bin, times, rings): median %.3f ms\n", median(read_ms));
  std::printf("validation in gcslam run (header, time, non-finite points): median %.4f ms\n", median(check_ms));
  std::printf("wire-size check before decode (each node): median %.4f ms\n", median(wire_ms));
  return 0;
}
