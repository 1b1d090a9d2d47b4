#include "gcslam/lcm/node.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <numeric>
#include <stdexcept>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/state_io.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/common/timer.hpp"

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

void Node::setQueueCapacity(const std::string& channel, int messages) {
  bool found = false;
  for (size_t i = 0; i < handlers_.size(); ++i) {
    if (handlers_[i]->channel != channel) continue;
    subscriptions_[i]->setQueueCapacity(messages);
    found = true;
  }
  if (!found) throw std::logic_error(module_ + ": setQueueCapacity on " + channel + ", which it does not subscribe to");
}

void Node::setLateLimit(const std::string& channel, double seconds) {
  if (!(seconds >= 0)) throw std::invalid_argument(module_ + ": setLateLimit on " + channel + ": seconds must be >= 0");
  bool found = false;
  for (auto& h : handlers_) {
    if (h->channel != channel) continue;
    h->late_limit_us = static_cast<int64_t>(std::llround(seconds * 1e6));
    found = true;
  }
  if (!found) throw std::logic_error(module_ + ": setLateLimit on " + channel + ", which it does not subscribe to");
  late_limits_ = late_limits_ || seconds > 0;
}

void Node::noteWait(const ::lcm::ReceiveBuffer* rbuf) {
  // gcslam run hands every message over at once and must not depend on timing; a replayed
  // journal's messages are old by design.
  if (options_.execution != Execution::Background || replaying_ || rbuf->recv_utime <= 0) return;
  behind_s_ = 1e-6 * static_cast<double>(std::max<int64_t>(0, wallUtimeNow() - rbuf->recv_utime));
  behind_max_s_ = std::max(behind_max_s_, behind_s_);
}

void Node::dispatch(const ::lcm::ReceiveBuffer* rbuf, const std::string&, RawHandler* h) {
  Node& n = *h->node;
  if (h->late_limit_us > 0 && n.options_.execution == Execution::Background && !n.replaying_) {
    // Held for idle(): what else LCM has queued (the IMU's samples) goes first.
    if (h->held.size() >= kHeldMessages) n.skipHeld(*h, 1);
    h->held.push_back({std::string(static_cast<const char*>(rbuf->data), rbuf->data_size), rbuf->recv_utime});
    ++n.held_;
    return;
  }
  run(rbuf, h);
}

void Node::skipHeld(RawHandler& h, size_t count) {
  for (size_t k = 0; k < count && !h.held.empty(); ++k) {
    h.held.pop_front();
    --held_;
    ++in_;  // received, and said as skipped: not lost
    ++late_skipped_;
  }
}

bool Node::idle() {
  for (auto& hp : handlers_) {
    RawHandler& h = *hp;
    if (h.held.empty()) continue;
    // Behind by more than the limit: on to the newest, the ones before it skipped (how far
    // behind it was is the oldest's wait).
    const int64_t oldest_waited_us = wallUtimeNow() - h.held.front().recv_utime;
    behind_max_s_ = std::max(behind_max_s_, 1e-6 * static_cast<double>(oldest_waited_us));
    if (h.held.size() > 1 && oldest_waited_us > h.late_limit_us) skipHeld(h, h.held.size() - 1);
    RawHandler::Held m = std::move(h.held.front());
    h.held.pop_front();
    --held_;
    ::lcm::ReceiveBuffer rbuf{m.bytes.data(), static_cast<uint32_t>(m.bytes.size()), m.recv_utime};
    run(&rbuf, &h);
    return true;
  }
  return false;
}

void Node::run(const ::lcm::ReceiveBuffer* rbuf, RawHandler* h) {
  Node& n = *h->node;
  n.last_received_utime_ = std::max(n.last_received_utime_, rbuf->recv_utime);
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
    n.flushJournalLive();
    n.maybePublishStatus();
  } catch (...) {
    // A failed status report must never take the node down.
  }
}

