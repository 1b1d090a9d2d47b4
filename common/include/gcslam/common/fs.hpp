#pragma once
// Atomic file output: everything is written to a temporary file beside the target and renamed
// over it only on commit(), so a crash or an error never leaves a half-written output and never
// destroys the previous one.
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
  /// Flushes, closes and renames onto the target. Throws std::runtime_error on failure.
  void commit();

 private:
  std::filesystem::path target_, temp_;
  std::ofstream out_;
  bool committed_ = false;
};

/// Writes `content` to `path` atomically. Throws std::runtime_error naming the path.
void writeFileAtomic(const std::filesystem::path& path, const std::string& content);

/// Reads a whole file. Throws std::runtime_error naming the path.
std::string readFile(const std::filesystem::path& path);

}  // namespace gcslam
