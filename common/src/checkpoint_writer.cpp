#include "gcslam/common/checkpoint_writer.hpp"

#include <algorithm>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"

namespace gcslam::checkpoint {
namespace fs = std::filesystem;

namespace {
constexpr auto kRetryPeriod = std::chrono::milliseconds(500);  ///< a failing job tried again after
constexpr int kRetriesAtExit = 3;  ///< a failing job's last attempts when the writer is destroyed
}  // namespace

Writer::Writer(Execution execution) : execution_(execution) {
  if (execution_ == Execution::Background) thread_ = std::thread([this] { loop(); });
}

Writer::~Writer() {
  if (execution_ == Execution::Background) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_all();
    thread_.join();
    return;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  for (int attempt = 0; attempt < kRetriesAtExit && !jobs_.empty();)
    if (runFront(lock) == Outcome::Kept) ++attempt;
}

void Writer::write(const fs::path& path, std::string bytes, Kind kind, std::function<void()> then) {
  Job j;
  j.then = std::move(then);
  j.op = Job::Op::Write;
  j.path = path;
  j.bytes = std::move(bytes);
  j.kind = kind;
  enqueue(std::move(j));
}

void Writer::remove(const fs::path& path) {
  Job j;
  j.op = Job::Op::Remove;
  j.path = path;
  enqueue(std::move(j));
}

void Writer::flush(JournalWriter& journal) {
  Job j;
  j.op = Job::Op::Flush;
  j.path = journal.path();
  j.journal = &journal;
  enqueue(std::move(j));
}

void Writer::enqueue(Job job) {
  std::unique_lock<std::mutex> lock(mutex_);
  // A queued job (not started: a running one is off the queue) that this one makes redundant
  // takes its place.
  for (size_t i = 0; i < jobs_.size(); ++i) {
    Job& q = jobs_[i];
    if (q.path != job.path || q.op != job.op) continue;
    if (job.op == Job::Op::Flush) return;  // one flush writes whatever is buffered by then
    if (job.op == Job::Op::Write && job.kind == Kind::Replace && q.kind == Kind::Replace) {
      q.bytes = std::move(job.bytes);
      q.then = std::move(job.then);
      return;
    }
  }
  jobs_.push_back(std::move(job));
  stats_.queued = static_cast<int64_t>(jobs_.size());
  if (execution_ == Execution::Background) {
    wake_.notify_one();
    return;
  }
  // Inline: everything queued now, a failing Keep job first (it stays queued for the next call).
  while (!jobs_.empty() && runFront(lock) != Outcome::Kept) {
  }
}

Writer::Outcome Writer::runFront(std::unique_lock<std::mutex>& lock) {
  // Off the queue while it runs (the queue may grow meanwhile; `then` may queue jobs).
  Job job = std::move(jobs_.front());
  jobs_.pop_front();
  running_job_ = true;
  lock.unlock();
  const auto t0 = std::chrono::steady_clock::now();
  std::string error;
  uint64_t bytes = 0;
  try {
    switch (job.op) {
      case Job::Op::Write:
        writeFileAtomic(job.path, job.bytes);
        bytes = job.bytes.size();
        break;
      case Job::Op::Remove: {
        std::error_code ec;
        fs::remove(job.path, ec);
        break;
      }
      case Job::Op::Flush:
        bytes = job.journal->bufferedBytes();
        job.journal->flush();
        break;
    }
  } catch (const std::exception& e) {
    error = e.what();
  }
  if (error.empty() && job.then) job.then();
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  lock.lock();
  running_job_ = false;
  const std::string key = job.path.string();
  if (error.empty()) {
    ++stats_.writes;
    stats_.bytes += bytes;
    stats_.total_ms += ms;
    stats_.max_ms = std::max(stats_.max_ms, ms);
    if (failing_files_.erase(key)) {
      GCSLAM_INFO("checkpoint", key << " written again");
      if (failing_files_.empty()) stats_.failing.clear();
    }
  } else {
    ++stats_.failures;
    stats_.failing = error;
    if (failing_files_.insert(key).second)
      GCSLAM_WARN("checkpoint", error << (job.op == Job::Op::Write && job.kind == Kind::Replace
                                              ? "; the previous version stays, the next one will be tried"
                                              : "; kept, and tried again until it is written"));
  }
  // A failed snapshot is superseded by the next one; anything else waits at the front for a retry.
  const Outcome outcome = error.empty()                                              ? Outcome::Done
                          : job.op == Job::Op::Write && job.kind == Kind::Replace ? Outcome::Dropped
                                                                                   : Outcome::Kept;
  if (outcome == Outcome::Kept) jobs_.push_front(std::move(job));
  stats_.queued = static_cast<int64_t>(jobs_.size());
  idle_.notify_all();
  return outcome;
}

void Writer::loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  int retries_at_exit = 0;
  while (true) {
    wake_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
    if (jobs_.empty()) return;  // stopping, nothing left
    if (runFront(lock) != Outcome::Kept) continue;
    if (stopping_ && ++retries_at_exit >= kRetriesAtExit) return;
    // A failing job: wait before trying it again (a new job or the end wakes earlier).
    wake_.wait_for(lock, kRetryPeriod);
  }
}

void Writer::drain() {
  std::unique_lock<std::mutex> lock(mutex_);
  if (execution_ == Execution::Inline) return;  // jobs run when queued
  const int64_t failures_before = stats_.failures;
  // A running job is off the queue: the queue empty is not enough.
  idle_.wait(lock, [&] { return !running_job_ && (jobs_.empty() || stats_.failures > failures_before); });
}

Writer::Stats Writer::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

}  // namespace gcslam::checkpoint
