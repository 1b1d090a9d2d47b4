#include "module_thread.hpp"

#include <stdexcept>

namespace gcslam::runtime {

ModuleThread::ModuleThread(::lcm::LCM& run, size_t capacity) : run_(run), capacity_(capacity) {
  if (!lcm_.good()) throw std::runtime_error("cannot create a module thread's in-process memq:// LCM");
  if (capacity_ < 1) throw std::invalid_argument("a module thread's queue must hold at least one message");
  outputs_ = lcm_.subscribeFunction(".*", &ModuleThread::hold, this);
  thread_ = std::thread([this] { loop(); });
}

ModuleThread::~ModuleThread() {
  stop();
  for (auto* s : forwards_) run_.unsubscribe(s);
  if (outputs_) lcm_.unsubscribe(outputs_);
}

void ModuleThread::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    quit_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void ModuleThread::attach(lcm::Node& node) {
  std::lock_guard<std::mutex> lock(mutex_);
  node_ = &node;
  inputs_ = node.channels();
  for (const auto& ch : inputs_) forwards_.push_back(run_.subscribeFunction(ch, &ModuleThread::forward, this));
}

void ModuleThread::forward(const ::lcm::ReceiveBuffer* rbuf, const std::string& channel, ModuleThread* self) {
  std::string bytes(static_cast<const char*>(rbuf->data), rbuf->data_size);
  self->post([self, channel, bytes = std::move(bytes)] {
    self->lcm_.publish(channel, bytes.data(), static_cast<unsigned>(bytes.size()));
  });
}

void ModuleThread::hold(const ::lcm::ReceiveBuffer* rbuf, const std::string& channel, ModuleThread* self) {
  // The thread's own LCM also carries the messages handed to the node: those are not outputs.
  for (const auto& in : self->inputs_)
    if (in == channel) return;
  std::lock_guard<std::mutex> lock(self->held_mutex_);
  self->held_.emplace_back(channel, std::string(static_cast<const char*>(rbuf->data), rbuf->data_size));
}

void ModuleThread::post(std::function<void()> task) {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return tasks_.size() < capacity_ || quit_; });
  if (quit_) throw std::logic_error("a message for a module thread that has stopped");
  tasks_.push_back(std::move(task));
  changed_.notify_all();
}

void ModuleThread::call(const std::function<void()>& fn) {
  post(fn);
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return (tasks_.empty() && !busy_) || quit_; });
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
}

void ModuleThread::deliver() {
  std::vector<std::pair<std::string, std::string>> out;
  {
    std::lock_guard<std::mutex> lock(held_mutex_);
    out.swap(held_);
  }
  for (const auto& [channel, bytes] : out) run_.publish(channel, bytes.data(), static_cast<unsigned>(bytes.size()));
}

void ModuleThread::loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    changed_.wait(lock, [&] { return !tasks_.empty() || quit_; });
    if (quit_) return;
    std::function<void()> task = std::move(tasks_.front());
    tasks_.pop_front();
    busy_ = true;
    lock.unlock();
    try {
      task();
      // The message to the node, and what the node or the task published, handled (memq://
      // delivers on handle only).
      while (lcm_.handleTimeout(0) > 0) {
      }
    } catch (...) {
      std::lock_guard<std::mutex> error_lock(mutex_);
      if (!error_) error_ = std::current_exception();
    }
    if (node_) busy_ms_ = node_->busyMs();
    lock.lock();
    busy_ = false;
    changed_.notify_all();
  }
}

}  // namespace gcslam::runtime
