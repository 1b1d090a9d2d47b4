#include "gcslam/lcm/node.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <numeric>

#include "gcslam/common/time.hpp"

namespace gcslam::lcm {

double LatencyStats::mean() const {
  if (samples_.empty()) return 0;
  return std::accumulate(samples_.begin(), samples_.end(), 0.0) / samples_.size();
}

double LatencyStats::percentile(double p) const {
  if (samples_.empty()) return 0;
  std::vector<double> s = samples_;
  const size_t k = std::min(s.size() - 1,
                            static_cast<size_t>(std::ceil(p / 100.0 * s.size())) - (p > 0 ? 1 : 0));
  std::nth_element(s.begin(), s.begin() + k, s.end());
  return s[k];
}

double LatencyStats::max() const {
  return samples_.empty() ? 0 : *std::max_element(samples_.begin(), samples_.end());
}

Node::Node(::lcm::LCM& lcm, std::string module, NodeOptions options)
    : lcm_(lcm), module_(std::move(module)), options_(std::move(options)) {
  last_status_ = std::chrono::steady_clock::now();
}

Node::~Node() {
  for (auto* s : subscriptions_) lcm_.unsubscribe(s);
}

void Node::dispatch(const ::lcm::ReceiveBuffer* rbuf, const std::string&, RawHandler* h) {
  Node& n = *h->node;
  try {
    h->fn(rbuf);
  } catch (const InvalidMessage& e) {
    n.drop(e.what());
  } catch (const std::exception& e) {
    ++n.errors_;
    n.health_ = ModuleHealth::Warn;
    n.warn("error handling message on " + h->channel + ": " + e.what());
  } catch (...) {
    ++n.errors_;
    n.health_ = ModuleHealth::Warn;
    n.warn("unknown error handling message on " + h->channel);
  }
  try {
    n.maybePublishStatus();
  } catch (...) {
    // A failed status report must never take the node down.
  }
}

void Node::timed(const std::function<void()>& work) {
  const auto t0 = std::chrono::steady_clock::now();
  work();
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  latency_.add(ms);
  busy_ms_ += ms;
}

void Node::publishRaw(const std::string& channel, const void* data, int size) {
  if (lcm_.publish(channel, data, static_cast<unsigned int>(size)) != 0) {
    warn("publish on " + channel + " failed (" + std::to_string(size) + " bytes)");
    return;
  }
  ++out_;
}

void Node::drop(const std::string& why) {
  ++drops_;
  warn(why);
}

void Node::warn(const std::string& text) {
  last_message_ = text;
  int64_t suppressed = 0;
  if (warn_throttle_.ready(&suppressed)) {
    GCSLAM_WARN(module_, text << (suppressed ? " (" + std::to_string(suppressed) +
                                                   " similar messages suppressed)"
                                             : std::string()));
  }
}

ModuleStatus Node::status() const {
  ModuleStatus s;
  s.utime = wallUtimeNow();
  s.module = module_;
  s.messages_in = in_;
  s.messages_out = out_;
  s.drops = drops_;
  s.errors = errors_;
  s.latency_mean_ms = latency_.mean();
  s.latency_p50_ms = latency_.percentile(50);
  s.latency_p99_ms = latency_.percentile(99);
  s.latency_max_ms = latency_.max();
  s.health = health_;
  s.message = last_message_;
  s.values = statusValues();
  return s;
}

void Node::publishStatus() { publish(options_.status_channel, toLcm(status())); }

void Node::maybePublishStatus() {
  if (options_.status_period_s <= 0) return;
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - last_status_).count() < options_.status_period_s)
    return;
  last_status_ = now;
  publishStatus();
}

}  // namespace gcslam::lcm
