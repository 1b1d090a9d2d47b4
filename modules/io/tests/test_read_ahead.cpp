#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <variant>

#include "gcslam/io/read_ahead.hpp"

using namespace gcslam;

namespace {

/// A source of `n` events (every fifth a LiDAR scan) that throws a DamagedInput at event
/// `fail_at` (never if negative) and counts how far it has been read, from any thread.
class CountingSource : public io::EventSource {
 public:
  CountingSource(int n, int fail_at) : n_(n), fail_at_(fail_at) {}
  std::optional<SensorEvent> next() override {
    if (in_next_.exchange(true)) concurrent_ = true;  // two threads inside at once
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    const int i = read_;
    std::optional<SensorEvent> out;
    if (i == fail_at_) {
      in_next_ = false;
      throw io::DamagedInput(InputDamage{"counting", "event " + std::to_string(i), "made up damage"});
    }
    if (i < n_) {
      ++read_;
      if (i % 5 == 0) {
        LidarScan s;
        s.utime = 1000 * i;
        out = s;
      } else {
        ImuSample m;
        m.utime = 1000 * i;
        out = m;
      }
    }
    in_next_ = false;
    return out;
  }
  double progress() const override { return n_ ? static_cast<double>(read_) / n_ : 1.0; }
  std::string describe() const override {
    if (in_next_) concurrent_ = true;
    return "counting source";
  }
  int read() const { return read_; }
  bool concurrent() const { return concurrent_; }

 private:
  const int n_, fail_at_;
  std::atomic<int> read_{0};
  std::atomic<bool> in_next_{false};
  mutable std::atomic<bool> concurrent_{false};
};

int64_t utimeOf(const SensorEvent& e) {
  return std::visit([](const auto& x) { return x.utime; }, e);
}

}  // namespace

TEST(ReadAhead, HandsOutTheSourcesEventsInOrderWhileAtMostTwoScansWaitAndOtherCallsNeverOverlapTheReading) {
  auto owned = std::make_unique<CountingSource>(100, -1);
  CountingSource* src = owned.get();
  io::ReadAhead ahead(std::move(owned), /*max_scans=*/2);
  EXPECT_DOUBLE_EQ(ahead.progress(), 0.0);  // nothing handed out yet: the source's own figure
  int64_t expect = 0;
  for (int i = 0; i < 100; ++i) {
    const auto e = ahead.next();
    ASSERT_TRUE(e) << "event " << i;
    EXPECT_EQ(utimeOf(*e), expect);
    expect += 1000;
    if (i == 10) {
      // The thread reads ahead up to two scans beyond what was handed out (the scans at events
      // 15 and 20 wait: 21 events read), and no further.
      for (int k = 0; k < 500 && src->read() < 21; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      EXPECT_EQ(src->read(), 21);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      EXPECT_EQ(src->read(), 21);
      EXPECT_EQ(ahead.describe(), "counting source");
    }
    EXPECT_NEAR(ahead.progress(), (i + 1) / 100.0, 1e-12);  // as of the event handed out
  }
  EXPECT_FALSE(ahead.next());
  EXPECT_FALSE(ahead.next());  // after the end: the source's own answer
  EXPECT_FALSE(src->concurrent()) << "the source was used from two threads at once";
}

TEST(ReadAhead, ASourcesDamageReachesTheReaderAtTheEventWhereItHappened) {
  io::ReadAhead ahead(std::make_unique<CountingSource>(100, 7));
  for (int i = 0; i < 7; ++i) ASSERT_TRUE(ahead.next()) << "event " << i;
  try {
    ahead.next();
    FAIL() << "the damage at event 7 did not reach the reader";
  } catch (const io::DamagedInput& d) {
    EXPECT_EQ(d.damage.location, "event 7");
  }
}

TEST(ReadAhead, DestroyedHalfWayItStopsItsThread) {
  auto ahead = std::make_unique<io::ReadAhead>(std::make_unique<CountingSource>(1000000, -1));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(ahead->next());
  ahead.reset();  // joins; a thread left running would crash the test
  SUCCEED();
}
