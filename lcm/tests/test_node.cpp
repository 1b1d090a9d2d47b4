#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "gcslam/lcm/catch_up.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/lcm/node.hpp"

using namespace gcslam;

namespace {
void drain(::lcm::LCM& lcm) {
  while (lcm.handleTimeout(0) > 0) {
  }
}
}  // namespace

TEST(Node, DispatchesDropsAndSurvivesHandlerErrors) {
  ::lcm::LCM lcm("memq://");
  ASSERT_TRUE(lcm.good());
  gcslam::lcm::Node node(lcm, "test", gcslam::lcm::NodeOptions{"GCSLAM_STATUS", 0});
  int handled = 0;
  node.subscribe<gcslam::imu_t>("GCSLAM_IMU", [&](const ImuSample& m) {
    ++handled;
    if (m.utime == 13) throw std::runtime_error("bad sample");
  });
  std::vector<ModuleStatus> statuses;
  gcslam::lcm::Node listener(lcm, "listener", gcslam::lcm::NodeOptions{"GCSLAM_STATUS", 0});
  listener.subscribe<gcslam::status2_t>("GCSLAM_STATUS", [&](const ModuleStatus& s) { statuses.push_back(s); });

  ImuSample s;
  s.utime = 12;
  node.publish("GCSLAM_IMU", gcslam::lcm::toLcm(s));
  drain(lcm);
  s.utime = 13;
  node.publish("GCSLAM_IMU", gcslam::lcm::toLcm(s));  // handler throws: caught, counted
  drain(lcm);
  const uint8_t junk[5] = {1, 2, 3, 4, 5};
  lcm.publish("GCSLAM_IMU", junk, sizeof junk);  // dropped before decode
  drain(lcm);
  // A forged huge string length in an otherwise valid message is dropped, not decoded.
  auto enc = gcslam::lcm::toLcm(s);
  std::vector<uint8_t> buf(enc.getEncodedSize());
  enc.encode(buf.data(), 0, static_cast<int>(buf.size()));
  buf[16] = 0x7F;
  lcm.publish("GCSLAM_IMU", buf.data(), static_cast<unsigned>(buf.size()));
  drain(lcm);
  // A message that decodes but whose content its conversion refuses never reaches the handler.
  s.utime = 14;
  s.angular_velocity.x() = std::nan("");
  node.publish("GCSLAM_IMU", gcslam::lcm::toLcm(s));
  drain(lcm);

  EXPECT_EQ(handled, 2);
  EXPECT_EQ(node.messagesIn(), 3);
  EXPECT_EQ(node.errors(), 1);
  EXPECT_EQ(node.drops(), 3);
  EXPECT_EQ(node.latency().count(), 1u) << "only completed handlers are timed";

  node.publishStatus();
  drain(lcm);
  ASSERT_EQ(statuses.size(), 1u);
  EXPECT_EQ(statuses[0].module, "test");
  EXPECT_EQ(statuses[0].drops, 3);
  EXPECT_EQ(statuses[0].errors, 1);
  EXPECT_EQ(statuses[0].health, ModuleHealth::Warn);
  EXPECT_FALSE(statuses[0].message.empty());
}

namespace {
double statusValue(const ModuleStatus& s, const std::string& name) {
  for (const auto& [n, v] : s.values)
    if (n == name) return v;
  return std::nan("");
}
}  // namespace

