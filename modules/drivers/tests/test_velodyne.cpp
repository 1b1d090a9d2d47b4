// The Velodyne driver on simulated sweeps: the VLP-16 encoder writes them as a pcap, MRPT's
// CVelodyneScanner reads it back through VelodyneSource, and every decoded return must be one
// of the simulator's, at its time, on its ring, at its place.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include <lcm/lcm-cpp.hpp>

#include "gcslam/lcm/convert.hpp"
#include "gcslam/drivers/velodyne.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/drivers/velodyne_packets.hpp"
#include "process.hpp"
#include "sim_events.hpp"

using namespace gcslam;
using namespace gcslam::drivers;
namespace fs = std::filesystem;

namespace {

struct SimReturn {
  int64_t utime;  ///< absolute time of the return
  Eigen::Vector3f p;
};

std::vector<LidarScan> simulatedSweeps(double seconds, uint32_t seed) {
  return testdata::simulated<LidarScan>(seconds, seed);
}

void writePcap(const std::vector<LidarScan>& sweeps, const fs::path& path, bool with_gps) {
  PcapWriter w(path);
  Vlp16Encoder enc;
  for (const auto& s : sweeps) {
    if (with_gps) {
      const auto pos = Vlp16Encoder::positionPacket(s.utime);
      w.writeUdp(pos.utime, kVelodynePositionPort, pos.bytes);
    }
    for (const auto& pk : enc.encode(s)) w.writeUdp(pk.utime, kVelodyneDataPort, pk.bytes);
  }
  EXPECT_EQ(enc.pointsDropped(), 0);
  w.close();
}

}  // namespace

TEST(Velodyne, RingAndLaserOrderAreInverse) {
  for (int r = 0; r < kVlp16Lasers; ++r) EXPECT_EQ(vlp16RingOfLaser(vlp16LaserOfRing(r)), r);
  EXPECT_EQ(vlp16LaserOfRing(0), 0);   // -15 deg
  EXPECT_EQ(vlp16LaserOfRing(8), 1);   // +1 deg
  EXPECT_EQ(vlp16LaserOfRing(15), 15); // +15 deg
}

