#pragma once
// An EventSource read on a thread of its own, a bounded number of events ahead of its reader:
// the simulator's ray casting, a rawlog's deserialisation or a bag's decoding then runs beside
// the stack instead of before each message (issue 28). The events, their order and any error are
// those of the source itself: the thread only reads earlier. Memory: at most `max_scans` LiDAR
// scans and `max_events` events wait.
//
// Only next() and progress() overlap the thread; every other call first stops it (the events read
// so far stay queued), so the source is never used from two threads at once. progress() is the
// source's own figure as of the last event handed out.
#include <condition_variable>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>

#include "gcslam/io/event_source.hpp"

namespace gcslam::io {

class ReadAhead : public EventSource {
 public:
  explicit ReadAhead(std::unique_ptr<EventSource> src, size_t max_scans = 2, size_t max_events = 4096);
  ~ReadAhead() override;
  ReadAhead(const ReadAhead&) = delete;
  ReadAhead& operator=(const ReadAhead&) = delete;

  std::optional<SensorEvent> next() override;
  double progress() const override;
  int64_t totalScans() const override;
  std::string describe() const override;
  std::optional<std::vector<StampedPose>> groundTruth() const override;
  std::vector<InputDamage> damage() const override;
  std::map<std::string, int64_t> unused() const override;
  std::map<std::string, double> truth() const override;

 private:
  struct Item {
    std::optional<SensorEvent> event;  ///< nullopt: the source's end (or its error)
    std::exception_ptr error;
    double progress = -1;
    bool scan = false;
  };
  void run();
  /// Stops the thread (what it read stays queued); the next next() starts it again.
  void pause() const;

  std::unique_ptr<EventSource> src_;
  const size_t max_scans_, max_events_;
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  std::deque<Item> queue_;
  size_t scans_queued_ = 0;
  bool ended_ = false;          ///< the thread read the end or an error: it reads no more
  mutable bool stop_ = false;
  mutable std::thread thread_;
  double progress_ = -1;        ///< of the last event handed out
  bool delivered_ = false;
};

}  // namespace gcslam::io
