#pragma once
// gcslam run's module on a thread of its own (docs/DECISIONS.md 88): the mapping, whose outputs
// no other module hears, beside the odometry instead of after it on the same thread.
//
// What the run's LCM carries on the module's channels is copied into a bounded queue (a full
// queue makes the runner wait: nothing is dropped); the thread hands each message to the node on
// an LCM of its own, in the order it came, so the node sees what it would see inline and its
// outputs are the same. What it publishes is held and goes onto the run's LCM at the runner's
// next deliver(); only that moment depends on timing. Every other call into the node (finish,
// its status, a cut, a resume) goes through call(), on the thread, after the messages before it.
#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "gcslam/lcm/node.hpp"

namespace gcslam::runtime {

class ModuleThread {
 public:
  /// `capacity`: messages that may wait for the node (its memory: a 64-beam keyframe is about
  /// 0.4 MB).
  ModuleThread(::lcm::LCM& run, size_t capacity);
  ~ModuleThread();
  ModuleThread(const ModuleThread&) = delete;
  ModuleThread& operator=(const ModuleThread&) = delete;

  /// The LCM the node is made on.
  ::lcm::LCM& lcm() { return lcm_; }
  /// The node made on lcm(): its channels are forwarded from the run's LCM from now on.
  void attach(lcm::Node& node);
  /// Runs `fn` on the thread after every message queued before, and waits for it; what it (or a
  /// message before it) threw is rethrown here.
  void call(const std::function<void()>& fn);
  /// What the node published so far, onto the run's LCM (the runner's thread only).
  void deliver();
  /// [ms] the node's handler time so far, as of the last message it finished.
  double busyMs() const { return busy_ms_.load(); }
  /// Ends the thread; what is still queued is dropped (the run failed, or every call returned).
  /// The node may then be destroyed, before this object.
  void stop();

 private:
  void post(std::function<void()> task);
  void loop();
  static void forward(const ::lcm::ReceiveBuffer* rbuf, const std::string& channel, ModuleThread* self);
  static void hold(const ::lcm::ReceiveBuffer* rbuf, const std::string& channel, ModuleThread* self);

  ::lcm::LCM& run_;
  ::lcm::LCM lcm_{"memq://"};
  const size_t capacity_;
  lcm::Node* node_ = nullptr;
  std::vector<std::string> inputs_;
  std::vector<::lcm::Subscription*> forwards_;
  ::lcm::Subscription* outputs_ = nullptr;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::function<void()>> tasks_;
  bool busy_ = false, quit_ = false;
  std::exception_ptr error_;
  std::mutex held_mutex_;
  std::vector<std::pair<std::string, std::string>> held_;  ///< (channel, bytes) the node published
  std::atomic<double> busy_ms_{0};
  std::thread thread_;
};

}  // namespace gcslam::runtime