void Node::timed(const std::function<void()>& work) {
  if (replaying_) {
    work();
    return;
  }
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
  if (seen_dropped_ > 0) s.values.emplace_back("seen_dropped", static_cast<double>(seen_dropped_));
  if (options_.execution == Execution::Background && !handlers_.empty()) {
    // How far behind its input the module is: the wait in LCM's queue of the last message it
    // handled, the longest so far, and what it skipped as too late (setLateLimit). A node that
    // hears nothing (the player's, the launcher's) has no input to be behind.
    s.values.emplace_back("behind_s", behind_s_);
    s.values.emplace_back("behind_max_s", behind_max_s_);
    if (late_limits_) s.values.emplace_back("late_skipped", static_cast<double>(late_skipped_));
  }
  if (reportsResume()) {
    s.values.emplace_back("resumed", 1.0);
    s.values.emplace_back("resume_ms", resume_.ms);
    s.values.emplace_back("resume_replayed_records", static_cast<double>(resume_.records));
    s.values.emplace_back("resume_torn_bytes", static_cast<double>(resume_.torn_bytes));
    // Where a source replaying to this node must start (gcslam launch --resume): the oldest of
    // the newest times its channels had handled; anything before it is dropped as seen.
    // Said for a while after the resume only: a module that starts later must not take an old
    // resume for a new one.
    const double since_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - resumed_at_).count();
    if (const auto from = resumedFromUtime(); from && since_s < kAdvertiseResumeS) {
      s.values.emplace_back("resume_utime", static_cast<double>(*from));
      s.values.emplace_back("resume_age_s", since_s);
    }
  }
  // Live only: how often and how fast the checkpoint is written (gcslam run's cuts depend on
  // the wall clock, so its status.json leaves them out).
  if (writer_ && options_.execution == Execution::Background) {
    const auto w = writer_->stats();
    s.values.emplace_back("checkpoint_writes", static_cast<double>(w.writes));
    s.values.emplace_back("checkpoint_failures", static_cast<double>(w.failures));
    s.values.emplace_back("checkpoint_queued", static_cast<double>(w.queued));
    s.values.emplace_back("checkpoint_write_ms_mean", w.writes ? w.total_ms / static_cast<double>(w.writes) : 0.0);
    s.values.emplace_back("checkpoint_write_ms_max", w.max_ms);
    s.values.emplace_back("checkpoint_mb", static_cast<double>(w.bytes) / (1024.0 * 1024.0));
    s.values.emplace_back("checkpoint_thread_ms", checkpoint_thread_ms_);
  }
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

// ---- checkpoint ---------------------------------------------------------------------------

namespace {
namespace fs = std::filesystem;
fs::path snapshotFile(const CheckpointOptions& o, const std::string& module) { return o.dir / (module + ".snap"); }
fs::path journalFile(const CheckpointOptions& o, const std::string& module) { return o.dir / (module + ".journal"); }
}  // namespace

checkpoint::Identity Node::checkpointIdentity() const {
  return {module_, options_.checkpoint.session, options_.checkpoint.config_hash};
}

std::optional<int64_t> Node::resumedFromUtime() const {
  int64_t from = INT64_MAX;
  for (const int64_t u : resumed_utime_)
    if (u != INT64_MIN) from = std::min(from, u);
  if (from == INT64_MAX) return std::nullopt;
  return from;
}

bool Node::seenBefore(size_t index, int64_t utime) {
  int64_t& newest = newest_utime_[index];
  // Without a checkpoint (gcslam run) only after a resume, so that its outputs stay as they were.
  const int64_t seen = checkpointing() && !replaying_ ? newest : resumed_ ? resumed_utime_[index] : INT64_MIN;
  if (utime <= seen) {
    ++seen_dropped_;
    return true;
  }
  newest = std::max(newest, utime);
  return false;
}

void Node::journalMessage(size_t index, std::string bytes) {
  if (!journal_ || replaying_) return;
  const ScopedTimer t(&checkpoint_thread_ms_);
  journal_->append(static_cast<uint8_t>(index), bytes);
}

void Node::journalRecord(uint8_t type, std::string payload) {
  if (type < kOwnRecords) throw std::logic_error("a module's own journal records are of type 128 or more");
  if (!journal_ || replaying_) return;
  const ScopedTimer t(&checkpoint_thread_ms_);
  journal_->append(type, payload);
}

