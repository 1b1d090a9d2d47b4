#include <gtest/gtest.h>

#include <cmath>
#include <deque>

#include "gcslam/imu_t.hpp"
#include "gcslam/runtime/input.hpp"
#include "gcslam/runtime/modules.hpp"

using namespace gcslam;

namespace {
class FakeSource : public io::EventSource {
 public:
  explicit FakeSource(std::deque<SensorEvent> e) : events_(std::move(e)) {}
  std::optional<SensorEvent> next() override {
    if (events_.empty()) return std::nullopt;
    auto e = events_.front();
    events_.pop_front();
    return e;
  }
  double progress() const override { return -1; }
  std::string describe() const override { return "fake"; }

 private:
  std::deque<SensorEvent> events_;
};

ImuSample imuAt(int64_t t) {
  ImuSample s;
  s.utime = t;
  s.specific_force << 0, 0, 9.81;
  return s;
}
}  // namespace

TEST(EventInput, RejectsBadSamplesAndTimestampRewinds) {
  std::deque<SensorEvent> ev;
  ev.push_back(imuAt(1000));
  ImuSample bad = imuAt(2000);
  bad.specific_force.x() = NAN;
  ev.push_back(bad);
  ev.push_back(imuAt(3000));
  ev.push_back(imuAt(2500));  // rewind
  ev.push_back(imuAt(3000));  // duplicate of the last accepted
  ev.push_back(imuAt(4000));
  LidarScan scan;
  scan.utime = 3500;
  scan.points = {{1, 2, 3, 0, 0, 0}, {NAN, 0, 0, 0, 0, 0}};
  ev.push_back(scan);
  LidarScan empty;
  empty.utime = 3600;
  empty.points = {{NAN, 0, 0, 0, 0, 0}};
  ev.push_back(empty);

  runtime::EventInput in(std::make_unique<FakeSource>(ev), Channels{}, 1000000);
  std::vector<runtime::Encoded> out;
  while (auto m = in.next()) out.push_back(*m);
  ASSERT_EQ(out.size(), 4u);  // imu 1000, 3000, 4000 and the scan
  EXPECT_EQ(out[0].channel, "GCSLAM_IMU");
  EXPECT_EQ(out[3].channel, "GCSLAM_LIDAR");
  EXPECT_TRUE(out[3].is_scan);
  gcslam::imu_t decoded;
  ASSERT_GT(decoded.decode(out[2].bytes.data(), 0, static_cast<int>(out[2].bytes.size())), 0);
  EXPECT_EQ(decoded.utime, 4000);
  const auto rej = in.rejected();
  EXPECT_EQ(rej.at("imu: non-finite specific force"), 1);
  EXPECT_EQ(rej.at("imu: timestamp rewind"), 1);
  EXPECT_EQ(rej.at("imu: timestamp duplicate"), 1);
  EXPECT_EQ(rej.at("lidar_non_finite_points"), 2);
  EXPECT_EQ(rej.at("lidar: scan without finite points"), 1);
  EXPECT_EQ(in.counts().at("imu"), 3);
  EXPECT_EQ(in.timing().at("imu").at("rewinds"), 1);
}

TEST(Modules, TheRegistryHoldsEveryModuleOfThisBuildInPipelineOrder) {
  // gcslam run's registry (factories) and the config sections every process accepts (from
  // CMake) name the same modules, in the same order.
  std::vector<std::string> registered;
  for (const auto& m : runtime::availableModules()) registered.push_back(m.name);
  EXPECT_EQ(registered, stackModules());
  EXPECT_FALSE(registered.empty());
  EXPECT_THROW(runtime::findModule("nosuchmodule"), config::ConfigError);
}
