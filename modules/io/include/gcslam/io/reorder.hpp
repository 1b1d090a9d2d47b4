#pragma once
// Sensor events of a bag back in timestamp order (both ROS versions): a message's header stamp
// can be up to a second older than the time the recorder stored it under, so events wait in a
// one-second window. Events at the same time come out in one order whatever the bag's record
// order: IMU, wheel, GPS, then the scan that starts there.
#include <map>
#include <optional>
#include <utility>

#include "gcslam/common/types.hpp"
#include "gcslam/io/event_source.hpp"

namespace gcslam::io {

class ReorderWindow {
 public:
  static constexpr int64_t kWindowUs = 1'000'000;

  void push(SensorEvent e) {
    const int64_t t = eventUtime(e);
    newest_ = std::max(newest_, t);
    buffer_.emplace(std::pair{t, tieOrder(e)}, std::move(e));
  }
  /// The oldest event is a window older than the newest: it can go.
  bool ready() const { return !buffer_.empty() && newest_ - buffer_.begin()->first.first >= kWindowUs; }
  bool empty() const { return buffer_.empty(); }
  /// The oldest event (nullopt if none).
  std::optional<SensorEvent> pop() {
    if (buffer_.empty()) return std::nullopt;
    auto node = buffer_.extract(buffer_.begin());
    return std::move(node.mapped());
  }
  /// A bag source's next(): `read_one()` pushes what it read into this window and returns
  /// false at the end (then *done), or throws DamagedInput; reads until the oldest event may
  /// go. After damage the events read before it come out first, then the damage.
  template <class ReadOne>
  std::optional<SensorEvent> next(ReadOne&& read_one, bool* done, std::optional<DamagedInput>* pending) {
    while (!*done && !ready()) {
      try {
        if (!read_one()) *done = true;
      } catch (const DamagedInput& d) {
        *pending = d;
      }
    }
    if (empty() && *pending) {
      DamagedInput d = std::move(**pending);
      pending->reset();
      throw d;
    }
    return pop();
  }

 private:
  static int tieOrder(const SensorEvent& e) {
    if (std::holds_alternative<ImuSample>(e)) return 0;
    if (std::holds_alternative<WheelOdom>(e)) return 1;
    if (std::holds_alternative<GpsFix>(e)) return 2;
    return 3;
  }
  std::multimap<std::pair<int64_t, int>, SensorEvent> buffer_;
  int64_t newest_ = INT64_MIN;
};

}  // namespace gcslam::io
