#pragma once
// Base of every module's node: typed subscriptions that check a message's sizes, decode it and
// convert it to its plain type (convert.hpp) before a handler sees it, no exception escaping an
// LCM callback, counted drops and errors, per-message latency statistics and a periodic
// GCSLAM_STATUS report.
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "gcslam/common/log.hpp"
#include "gcslam/common/messages.hpp"
#include "gcslam/common/parallel.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/lcm/wire.hpp"

namespace gcslam::lcm {

struct NodeOptions {
  std::string status_channel = "GCSLAM_STATUS";
  double status_period_s = 1.0;  ///< [s] wall-clock period of status reports; <= 0 disables
  /// Inline for gcslam run (same input, same output, and no figure that depends on the
  /// machine); Background for a live process (common/parallel.hpp).
  Execution execution = Execution::Background;
  /// gcslam run's output folder, where a node writes the files it keeps (empty: a standalone
  /// process, which writes only where its own parameters say).
  std::filesystem::path out_dir{};
};

/// Per-message processing time statistics (all samples kept: a run has at most millions).
class LatencyStats {
 public:
  void add(double ms) { samples_.push_back(ms); }
  size_t count() const { return samples_.size(); }
  double mean() const;
  double percentile(double p) const;  ///< p in [0, 100]; 0 if empty
  double max() const;

 private:
  std::vector<double> samples_;
};

class Node {
 public:
  Node(::lcm::LCM& lcm, std::string module, NodeOptions options = {});
  virtual ~Node();
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  /// Subscribes `handler` to `channel` (a literal name, never containing '.', see STYLE.md).
  /// Each message is size-checked, decoded and converted by `convert` (its fromLcm unless
  /// given), which checks its content: a message that fails any step is dropped and counted
  /// with the reason, and `handler` is called with the plain value only. An exception the
  /// handler throws is caught, counted as an error and logged (throttled); one of type
  /// InvalidMessage is a drop.
  template <class Msg, class Handler>
  void subscribe(const std::string& channel, Handler handler) {
    subscribe<Msg>(channel, std::move(handler), [](const Msg& m) { return fromLcm(m); });
  }
  template <class Msg, class Handler, class Convert>
  void subscribe(const std::string& channel, Handler handler, Convert convert);

  /// Encodes and publishes; counts it.
  template <class Msg>
  void publish(const std::string& channel, const Msg& msg);

  /// Records a rejected input with a reason (throttled warning).
  void drop(const std::string& why);
  /// Records a warning (throttled) that becomes the status message.
  void warn(const std::string& text);

  ModuleStatus status() const;
  /// The module's own figures for its status (names carry their unit: `_rad`, `_m`, ...).
  virtual std::vector<std::pair<std::string, double>> statusValues() const { return {}; }
  void publishStatus();
  /// publishStatus() when the status period has passed (a node without subscriptions, such as
  /// the player, calls it from its own loop).
  void maybePublishStatus();
  /// End of input (offline runs): process what is still waiting. Default: nothing waits.
  virtual void finish() {}
  const std::string& module() const { return module_; }
  int64_t messagesIn() const { return in_; }
  int64_t messagesOut() const { return out_; }
  int64_t drops() const { return drops_; }
  int64_t errors() const { return errors_; }
  const LatencyStats& latency() const { return latency_; }
  /// [ms] total time spent in this node's handlers (per-scan cost = difference of two reads).
  double busyMs() const { return busy_ms_; }

 protected:
  ::lcm::LCM& lcm() { return lcm_; }
  const NodeOptions& options() const { return options_; }

 private:
  struct RawHandler {
    Node* node;
    std::string channel;
    std::function<void(const ::lcm::ReceiveBuffer*)> fn;
  };
  static void dispatch(const ::lcm::ReceiveBuffer* rbuf, const std::string& channel, RawHandler* h);
  void publishRaw(const std::string& channel, const void* data, int size);
  void timed(const std::function<void()>& work);

  ::lcm::LCM& lcm_;
  std::string module_;
  NodeOptions options_;
  std::vector<std::unique_ptr<RawHandler>> handlers_;
  std::vector<::lcm::Subscription*> subscriptions_;
  int64_t in_ = 0, out_ = 0, drops_ = 0, errors_ = 0;
  LatencyStats latency_;
  double busy_ms_ = 0;
  std::string last_message_;
  ModuleHealth health_ = ModuleHealth::Ok;
  log::Throttle warn_throttle_{5.0};
  std::chrono::steady_clock::time_point last_status_{};
};

template <class Msg, class Handler, class Convert>
void Node::subscribe(const std::string& channel, Handler handler, Convert convert) {
  auto h = std::make_unique<RawHandler>();
  h->node = this;
  h->channel = channel;
  h->fn = [this, channel, handler = std::move(handler), convert = std::move(convert)](const ::lcm::ReceiveBuffer* rbuf) {
    const auto check = wire::check<Msg>(rbuf->data, rbuf->data_size);
    if (!check.ok) {
      drop("message on " + channel + " rejected: " + check.error);
      return;
    }
    Msg msg;
    if (msg.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) < 0) {
      drop("message on " + channel + " failed to decode");
      return;
    }
    ++in_;
    timed([&] { handler(convert(msg)); });
  };
  subscriptions_.push_back(lcm_.subscribeFunction(channel, &Node::dispatch, h.get()));
  handlers_.push_back(std::move(h));
}

template <class Msg>
void Node::publish(const std::string& channel, const Msg& msg) {
  const int size = msg.getEncodedSize();
  std::vector<uint8_t> buf(static_cast<size_t>(size));
  msg.encode(buf.data(), 0, size);
  publishRaw(channel, buf.data(), size);
}

}  // namespace gcslam::lcm