TEST(Node, ALiveNodeSaysHowLongItsInputWaitedAndCatchesUpToTheNewestWhenFarBehind) {
  for (const auto execution : {Execution::Background, Execution::Inline}) {
    SCOPED_TRACE(execution == Execution::Background ? "live" : "gcslam run");
    ::lcm::LCM lcm("memq://");
    gcslam::lcm::Node node(lcm, "test", gcslam::lcm::NodeOptions{"GCSLAM_STATUS", 0, execution});
    std::vector<int64_t> handled;
    node.subscribe<gcslam::imu_t>("GCSLAM_IMU", [&](const ImuSample& m) { handled.push_back(m.utime); });
    EXPECT_THROW(node.setLateLimit("GCSLAM_LIDAR", 0.3), std::logic_error) << "not subscribed";
    node.setLateLimit("GCSLAM_IMU", 0.3);
    const bool live = execution == Execution::Background;
    auto send = [&](int64_t utime) {
      ImuSample s;
      s.utime = utime;
      node.publish("GCSLAM_IMU", gcslam::lcm::toLcm(s));
    };
    auto idle = [&] {
      while (node.idle()) {
      }
    };
    send(1);
    send(2);
    drain(lcm);
    EXPECT_EQ(node.holding(), live) << "a live node holds them until LCM has nothing else";
    idle();  // on time: both, in order
    EXPECT_EQ(handled, (std::vector<int64_t>{1, 2}));
    for (int64_t t = 3; t <= 5; ++t) send(t);
    std::this_thread::sleep_for(std::chrono::milliseconds(700));  // these three wait 0.7 s
    send(6);
    drain(lcm);
    idle();
    const ModuleStatus st = node.status();
    EXPECT_EQ(node.messagesIn(), 6) << "a skipped message was received: not lost";
    if (live) {
      EXPECT_EQ(handled, (std::vector<int64_t>{1, 2, 6})) << "on to the newest, the late ones skipped";
      EXPECT_EQ(node.lateSkipped(), 3);
      EXPECT_EQ(statusValue(st, "late_skipped"), 3);
      EXPECT_GE(statusValue(st, "behind_max_s"), 0.6) << "the longest wait is said";
      EXPECT_LT(statusValue(st, "behind_s"), 0.3) << "the last message handled came on time";
      // However late, the newest alone is handled.
      send(7);
      drain(lcm);
      std::this_thread::sleep_for(std::chrono::milliseconds(400));
      idle();
      EXPECT_EQ(handled.back(), 7);
      EXPECT_EQ(node.lateSkipped(), 3);
    } else {
      // gcslam run hands every message over and says nothing that depends on timing.
      EXPECT_FALSE(node.idle());
      EXPECT_EQ(handled, (std::vector<int64_t>{1, 2, 3, 4, 5, 6}));
      EXPECT_EQ(node.lateSkipped(), 0);
      EXPECT_TRUE(std::isnan(statusValue(st, "behind_max_s")));
      EXPECT_TRUE(std::isnan(statusValue(st, "late_skipped")));
    }
  }
}

TEST(LatencyStats, Percentiles) {
  gcslam::lcm::LatencyStats l;
  for (int i = 1; i <= 100; ++i) l.add(i);
  EXPECT_DOUBLE_EQ(l.percentile(50), 50);
  EXPECT_DOUBLE_EQ(l.percentile(99), 99);
  EXPECT_DOUBLE_EQ(l.percentile(100), 100);
  EXPECT_DOUBLE_EQ(l.max(), 100);
  EXPECT_DOUBLE_EQ(l.mean(), 50.5);
}

TEST(CatchUp, AfterAResumeKeyframesBeyondAGapWaitUntilItIsFilledAndComeInIdOrder) {
  struct Kf {
    int64_t id;
  };
  auto ids = [](const std::vector<Kf>& v) {
    std::vector<int64_t> out;
    for (const auto& k : v) out.push_back(k.id);
    return out;
  };
  gcslam::lcm::CatchUp<Kf> c(60.0);
  c.open(4);  // resumed with keyframes up to 4; 5 and 6 came while it was down
  EXPECT_TRUE(c.offer({7}).empty());  // new, beyond the gap: held
  EXPECT_TRUE(c.offer({3}).empty());  // a repeat
  EXPECT_EQ(ids(c.offer({5})), (std::vector<int64_t>{5}));
  EXPECT_EQ(ids(c.offer({6})), (std::vector<int64_t>{6, 7}));
  EXPECT_TRUE(c.offer({6}).empty());
  EXPECT_EQ(c.repeated(), 2);
  EXPECT_EQ(c.gaps(), 0);
  EXPECT_EQ(ids(c.offer({8})), (std::vector<int64_t>{8}));

  // When the wait runs out, the held ones go on and the gap is counted.
  gcslam::lcm::CatchUp<Kf> d(0.0);
  d.open(4);
  EXPECT_EQ(ids(d.offer({7})), (std::vector<int64_t>{7}));
  EXPECT_EQ(d.gaps(), 2);
  // Without a resume nothing waits.
  gcslam::lcm::CatchUp<Kf> e(60.0);
  EXPECT_EQ(ids(e.offer({0})), (std::vector<int64_t>{0}));
  EXPECT_EQ(ids(e.offer({2})), (std::vector<int64_t>{2}));
  EXPECT_EQ(e.gaps(), 1);
}
