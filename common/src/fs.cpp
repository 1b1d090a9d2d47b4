#include "gcslam/common/fs.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <sstream>
#include <stdexcept>

namespace gcslam {

AtomicFile::AtomicFile(std::filesystem::path target) : target_(std::move(target)) {
  if (target_.has_parent_path() && !std::filesystem::exists(target_.parent_path()))
    throw std::runtime_error("cannot write " + target_.string() + ": directory " +
                             target_.parent_path().string() + " does not exist");
  // Unique per writer, so that two threads (a checkpoint writer and the module's own) writing
  // the same file never share a temporary file: the last rename wins, each complete.
  static std::atomic<uint64_t> counter{0};
  temp_ = target_;
  temp_ += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1));
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    if (out_.is_open()) out_.close();
    std::error_code ec;
    std::filesystem::remove(temp_, ec);
  }
}

std::ofstream& AtomicFile::stream() {
  if (!out_.is_open()) {
    out_.open(temp_, std::ios::out | std::ios::trunc | std::ios::binary);
    if (!out_) throw std::runtime_error("cannot open " + temp_.string() + " for writing: " +
                                        std::strerror(errno));
  }
  return out_;
}

std::string writeError(int err) { return err ? std::strerror(err) : "the stream failed"; }

namespace {

/// fsync of a file or folder by path: its data reach the disk before a rename makes them the
/// target (a power cut then leaves the old version or the new one, never a torn one).
void syncPath(const std::filesystem::path& p, int flags) {
  const int fd = ::open(p.c_str(), flags | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error("cannot open " + p.string() + " to sync it: " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw std::runtime_error("cannot sync " + p.string() + " to disk: " + std::strerror(err));
}

}  // namespace

void AtomicFile::commit() {
  if (out_.is_open()) {
    errno = 0;
    out_.flush();
    if (!out_) throw std::runtime_error("write to " + temp_.string() + " failed: " + writeError(errno));
    errno = 0;
    out_.close();
    if (out_.fail()) throw std::runtime_error("closing " + temp_.string() + " failed: " + writeError(errno));
  }
  if (!std::filesystem::exists(temp_))
    throw std::runtime_error("nothing was written for " + target_.string());
  renameDurably(temp_, target_);
  committed_ = true;
}

void renameDurably(const std::filesystem::path& from, const std::filesystem::path& to) {
  syncPath(from, O_RDONLY);
  std::error_code ec;
  std::filesystem::rename(from, to, ec);
  if (ec) throw std::runtime_error("cannot rename " + from.string() + " to " + to.string() + ": " + ec.message());
  // The rename itself, durable (best effort: a folder that cannot be opened keeps the file).
  const std::filesystem::path dir = to.has_parent_path() ? to.parent_path() : ".";
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

void writeFileAtomic(const std::filesystem::path& path, const std::string& content) {
  AtomicFile f(path);
  f.stream() << content;
  f.commit();
}

std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path.string() + ": " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace gcslam
