#pragma once
// Base of every module's node: typed subscriptions that check a message's sizes, decode it and
// convert it to its plain type (convert.hpp) before a handler sees it, no exception escaping an
// LCM callback, counted drops and errors, per-message latency statistics and a periodic
// GCSLAM_STATUS report.
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <deque>
#include <optional>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "gcslam/common/checkpoint.hpp"
#include "gcslam/common/checkpoint_writer.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/messages.hpp"
#include "gcslam/common/parallel.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/lcm/wire.hpp"

namespace gcslam::lcm {

/// Where and how a node keeps its checkpoint (docs/DECISIONS.md 78).
struct CheckpointOptions {
  std::filesystem::path dir;  ///< RUN/checkpoint; empty: the node keeps none
  std::string session;        ///< 32 hex digits: whose checkpoint it may resume from
  uint64_t config_hash = 0;   ///< of the module's config section (checkpoint::hashText)
  /// Who decides when the state is saved: the module (a live process: after each keyframe, its
  /// journal flushed after every message) or gcslam run, which takes every module's state at
  /// one input position (a cut, Node::cut).
  enum class Trigger { Module, Runner } trigger = Trigger::Module;
};

/// What a subscription does for the node's checkpoint.
struct Checkpointed {
  /// Into the node's journal before it is handled, replayed by a resumed node: No; Raw (the
  /// bytes as received); Converted (the converted value encoded again: what the conversion left
  /// out, a keyframe's cloud, stays out of the journal).
  enum class Journal { No, Raw, Converted } journal = Journal::No;
  /// With a checkpoint, a message no newer (by its utime) than the newest one handled on this
  /// channel (before the checkpoint, or since) has been seen: dropped and counted (a source that
  /// replays from an earlier time, gcslam launch --resume; the odometry publishing keyframes
  /// again for a module that resumed). For streams whose time strictly increases.
  bool drop_seen = false;
  /// A channel the module only listens to for its checkpoint (the odometry hears GCSLAM_STATUS
  /// for modules that resumed): not counted in messages_in nor in the handler latency.
  bool side_channel = false;
};

/// A node's part of a gcslam run cut: its state at that input position.
struct CutPart {
  uint32_t version = 0;        ///< of the state (0: none)
  std::string state;           ///< Node::stateVersion's format, with the channels' newest times
  uint64_t journal_bytes = 0;  ///< the journal's length at the cut (0: no journal)
  /// The node's counters (messages in and out, drops, errors, health, last message), so that a
  /// resumed run's status.json counts the whole run.
  std::string counters;
};

/// How a node came back from its checkpoint.
struct ResumeReport {
  bool resumed = false;
  double ms = 0;            ///< [ms] reading and restoring
  int64_t records = 0;      ///< journal records replayed
  uint64_t torn_bytes = 0;  ///< a journal's last record cut short by the crash (dropped)
  std::string summary;      ///< for the log
};

struct NodeOptions {
  std::string status_channel = "GCSLAM_STATUS";
  double status_period_s = 1.0;  ///< [s] wall-clock period of status reports; <= 0 disables
  /// Inline for gcslam run (same input, same output, and no figure that depends on the
  /// machine); Background for a live process (common/parallel.hpp).
  Execution execution = Execution::Background;
  /// gcslam run's output folder, where a node writes the files it keeps (empty: a standalone
  /// process, which writes only where its own parameters say).
  std::filesystem::path out_dir{};
  CheckpointOptions checkpoint{};
};

/// An LCM message's bytes.
template <class Msg>
std::string encodeMessage(const Msg& msg) {
  std::string bytes(static_cast<size_t>(msg.getEncodedSize()), '\0');
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}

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
  void subscribe(const std::string& channel, Handler handler, Checkpointed cp = {}) {
    subscribe<Msg>(channel, std::move(handler), [](const Msg& m) { return fromLcm(m); }, cp);
  }
  template <class Msg, class Handler, class Convert>
  void subscribe(const std::string& channel, Handler handler, Convert convert, Checkpointed cp = {});

  /// How many messages of `channel` (subscribed before) LCM holds for this node while its
  /// handler is busy. LCM's default is 30, and beyond it LCM drops what arrives without a word:
  /// a module whose handler can be busy for seconds (the mapping during a rebuild or a publish)
  /// sets a larger one. The memory is at most this many messages.
  void setQueueCapacity(const std::string& channel, int messages);
  /// Overload (a live process only; gcslam run hands every message over): the messages of
  /// `channel` (subscribed before) wait in a queue of the node's own, handled by idle() once
  /// LCM holds nothing else, oldest first. When the oldest has waited longer than `seconds` and
  /// newer ones wait behind it, all but the newest are skipped undecoded and counted
  /// (late_skipped on the status): a module fed faster than it can go catches up to what is
  /// recent instead of falling further behind. The newest is never skipped; the queue holds at
  /// most kHeldMessages (the oldest skipped beyond). 0: every message handled, as it comes.
  void setLateLimit(const std::string& channel, double seconds);
  /// A live process's loop, once LCM has no message ready: handles one held message
  /// (setLateLimit). False if none was held.
  bool idle();
  /// Messages held by setLateLimit, waiting for idle().
  bool holding() const { return held_ > 0; }
  /// [us] wall-clock time LCM received the last message handed to a handler (0: none yet).
  int64_t lastReceivedUtime() const { return last_received_utime_; }
  static constexpr size_t kHeldMessages = 30;  ///< as many as LCM's default queue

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

