// KITTI import speed on drive 0013 (144 HDL-64E scans), by phase: xz decompression, point
// conversion with per-point time and ring, and the rawlog write (gzip level 1), each on one
// thread; then the pipelined import as `gcslam import kitti` runs it.
// Usage: bench_kitti_import [DRIVE_DIR]
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "data_dir.hpp"
#include "gcslam/io/import.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/io/rawlog.hpp"

using namespace gcslam;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  const std::filesystem::path drive = argc > 1 ? argv[1] : testdata::kittiDrive0013();
  if (!std::filesystem::exists(drive)) {
    std::fprintf(stderr, "KITTI drive not found at %s (set GCSLAM_DATA_DIR)\n", drive.c_str());
    return 1;
  }
  io::KittiDrive d(drive);
  const size_t n = d.numScans();
  double t_xz = 0, t_scan = 0, t_write = 0;
  size_t points = 0;
  const auto out = std::filesystem::temp_directory_path() / "gcslam_bench_import.rawlog";
  {
    io::RawlogWriter w(out);
    for (size_t i = 0; i < n; ++i) {
      auto t0 = Clock::now();
      const auto bytes = io::readXzFile(d.scanFile(i));
      auto t1 = Clock::now();
      const LidarScan s = d.readScan(i);  // decompresses again, then converts
      auto t2 = Clock::now();
      w.write(s);
      auto t3 = Clock::now();
      points += s.points.size();
      t_xz += std::chrono::duration<double>(t1 - t0).count();
      t_scan += std::chrono::duration<double>(t2 - t1).count();
      t_write += std::chrono::duration<double>(t3 - t2).count();
      (void)bytes;
    }
    w.close();
  }
  const double t_convert = t_scan - t_xz;  // readScan = decompression + conversion
  const double total = t_scan + t_write;
  std::printf("KITTI import, drive %s: %zu scans, %.1f k points/scan\n",
              drive.filename().c_str(), n, points / 1e3 / n);
  std::printf("  xz decompression      %6.1f ms/scan\n", 1e3 * t_xz / n);
  std::printf("  time+ring conversion  %6.1f ms/scan\n", 1e3 * t_convert / n);
  std::printf("  rawlog write (gzip 1) %6.1f ms/scan\n", 1e3 * t_write / n);
  std::printf("  import total          %6.1f ms/scan = %.1f scans/s (rawlog %.0f MB)\n",
              1e3 * total / n, n / total, std::filesystem::file_size(out) / 1e6);
  // The real import path: KittiSource decodes the next scan on a second thread while the
  // rawlog writer compresses the current one.
  const auto p0 = Clock::now();
  io::KittiSource src(drive);
  const auto summary = io::writeRawlog(src, out);
  const double pipelined = std::chrono::duration<double>(Clock::now() - p0).count();
  std::printf("  pipelined (2 threads) %6.1f ms/scan = %.1f scans/s, %lld scans + %lld IMU + %lld GPS\n",
              1e3 * pipelined / n, n / pipelined, static_cast<long long>(summary.scans),
              static_cast<long long>(summary.imu), static_cast<long long>(summary.gps));
  std::filesystem::remove(out);
  return 0;
}
