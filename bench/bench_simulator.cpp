// Simulator speed on one core (Embree runs with threads=1): rays/s of the LiDAR model,
// scans/s per scenario (every sensor, no output), and the wall time to stream a whole run.
// Usage: bench_simulator [--scans N] [--full SCENARIO]
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include <cmath>
#include <vector>

#include "gcslam/simulator/simulator.hpp"

using namespace gcslam;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  int scans = 200;
  std::string full;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--scans") && i + 1 < argc) scans = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--full") && i + 1 < argc) full = argv[++i];
    else {
      std::fprintf(stderr, "usage: %s [--scans N] [--full SCENARIO]\n", argv[0]);
      return 2;
    }
  }
  std::printf("%-6s %8s %9s %9s %8s %8s %14s %12s\n", "scene", "build_s", "rays/scan", "pts/scan",
              "ms/scan", "scans/s", "model Mrays/s", "cast Mrays/s");
  for (const char* name : {"demo", "park", "farm", "urban"}) {
    auto p = sim::ScenarioParams::preset(name);
    const auto t0 = Clock::now();
    sim::Simulator s(p);
    const double build = std::chrono::duration<double>(Clock::now() - t0).count();
    // LiDAR alone: sweeps spread over the route.
    const double span = s.trajectory().endTime() - s.trajectory().startTime() - 1;
    sim::LidarSim lidar(p.lidar, 1);
    size_t points = 0;
    const auto t1 = Clock::now();
    for (int k = 0; k < scans; ++k)
      points += lidar.scan(s.world(), s.trajectory(), s.trajectory().startTime() + span * k / scans, 0).points.size();
    const double dt = std::chrono::duration<double>(Clock::now() - t1).count();
    // Intersection alone: one sweep's rays (from the middle of the route) cast repeatedly.
    const int rings = static_cast<int>(sim::beamLayout(p.lidar.model).elevation_deg.size());
    const int cols = sim::beamLayout(p.lidar.model).columns;
    const Eigen::Isometry3d T = s.trajectory().pose(s.trajectory().startTime() + span / 2);
    std::vector<Eigen::Vector3f> o(1, T.translation().cast<float>() + Eigen::Vector3f(0, 0, 0.3f)), d;
    for (int c = 0; c < cols; ++c)
      for (int r = 0; r < rings; ++r) {
        const double az = 2 * M_PI * c / cols, el = sim::beamLayout(p.lidar.model).elevation_deg[r] * M_PI / 180;
        d.push_back((T.linear() * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el))).cast<float>());
      }
    std::vector<sim::Hit> hits;
    const auto t2 = Clock::now();
    const int reps = 50;
    for (int k = 0; k < reps; ++k) s.world().cast(o, d, static_cast<float>(p.lidar.max_range_m), hits);
    const double dc = std::chrono::duration<double>(Clock::now() - t2).count();
    std::printf("%-6s %8.2f %9lld %9.0f %8.2f %8.1f %14.2f %12.2f\n", name, build,
                static_cast<long long>(lidar.raysCast() / scans), double(points) / scans, 1e3 * dt / scans,
                scans / dt, lidar.raysCast() / dt / 1e6, reps * d.size() / dc / 1e6);
  }
  if (!full.empty()) {
    auto p = sim::ScenarioParams::preset(full);
    const auto t0 = Clock::now();
    sim::Simulator s(p);
    int64_t events = 0, n_scans = 0;
    while (auto e = s.next()) {
      ++events;
      if (std::holds_alternative<LidarScan>(*e)) ++n_scans;
    }
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    std::printf("whole %s run streamed: %lld scans, %lld events, %.0f s of data in %.1f s wall "
                "(%.1fx real time)\n",
                full.c_str(), static_cast<long long>(n_scans), static_cast<long long>(events),
                s.duration(), wall, s.duration() / wall);
  }
  return 0;
}
