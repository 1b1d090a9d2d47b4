#include "gcslam/io/read_ahead.hpp"

#include <stdexcept>
#include <variant>

namespace gcslam::io {

ReadAhead::ReadAhead(std::unique_ptr<EventSource> src, size_t max_scans, size_t max_events)
    : src_(std::move(src)), max_scans_(max_scans), max_events_(max_events) {
  if (!src_) throw std::invalid_argument("ReadAhead: no source");
  if (max_scans_ < 1 || max_events_ < 1) throw std::invalid_argument("ReadAhead: it must hold at least one event");
}

ReadAhead::~ReadAhead() { pause(); }

void ReadAhead::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    changed_.wait(lock, [&] { return stop_ || (queue_.size() < max_events_ && scans_queued_ < max_scans_); });
    if (stop_) return;
    lock.unlock();
    Item item;
    try {
      item.event = src_->next();
    } catch (...) {
      item.error = std::current_exception();
    }
    item.progress = src_->progress();
    item.scan = item.event && std::holds_alternative<LidarScan>(*item.event);
    lock.lock();
    const bool last = !item.event;
    scans_queued_ += item.scan ? 1 : 0;
    queue_.push_back(std::move(item));
    changed_.notify_all();
    if (last) {
      ended_ = true;
      return;
    }
  }
}

void ReadAhead::pause() const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!thread_.joinable()) return;
    stop_ = true;
  }
  changed_.notify_all();
  thread_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  stop_ = false;
}

std::optional<SensorEvent> ReadAhead::next() {
  Item item;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    if (queue_.empty() && ended_) {
      // The end (or the error) was handed out already: the source itself says what follows.
      lock.unlock();
      pause();
      return src_->next();
    }
    if (!thread_.joinable() && !ended_) thread_ = std::thread([this] { run(); });
    changed_.wait(lock, [&] { return !queue_.empty(); });
    item = std::move(queue_.front());
    queue_.pop_front();
    scans_queued_ -= item.scan ? 1 : 0;
    progress_ = item.progress;
    delivered_ = true;
  }
  changed_.notify_all();
  if (!item.event && thread_.joinable()) thread_.join();  // it returned after reading the end
  if (item.error) std::rethrow_exception(item.error);
  return std::move(item.event);
}

double ReadAhead::progress() const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (delivered_) return progress_;
  }
  pause();
  return src_->progress();
}

int64_t ReadAhead::totalScans() const {
  pause();
  return src_->totalScans();
}

std::string ReadAhead::describe() const {
  pause();
  return src_->describe();
}

std::optional<std::vector<StampedPose>> ReadAhead::groundTruth() const {
  pause();
  return src_->groundTruth();
}

std::vector<InputDamage> ReadAhead::damage() const {
  pause();
  return src_->damage();
}

std::map<std::string, int64_t> ReadAhead::unused() const {
  pause();
  return src_->unused();
}

std::map<std::string, double> ReadAhead::truth() const {
  pause();
  return src_->truth();
}

}  // namespace gcslam::io
