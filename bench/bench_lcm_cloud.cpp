// Cost of moving one 120k-point LiDAR scan (an HDL-64E sweep) through in-process LCM:
// conversion, encode, wire check + decode, and publish + dispatch on memq:// end to end.
#include <benchmark/benchmark.h>

#include <random>

#include "gcslam/lcm/convert.hpp"
#include "gcslam/lcm/node.hpp"

using namespace gcslam;

namespace {
LidarScan cloud(size_t n) {
  LidarScan s;
  s.utime = 1317042651106324;
  s.num_rings = 64;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-50, 50);
  s.points.resize(n);
  for (size_t i = 0; i < n; ++i)
    s.points[i] = {u(rng), u(rng), u(rng) * 0.05f, 30, static_cast<int16_t>(i % 64), 1e-7f * i};
  return s;
}
constexpr size_t kPoints = 120000;
}  // namespace

static void BM_ToLcm(benchmark::State& st) {
  const LidarScan s = cloud(kPoints);
  for (auto _ : st) benchmark::DoNotOptimize(gcslam::lcm::toLcm(s));
}
BENCHMARK(BM_ToLcm)->Unit(benchmark::kMillisecond);

static void BM_Encode(benchmark::State& st) {
  const auto m = gcslam::lcm::toLcm(cloud(kPoints));
  std::vector<uint8_t> buf(m.getEncodedSize());
  for (auto _ : st) benchmark::DoNotOptimize(m.encode(buf.data(), 0, static_cast<int>(buf.size())));
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(buf.size()));
}
BENCHMARK(BM_Encode)->Unit(benchmark::kMillisecond);

static void BM_CheckAndDecode(benchmark::State& st) {
  const auto m = gcslam::lcm::toLcm(cloud(kPoints));
  std::vector<uint8_t> buf(m.getEncodedSize());
  m.encode(buf.data(), 0, static_cast<int>(buf.size()));
  for (auto _ : st) {
    const auto r = gcslam::lcm::wire::check<gcslam::lidar_scan_t>(buf.data(), static_cast<int64_t>(buf.size()));
    gcslam::lidar_scan_t d;
    benchmark::DoNotOptimize(r.ok && d.decode(buf.data(), 0, static_cast<int>(buf.size())) > 0);
  }
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(buf.size()));
}
BENCHMARK(BM_CheckAndDecode)->Unit(benchmark::kMillisecond);

static void BM_FromLcm(benchmark::State& st) {
  const auto m = gcslam::lcm::toLcm(cloud(kPoints));
  for (auto _ : st) benchmark::DoNotOptimize(gcslam::lcm::fromLcm(m));
}
BENCHMARK(BM_FromLcm)->Unit(benchmark::kMillisecond);

// Publisher node -> memq -> subscriber node (size check, decode, conversion with its content
// checks, handler), as in `gcslam run`.
static void BM_PublishDispatchMemq(benchmark::State& st) {
  ::lcm::LCM lcm("memq://");
  gcslam::lcm::Node pub(lcm, "pub", gcslam::lcm::NodeOptions{"GCSLAM_STATUS", 0});
  gcslam::lcm::Node sub(lcm, "sub", gcslam::lcm::NodeOptions{"GCSLAM_STATUS", 0});
  size_t received = 0;
  sub.subscribe<gcslam::lidar_scan_t>("GCSLAM_LIDAR", [&](const gcslam::LidarScan& s) { received += s.points.size(); });
  const auto m = gcslam::lcm::toLcm(cloud(kPoints));
  for (auto _ : st) {
    pub.publish("GCSLAM_LIDAR", m);
    while (lcm.handleTimeout(0) > 0) {
    }
  }
  if (received != kPoints * st.iterations()) st.SkipWithError("messages lost");
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(m.getEncodedSize()));
}
BENCHMARK(BM_PublishDispatchMemq)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