void Node::flushJournalLive() {
  if (journal_ && writer_ && options_.checkpoint.trigger == CheckpointOptions::Trigger::Module &&
      journal_->bufferedBytes() > 0) {
    const ScopedTimer t(&checkpoint_thread_ms_);
    writer_->flush(*journal_);
  }
}

void Node::replayRecord(const checkpoint::Record& r) {
  throw std::runtime_error("a journal record of type " + std::to_string(r.type) + " this module does not write");
}

void Node::loadState(const std::string&, uint32_t, const std::string& file) {
  throw std::runtime_error(file + ": a state for a module that keeps none");
}

std::string Node::envelope() const {
  // The newest time handled per subscription (for drop_seen after a resume), then the module's state.
  ByteWriter w;
  w.put(static_cast<uint32_t>(newest_utime_.size()));
  for (const int64_t t : newest_utime_) w.put(t);
  const std::string state = saveState();
  w.putBytes(state.data(), state.size());
  return w.bytes();
}

void Node::loadEnvelope(const std::string& bytes, uint32_t version, const std::string& file) {
  ByteReader r(bytes, file);
  const auto n = r.get<uint32_t>("the number of channels");
  if (n != newest_utime_.size())
    r.fail("holds " + std::to_string(n) + " channels, the module subscribes to " + std::to_string(newest_utime_.size()));
  for (auto& t : newest_utime_) t = r.get<int64_t>("a channel's newest time");
  if (stateVersion() > 0) loadState(bytes.substr(r.position()), version, file);
}

void Node::replayJournal(const std::vector<checkpoint::Record>& records) {
  replaying_ = true;
  for (const auto& rec : records) {
    if (rec.type >= kOwnRecords) {
      replayRecord(rec);
    } else if (rec.type < handlers_.size()) {
      ::lcm::ReceiveBuffer rbuf{};
      rbuf.data = const_cast<char*>(rec.payload.data());
      rbuf.data_size = static_cast<uint32_t>(rec.payload.size());
      dispatch(&rbuf, handlers_[rec.type]->channel, handlers_[rec.type].get());
    } else {
      replaying_ = false;
      throw checkpoint::Refused("journal record at byte " + std::to_string(rec.offset) + " is of channel " +
                                std::to_string(rec.type) + ", the module subscribes to " +
                                std::to_string(handlers_.size()));
    }
  }
  replaying_ = false;
}