  // Checkpoints (decision 78). A module with state between messages keeps it as a snapshot
  // (stateVersion, saveState, loadState: written on its own trigger, saveStateNow), as a journal
  // of what it received (subscriptions with Checkpointed::journal, replayed on resume) and its
  // own records (journalRecord, replayRecord), or both.

  /// Restores the node from its checkpoint in options().checkpoint.dir (its files `<module>.snap`
  /// and `<module>.journal`), or from `cut` (gcslam run --resume); with no checkpoint there, a
  /// fresh start. Throws checkpoint::Refused naming the file and the byte.
  ResumeReport resume(const CutPart* cut = nullptr);
  /// gcslam run's cut: the state now, the journal on disk up to now.
  CutPart cut();
  /// The cut holding this node's last CutPart is on disk: what only older cuts needed may go.
  virtual void cutCommitted() {}
  /// Removes the node's checkpoint (--fresh); a module with files of its own removes them too.
  virtual void discardCheckpoint();
  const ResumeReport& resumeReport() const { return resume_; }
  /// Waits until the checkpoint files queued so far are written (or failing).
  void drainCheckpoint();
  /// Why the module cannot go on (empty while it can): its process ends with exit code 4
  /// (module_main), gcslam run with an error.
  const std::string& fatal() const { return fatal_; }
  const std::string& module() const { return module_; }
  int64_t messagesIn() const { return in_; }
  int64_t messagesOut() const { return out_; }
  int64_t drops() const { return drops_; }
  int64_t errors() const { return errors_; }
  /// Messages skipped as late (setLateLimit).
  int64_t lateSkipped() const { return late_skipped_; }
  const LatencyStats& latency() const { return latency_; }
  /// [ms] total time spent in this node's handlers (per-scan cost = difference of two reads).
  double busyMs() const { return busy_ms_; }
  /// The channels it subscribes to, in the order it subscribed.
  std::vector<std::string> channels() const {
    std::vector<std::string> out;
    for (const auto& h : handlers_) out.push_back(h->channel);
    return out;
  }

 protected:
  ::lcm::LCM& lcm() { return lcm_; }
  const NodeOptions& options() const { return options_; }

  /// Version of saveState's format (0: the module keeps no snapshot).
  virtual uint32_t stateVersion() const { return 0; }
  virtual std::string saveState() const { return {}; }
  /// Restores what saveState wrote in format `version` (<= stateVersion()). Throws
  /// std::runtime_error naming the field (ByteReader).
  virtual void loadState(const std::string& state, uint32_t version, const std::string& file);
  /// After a resume, before the first new message (the graph publishes its path again).
  virtual void afterResume() {}
  /// After a resume: from when the module missed messages, said as resume_utime on its status
  /// (the odometry publishes again the keyframes after it; a resumed launch's player starts
  /// there). Default: the oldest of the newest times its drop_seen subscriptions had handled.
  virtual std::optional<int64_t> resumedFromUtime() const;
  /// True if the module writes a journal (journaled subscriptions, or records of its own).
  virtual bool keepsJournal() const { return journaled_subscriptions_ > 0; }
  /// A record of the module's own (type >= kOwnRecords) into the journal.
  void journalRecord(uint8_t type, std::string payload);
  /// Replays a record of the module's own.
  virtual void replayRecord(const checkpoint::Record& r);
  /// The module's trigger: its state written now (a live process; nothing under gcslam run,
  /// which cuts). `then` runs once it is on disk (removing files only older states needed).
  void saveStateNow(std::function<void()> then = {});
  bool checkpointing() const { return !options_.checkpoint.dir.empty(); }
  /// A live process's checkpoint (its own trigger), whose catch-up figures its status reports;
  /// gcslam run's cuts leave its modules' figures as they are without a checkpoint.
  bool liveCheckpoint() const {
    return checkpointing() && options_.checkpoint.trigger == CheckpointOptions::Trigger::Module;
  }
  bool replaying() const { return replaying_; }
  /// A live process says on its status that and how it resumed; gcslam run says it once, in
  /// status.json's `resumes`, so that its modules' figures are those of an uninterrupted run.
  bool reportsResume() const { return resume_.resumed && options_.execution == Execution::Background; }
  checkpoint::Identity checkpointIdentity() const;
  /// Where the module's own checkpoint files are written (null without checkpoints).
  checkpoint::Writer* checkpointWriter() { return writer_.get(); }
  static constexpr uint8_t kOwnRecords = 128;
  /// The module cannot go on (fatal()); logged as an error.
  void fail(const std::string& why);

