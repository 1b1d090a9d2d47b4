#pragma once
// Atomic file output: everything is written to a temporary file beside the target, synced to
// disk and renamed over it only on commit(), so a crash, a power cut or an error (a full disk)
// never leaves a half-written output and never destroys the previous one.
#include <filesystem>
#include <fstream>
#include <string>

namespace gcslam {

class AtomicFile {
 public:
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();  ///< removes the temporary file if commit() was not called
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// Path of the temporary file, for writers that open files themselves (MRPT streams).
  const std::filesystem::path& tempPath() const { return temp_; }
  const std::filesystem::path& target() const { return target_; }
  /// A text stream on the temporary file (opened on first use).
  std::ofstream& stream();
  /// Flushes, closes, syncs to disk and renames onto the target (then syncs its folder). Throws
  /// std::runtime_error naming the file and the reason (strerror: "No space left on device").
  void commit();

 private:
  std::filesystem::path target_, temp_;
  std::ofstream out_;
  bool committed_ = false;
};

/// The reason of a failed write for a message: strerror(err), or "the stream failed" without one.
std::string writeError(int err);

/// Syncs `from` to disk, renames it onto `to` and syncs the folder: the last step of an atomic
/// write, for writers that keep their temporary file themselves (gcslam run --record, which a
/// resumed run continues). Throws std::runtime_error naming the files and the reason.
void renameDurably(const std::filesystem::path& from, const std::filesystem::path& to);

/// Writes `content` to `path` atomically. Throws std::runtime_error naming the path.
void writeFileAtomic(const std::filesystem::path& path, const std::string& content);

/// Reads a whole file. Throws std::runtime_error naming the path.
std::string readFile(const std::filesystem::path& path);

}  // namespace gcslam