ResumeReport Node::resume(const CutPart* cut) {
  if (!checkpointing()) return {};
  const auto t0 = std::chrono::steady_clock::now();
  const CheckpointOptions& o = options_.checkpoint;
  fs::create_directories(o.dir);
  writer_ = std::make_unique<checkpoint::Writer>(
      o.trigger == CheckpointOptions::Trigger::Module ? Execution::Background : Execution::Inline);
  const fs::path snap = snapshotFile(o, module_), jour = journalFile(o, module_);
  const checkpoint::Identity id = checkpointIdentity();
  ResumeReport report;
  const bool has_snap = fs::exists(snap), has_jour = fs::exists(jour);
  if (!cut && !has_snap && !has_jour) {
    if (keepsJournal()) journal_ = std::make_unique<checkpoint::JournalWriter>(jour, id);
    report.summary = "no checkpoint in " + o.dir.string() + ": a fresh start";
    resume_ = report;
    return report;
  }
  if (keepsJournal() && !has_jour)
    throw checkpoint::Refused(jour.string() + ": missing, although " + (cut ? "the run's cut" : snap.string()) +
                              " exists (a checkpoint without its journal)");
  resumed_utime_.assign(newest_utime_.size(), INT64_MIN);
  if (cut) {
    if (cut->version > stateVersion())
      throw checkpoint::Refused("the run's cut holds " + module_ + " state version " + std::to_string(cut->version) +
                                " (this build reads 1 to " + std::to_string(stateVersion()) + ")");
    loadEnvelope(cut->state, cut->version, "the run's cut (" + module_ + ")");
  } else if (has_snap) {
    const checkpoint::Snapshot s = checkpoint::readSnapshot(snap, id, std::max<uint32_t>(1, stateVersion()));
    loadEnvelope(s.payload, s.version, snap.string());
  }
  if (keepsJournal()) {
    const uint64_t limit = cut ? cut->journal_bytes : UINT64_MAX;
    const checkpoint::JournalContents c = checkpoint::readJournal(jour, id, limit);
    if (cut && c.good_bytes != cut->journal_bytes)
      throw checkpoint::Refused(jour.string() + ": byte " + std::to_string(c.good_bytes) + ": ends before the run's cut (at byte " +
                                std::to_string(cut->journal_bytes) + ")");
    replayJournal(c.records);
    // The replay's newest times are the ones before the checkpoint (a snapshot may be older).
    report.records = static_cast<int64_t>(c.records.size());
    report.torn_bytes = c.torn_bytes;
    journal_ = std::make_unique<checkpoint::JournalWriter>(jour, c.good_bytes);
  }
  resumed_utime_ = newest_utime_;
  resumed_ = true;
  resumed_at_ = std::chrono::steady_clock::now();
  report.resumed = true;
  afterResume();
  // The cut's counters last: the replay and afterResume count nothing the run had not counted.
  if (cut && !cut->counters.empty()) restoreCounters(cut->counters);
  report.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  report.summary = "resumed from " + o.dir.string() + (cut ? " (the run's cut)" : "") +
                   (keepsJournal() ? ": " + std::to_string(report.records) + " journal records replayed" : "") +
                   (report.torn_bytes ? ", a torn last record of " + std::to_string(report.torn_bytes) +
                                            " bytes dropped (the crash cut it short)"
                                      : "");
  resume_ = report;
  return report;
}

std::string Node::encodeCounters() const {
  ByteWriter w;
  for (const int64_t c : {in_, out_, drops_, errors_, seen_dropped_}) w.put(c);
  w.put(busy_ms_);
  w.put(static_cast<uint8_t>(health_));
  state::put(w, last_message_);
  return w.bytes();
}

void Node::restoreCounters(const std::string& bytes) {
  ByteReader r(bytes, "the run's cut (" + module_ + " counters)");
  for (int64_t* c : {&in_, &out_, &drops_, &errors_, &seen_dropped_}) *c = r.get<int64_t>("a message counter");
  busy_ms_ = r.get<double>("the busy time");
  const auto health = r.get<uint8_t>("the health");
  if (health > static_cast<uint8_t>(ModuleHealth::Error)) r.fail("health " + std::to_string(health) + " is not one");
  health_ = static_cast<ModuleHealth>(health);
  last_message_ = state::getString(r, "the last message");
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the counters");
}

CutPart Node::cut() {
  CutPart part;
  if (!checkpointing()) return part;
  part.version = stateVersion();
  part.state = envelope();
  part.counters = encodeCounters();
  if (journal_) {
    journal_->flush();
    part.journal_bytes = journal_->durableBytes();
  }
  return part;
}

void Node::saveStateNow(std::function<void()> then) {
  if (!writer_ || stateVersion() == 0 || options_.checkpoint.trigger != CheckpointOptions::Trigger::Module) return;
  const ScopedTimer t(&checkpoint_thread_ms_);  // the encoding; the writing is on the writer's thread
  writer_->write(snapshotFile(options_.checkpoint, module_),
                 checkpoint::encodeSnapshot(checkpointIdentity(), stateVersion(), envelope()),
                 checkpoint::Writer::Kind::Replace, std::move(then));
}

void Node::discardCheckpoint() {
  std::error_code ec;
  fs::remove(snapshotFile(options_.checkpoint, module_), ec);
  fs::remove(journalFile(options_.checkpoint, module_), ec);
}

void Node::fail(const std::string& why) {
  if (!fatal_.empty()) return;
  fatal_ = why;
  health_ = ModuleHealth::Error;
  last_message_ = why;
  GCSLAM_ERROR(module_, why);
}

void Node::drainCheckpoint() {
  if (writer_) writer_->drain();
}

}  // namespace gcslam::lcm