 private:
  struct RawHandler {
    Node* node;
    std::string channel;
    std::function<void(const ::lcm::ReceiveBuffer*)> fn;
    int64_t late_limit_us = 0;  ///< setLateLimit (0: none)
    struct Held {
      std::string bytes;
      int64_t recv_utime;
    };
    std::deque<Held> held;  ///< setLateLimit's queue, oldest first
  };
  /// A live process: how long the message waited (its receive time to now), for behind_s.
  void noteWait(const ::lcm::ReceiveBuffer* rbuf);
  /// The handler and what follows it (the journal to disk, the status), every error caught.
  static void run(const ::lcm::ReceiveBuffer* rbuf, RawHandler* h);
  void skipHeld(RawHandler& h, size_t n);
  static void dispatch(const ::lcm::ReceiveBuffer* rbuf, const std::string& channel, RawHandler* h);
  void publishRaw(const std::string& channel, const void* data, int size);
  void timed(const std::function<void()>& work);
  /// True (and counted) if a message of subscription `index` at `utime` was seen before a resume.
  bool seenBefore(size_t index, int64_t utime);
  void journalMessage(size_t index, std::string bytes);
  /// After a handler: a live node's journal goes to disk.
  void flushJournalLive();
  std::string envelope() const;
  std::string encodeCounters() const;
  void restoreCounters(const std::string& bytes);
  void loadEnvelope(const std::string& bytes, uint32_t version, const std::string& file);
  void replayJournal(const std::vector<checkpoint::Record>& records);

  ::lcm::LCM& lcm_;
  std::string module_;
  NodeOptions options_;
  std::vector<std::unique_ptr<RawHandler>> handlers_;
  std::vector<::lcm::Subscription*> subscriptions_;
  int64_t in_ = 0, out_ = 0, drops_ = 0, errors_ = 0, late_skipped_ = 0;
  /// [s] a live process: how long the last message handled had waited in LCM's queue, and the
  /// longest such wait (how far behind its input the module is)
  double behind_s_ = 0, behind_max_s_ = 0;
  bool late_limits_ = false;
  size_t held_ = 0;  ///< messages in the handlers' held queues
  int64_t last_received_utime_ = 0;
  LatencyStats latency_;
  double busy_ms_ = 0;
  std::string last_message_;
  ModuleHealth health_ = ModuleHealth::Ok;
  log::Throttle warn_throttle_{5.0};
  std::chrono::steady_clock::time_point last_status_{};
  // Checkpoint. journal_ before writer_: the writer's jobs use the journal, so it goes first.
  int journaled_subscriptions_ = 0;
  std::vector<int64_t> newest_utime_;  ///< by subscription, of drop_seen ones (INT64_MIN: none)
  std::vector<int64_t> resumed_utime_;  ///< newest_utime_ as the checkpoint had it
  bool replaying_ = false, resumed_ = false;
  std::chrono::steady_clock::time_point resumed_at_{};
  /// [ms] spent on the checkpoint in the module's own thread (encoding, journal appends), summed
  double checkpoint_thread_ms_ = 0;
  /// [s] how long after a resume its status says resume_utime (the odometry's catch-up and a
  /// resumed launch's player read it within seconds)
  static constexpr double kAdvertiseResumeS = 10.0;
  int64_t seen_dropped_ = 0;
  ResumeReport resume_;
  std::string fatal_;
  std::unique_ptr<checkpoint::JournalWriter> journal_;
  std::unique_ptr<checkpoint::Writer> writer_;
};

template <class Msg, class Handler, class Convert>
void Node::subscribe(const std::string& channel, Handler handler, Convert convert, Checkpointed cp) {
  auto h = std::make_unique<RawHandler>();
  h->node = this;
  h->channel = channel;
  const size_t index = handlers_.size();
  newest_utime_.push_back(INT64_MIN);
  if (cp.journal != Checkpointed::Journal::No) ++journaled_subscriptions_;
  h->fn = [this, index, cp, channel, handler = std::move(handler), convert = std::move(convert)](
              const ::lcm::ReceiveBuffer* rbuf) {
    if (!cp.side_channel) noteWait(rbuf);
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
    auto run = [&] {
      auto value = convert(msg);
      if (cp.drop_seen && seenBefore(index, value.utime)) return;
      if (cp.journal == Checkpointed::Journal::Raw)
        journalMessage(index, std::string(static_cast<const char*>(rbuf->data), rbuf->data_size));
      else if (cp.journal == Checkpointed::Journal::Converted)
        journalMessage(index, encodeMessage(toLcm(value)));
      handler(std::move(value));
    };
    if (cp.side_channel) return run();
    if (!replaying_) ++in_;
    timed(run);
  };
  subscriptions_.push_back(lcm_.subscribeFunction(channel, &Node::dispatch, h.get()));
  handlers_.push_back(std::move(h));
}

template <class Msg>
void Node::publish(const std::string& channel, const Msg& msg) {
  if (replaying_) return;  // a resumed node's replay repeats what it published before
  const int size = msg.getEncodedSize();
  std::vector<uint8_t> buf(static_cast<size_t>(size));
  msg.encode(buf.data(), 0, size);
  publishRaw(channel, buf.data(), size);
}

}  // namespace gcslam::lcm
