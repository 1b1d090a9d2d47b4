#pragma once
// Where a module's checkpoint files are written: on a thread of its own in a live process, so that
// the module's thread pays only for encoding its state, or in the caller's thread (gcslam run).
// Jobs run in the order given. A job that fails (a full disk) is counted and warned about once
// per file until a write of that file succeeds again; nothing half-written is left behind:
// - a snapshot (Replace) is superseded by the next one of the same file: a queued one not yet
//   started is replaced, a failed one dropped (the previous complete version stays on disk);
// - any other file (Keep) is retried, before any later job, until it is written;
// - a journal keeps its records buffered until a flush succeeds (JournalWriter).
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <functional>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "gcslam/common/checkpoint.hpp"
#include "gcslam/common/parallel.hpp"

namespace gcslam::checkpoint {

class Writer {
 public:
  enum class Kind { Replace, Keep };
  struct Stats {
    int64_t writes = 0;    ///< jobs done
    int64_t failures = 0;  ///< failed attempts
    uint64_t bytes = 0;    ///< written
    double total_ms = 0, max_ms = 0;  ///< [ms] of the jobs done (write and sync)
    int64_t queued = 0;    ///< jobs waiting
    std::string failing;   ///< the last failure, while a file fails (empty once all succeed)
  };

  explicit Writer(Execution execution);
  /// Finishes every queued job (with a few retries of failing ones).
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  /// Writes `bytes` to `path` atomically (temporary file, fsync, rename); `then` runs (on the
  /// writer's thread) once it is on disk: what may go only after it (removing what it replaces).
  void write(const std::filesystem::path& path, std::string bytes, Kind kind, std::function<void()> then = {});
  void remove(const std::filesystem::path& path);
  /// Flushes the journal's buffered records (the journal must outlive the writer's jobs: drain()).
  void flush(JournalWriter& journal);
  /// Waits until every job queued so far has run once (a failing one counts as run).
  void drain();
  Stats stats() const;

 private:
  struct Job {
    enum class Op { Write, Remove, Flush } op = Op::Write;
    std::filesystem::path path;
    std::string bytes;
    Kind kind = Kind::Keep;
    JournalWriter* journal = nullptr;
    std::function<void()> then;
  };
  void enqueue(Job job);
  /// What became of a job: written, dropped (a failed snapshot) or kept at the front for a retry.
  enum class Outcome { Done, Dropped, Kept };
  /// Runs the front job with mutex_ released. Updates the statistics.
  Outcome runFront(std::unique_lock<std::mutex>& lock);
  void loop();

  Execution execution_;
  mutable std::mutex mutex_;
  std::condition_variable wake_, idle_;
  std::deque<Job> jobs_;
  bool running_job_ = false, stopping_ = false;
  Stats stats_;
  std::set<std::string> failing_files_;  ///< warned about, until written again
  std::thread thread_;
};

}  // namespace gcslam::checkpoint