TEST(Velodyne, PcapOfSimulatedSweepsReadsBackThroughMrpt) {
  const fs::path dir = testdata::freshDir("velodyne_pcap");
  const auto sweeps = simulatedSweeps(1.2, 5);
  ASSERT_GE(sweeps.size(), 10u);
  writePcap(sweeps, dir / "sim.pcap", true);

  // Every simulated return by ring, in time order.
  std::map<int, std::vector<SimReturn>> by_ring;
  size_t sim_points = 0;
  for (const auto& s : sweeps)
    for (const auto& q : s.points) {
      by_ring[q.ring].push_back({s.utime + static_cast<int64_t>(std::llround(q.t * 1e6)), {q.x, q.y, q.z}});
      ++sim_points;
    }
  for (auto& [r, v] : by_ring)
    std::sort(v.begin(), v.end(), [](const SimReturn& a, const SimReturn& b) { return a.utime < b.utime; });

  VelodyneParams p;
  p.pcap = (dir / "sim.pcap").string();
  p.min_range_m = 0;
  p.T_body_lidar = {0.1, -0.2, 0.3, 0, 0, 90};
  VelodyneSource src(p);
  std::vector<LidarScan> got;
  while (!src.finished())
    if (auto s = src.next()) got.push_back(std::move(*s));
  // MRPT cuts sweeps where the azimuth wraps (straight ahead) and keeps the sweep under way at
  // the end of the file: one sweep fewer than the simulator's, each starting mid-way.
  ASSERT_GE(got.size(), sweeps.size() - 2);
  EXPECT_EQ(src.satelliteStamped(), static_cast<int64_t>(got.size())) << "stamped from the $GPRMC";

  size_t decoded = 0, matched = 0;
  double worst_dt_us = 0, worst_dp = 0;
  for (const auto& s : got) {
    EXPECT_EQ(s.num_rings, 16);
    EXPECT_EQ(s.frame_id, "velodyne");
    EXPECT_NEAR(s.T_body_lidar.translation().y(), -0.2, 1e-9);
    if (&s != &got.front()) {
      EXPECT_NEAR(s.sweep_duration, 0.1, 0.005);  // the first starts mid-way
    }
    for (const auto& q : s.points) {
      ++decoded;
      ASSERT_GE(q.ring, 0);
      ASSERT_LT(q.ring, 16);
      const int64_t t = s.utime + static_cast<int64_t>(std::llround(q.t * 1e6));
      const auto& v = by_ring[q.ring];
      // The simulator's returns of this ring within 100 us: the nearest in space is this one.
      auto it = std::lower_bound(v.begin(), v.end(), t - 100,
                                 [](const SimReturn& a, int64_t x) { return a.utime < x; });
      double best = 1e9, best_dt = 0;
      for (; it != v.end() && it->utime <= t + 100; ++it) {
        const double d = (it->p - Eigen::Vector3f(q.x, q.y, q.z)).norm();
        if (d < best) {
          best = d;
          best_dt = std::abs(double(it->utime - t));
        }
      }
      // 2 mm range quantisation, and the azimuth MRPT interpolates for the second firing of a
      // block and corrects per laser (within 0.2 deg).
      const double range = Eigen::Vector3f(q.x, q.y, q.z).norm();
      if (best <= 0.004 + 0.0035 * range) {
        ++matched;
        worst_dt_us = std::max(worst_dt_us, best_dt);
        worst_dp = std::max(worst_dp, best / std::max(1.0, range));
      }
    }
  }
  std::printf("decoded %zu of %zu simulated returns, %zu matched; worst time %.1f us, worst offset %.4f m/m\n",
              decoded, sim_points, matched, worst_dt_us, worst_dp);
  // The sweeps read back cover all but the first half sweep and the last one, which MRPT holds
  // at the end of the file. Both firings of every VLP-16 block are decoded (MRPT 2.5.8 alone
  // decodes the first: 48 %; docs/DECISIONS.md 61).
  EXPECT_GT(decoded, sim_points * 90 / 100);
  EXPECT_LE(decoded, sim_points) << "a return decoded twice (an MRPT that decodes both firings itself?)";
  EXPECT_EQ(matched, decoded) << "every decoded return is a simulated one, at its time and ring";
  EXPECT_LT(worst_dt_us, 100);
}

TEST(Velodyne, MissingPcapIsAClearError) {
  VelodyneParams p;
  p.pcap = "/nonexistent/x.pcap";
  try {
    VelodyneSource src(p);
    FAIL() << "opened a missing pcap";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.pcap"), std::string::npos) << e.what();
  }
}

TEST(Velodyne, DriverPublishesThePcapsSweeps) {
  const fs::path dir = testdata::freshDir("driver_velodyne");
  const auto sweeps = simulatedSweeps(1.0, 7);
  writePcap(sweeps, dir / "sim.pcap", true);
  const fs::path log = dir / "lidar.lcmlog";
  const auto r = testdata::runCmd(testdata::bin("gcslam-driver-velodyne") + " --config " + GCSLAM_SOURCE_DIR +
                                  "/configs/sim_demo.yaml --pcap " + (dir / "sim.pcap").string() +
                                  " --speed 0 --set drivers.velodyne.frame_id=vlp --lcm-url 'file://" +
                                  log.string() + "?mode=w'");
  ASSERT_EQ(r.code, 0) << r.output;
  ::lcm::LogFile f(log.string(), "r");
  ASSERT_TRUE(f.good());
  int scans = 0;
  int64_t last = 0;
  while (const ::lcm::LogEvent* e = f.readNextEvent()) {
    if (e->channel != "GCSLAM_LIDAR") continue;
    gcslam::lidar_scan_t m;
    ASSERT_GE(m.decode(e->data, 0, e->datalen), 0);
    const LidarScan s = gcslam::lcm::fromLcm(m);
    EXPECT_EQ(s.frame_id, "vlp");
    EXPECT_GT(s.points.size(), 3000u);
    EXPECT_GT(s.utime, last);
    last = s.utime;
    ++scans;
  }
  EXPECT_GE(scans, static_cast<int>(sweeps.size()) - 2) << r.output;
  EXPECT_NE(r.output.find("stamped by the sensor's GPS"), std::string::npos) << r.output;
}
