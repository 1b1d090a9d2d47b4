#include "gcslam/common/checkpoint.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cstring>
#include <random>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/fs.hpp"

namespace gcslam::checkpoint {
namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'G', 'C', 'S', 'L', 'C', 'K', 'P', 'T'};
constexpr uint32_t kFormat = 1;
constexpr uint8_t kSnapshotKind = 1, kJournalKind = 2;
constexpr size_t kSessionChars = 32;
constexpr size_t kRecordHeaderBytes = 4 + 4 + 1;  ///< length, CRC, type

std::string encodeHeader(const Identity& id, uint8_t kind) {
  if (id.module.empty() || id.module.size() > 255) throw std::invalid_argument("checkpoint module name of 1 to 255 chars");
  if (!isSessionId(id.session)) throw std::invalid_argument("checkpoint session '" + id.session + "' is not 32 hex digits");
  ByteWriter w;
  w.putBytes(kMagic, sizeof kMagic);
  w.put(kFormat);
  w.put(kind);
  w.put(static_cast<uint8_t>(id.module.size()));
  w.putBytes(id.module.data(), id.module.size());
  w.putBytes(id.session.data(), kSessionChars);
  w.put(id.config_hash);
  w.put(crc32(w.bytes().data(), w.bytes().size()));
  return w.bytes();
}

/// Runs `read`, a ByteReader's runtime_error becoming a Refused with the same message.
template <class Read>
auto refusing(Read&& read) {
  try {
    return read();
  } catch (const Refused&) {
    throw;
  } catch (const std::runtime_error& e) {
    throw Refused(e.what());
  }
}

std::string hex(uint64_t v) {
  char b[20];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

/// Reads and checks the header; the reader is left after it.
void checkHeader(ByteReader& r, const std::string& bytes, const Identity& expected, uint8_t kind) {
  char magic[8];
  r.getBytes(magic, sizeof magic, "the magic");
  if (std::memcmp(magic, kMagic, sizeof kMagic) != 0) r.fail("not a GC-SLAM checkpoint (bad magic)");
  const auto at = [&](size_t byte) { return r.name() + ": byte " + std::to_string(byte) + ": "; };
  const size_t format_at = r.position();
  const auto format = r.get<uint32_t>("the format");
  if (format < 1 || format > kFormat)
    throw Refused(at(format_at) + "format " + std::to_string(format) + " (this build reads 1 to " +
                  std::to_string(kFormat) + "): written by a newer GC-SLAM");
  const size_t kind_at = r.position();
  const auto k = r.get<uint8_t>("the kind");
  if (k != kind)
    throw Refused(at(kind_at) + "a checkpoint " +
                  (k == kSnapshotKind ? "snapshot" : k == kJournalKind ? "journal" : "of unknown kind") + ", not a " +
                  (kind == kSnapshotKind ? "snapshot" : "journal"));
  const auto n = r.get<uint8_t>("the module name's length");
  std::string module(n, '\0');
  r.getBytes(module.data(), n, "the module name");
  std::string session(kSessionChars, '\0');
  const size_t session_at = r.position();
  r.getBytes(session.data(), kSessionChars, "the session");
  const size_t hash_at = r.position();
  const auto hash = r.get<uint64_t>("the config hash");
  const size_t crc_at = r.position();
  const auto crc = r.get<uint32_t>("the header checksum");
  if (crc != crc32(bytes.data(), crc_at))
    throw Refused(r.name() + ": bytes 0 to " + std::to_string(crc_at) + ": the header does not match its checksum (corrupt)");
  if (module != expected.module) throw Refused(at(14) + "written by module '" + module + "', not '" + expected.module + "'");
  if (session != expected.session)
    throw Refused(at(session_at) + "of session " + session + ", not of this session " + expected.session);
  if (hash != expected.config_hash)
    throw Refused(at(hash_at) + "written with another " + expected.module + " config (hash " + hex(hash) +
                  "; the config in effect: " + hex(expected.config_hash) + ")");
}

}  // namespace

fs::path sessionFile(const fs::path& checkpoint_dir) { return checkpoint_dir / "session"; }

std::optional<std::string> readSession(const fs::path& checkpoint_dir) {
  const fs::path f = sessionFile(checkpoint_dir);
  if (!fs::exists(f)) return std::nullopt;
  std::string s = refusing([&] { return readFile(f); });
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  if (!isSessionId(s)) throw Refused(f.string() + ": byte 0: not a session (32 hex digits)");
  return s;
}

void writeSession(const fs::path& checkpoint_dir, const std::string& session) {
  if (!isSessionId(session)) throw std::invalid_argument("session '" + session + "' is not 32 hex digits");
  fs::create_directories(checkpoint_dir);
  writeFileAtomic(sessionFile(checkpoint_dir), session + "\n");
}

std::string newSessionId() {
  std::random_device rd;
  std::string s;
  for (int i = 0; i < 4; ++i) {
    char b[9];
    std::snprintf(b, sizeof b, "%08x", static_cast<unsigned>(rd()));
    s += b;
  }
  return s;
}

bool isSessionId(const std::string& s) {
  if (s.size() != kSessionChars) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

uint64_t hashText(std::string_view text) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
  return h;
}

uint32_t crc32(const void* data, size_t n) {
  uLong c = ::crc32(0L, Z_NULL, 0);
  const auto* p = static_cast<const Bytef*>(data);
  while (n > 0) {
    const auto chunk = static_cast<uInt>(std::min<size_t>(n, 1u << 30));
    c = ::crc32(c, p, chunk);
    p += chunk;
    n -= chunk;
  }
  return static_cast<uint32_t>(c);
}

std::string encodeSnapshot(const Identity& id, uint32_t version, std::string_view payload) {
  std::string out = encodeHeader(id, kSnapshotKind);
  ByteWriter w;
  w.put(version);
  w.put(static_cast<uint64_t>(payload.size()));
  w.putBytes(payload.data(), payload.size());
  w.put(crc32(payload.data(), payload.size()));
  return out + w.bytes();
}

void writeSnapshot(const fs::path& path, const Identity& id, uint32_t version, std::string_view payload) {
  writeFileAtomic(path, encodeSnapshot(id, version, payload));
}

namespace {

Snapshot decodeSnapshotBytes(const std::string& bytes, const std::string& name, const Identity& expected,
                             uint32_t max_version) {
  ByteReader r(bytes, name);
  checkHeader(r, bytes, expected, kSnapshotKind);
  Snapshot s;
  const size_t version_at = r.position();
  s.version = r.get<uint32_t>("the payload version");
  if (s.version < 1 || s.version > max_version)
    throw Refused(name + ": byte " + std::to_string(version_at) + ": " + expected.module + " state version " + std::to_string(s.version) + " (this build reads 1 to " +
           std::to_string(max_version) + "): written by a newer GC-SLAM");
  const auto n = r.get<uint64_t>("the payload length");
  if (n > r.remaining() || r.remaining() - n < 4)
    r.fail("says " + std::to_string(n) + " bytes of state but " + std::to_string(r.remaining()) +
           " bytes follow (truncated)");
  const size_t start = r.position();
  s.payload.assign(bytes.data() + start, static_cast<size_t>(n));
  r.getBytes(s.payload.data(), s.payload.size(), "the state");
  const auto crc = r.get<uint32_t>("the checksum");
  if (crc != crc32(s.payload.data(), s.payload.size()))
    throw Refused(name + ": bytes " + std::to_string(start) + " to " + std::to_string(start + n) +
                  ": the state does not match its checksum (corrupt)");
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the checksum");
  return s;
}

JournalContents decodeJournalBytes(const std::string& bytes, const std::string& name, const Identity& expected) {
  ByteReader r(bytes, name);
  checkHeader(r, bytes, expected, kJournalKind);
  JournalContents c;
  c.good_bytes = r.position();
  while (r.remaining() > 0) {
    const uint64_t at = r.position();
    if (r.remaining() < kRecordHeaderBytes) {
      c.torn_bytes = r.remaining();
      break;
    }
    const auto n = r.get<uint32_t>("a record's length");
    const auto crc = r.get<uint32_t>("a record's checksum");
    if (r.remaining() < 1 + static_cast<uint64_t>(n)) {
      c.torn_bytes = bytes.size() - at;  // the record a crash cut short
      break;
    }
    Record rec;
    rec.offset = at;
    const size_t body = r.position();
    rec.type = r.get<uint8_t>("a record's type");
    rec.payload.assign(bytes.data() + r.position(), n);
    r.getBytes(rec.payload.data(), n, "a record");
    if (crc != crc32(bytes.data() + body, 1 + static_cast<size_t>(n)))
      throw Refused(name + ": byte " + std::to_string(at) + ": record " + std::to_string(c.records.size()) +
                    " does not match its checksum (corrupt)");
    c.records.push_back(std::move(rec));
    c.good_bytes = r.position();
  }
  return c;
}

}  // namespace

Snapshot decodeSnapshot(const std::string& bytes, const std::string& name, const Identity& expected,
                        uint32_t max_version) {
  return refusing([&] { return decodeSnapshotBytes(bytes, name, expected, max_version); });
}

Snapshot readSnapshot(const fs::path& path, const Identity& expected, uint32_t max_version) {
  const std::string bytes = refusing([&] { return readFile(path); });
  return decodeSnapshot(bytes, path.string(), expected, max_version);
}

JournalContents decodeJournal(const std::string& bytes, const std::string& name, const Identity& expected) {
  return refusing([&] { return decodeJournalBytes(bytes, name, expected); });
}

JournalContents readJournal(const fs::path& path, const Identity& expected, uint64_t limit) {
  std::string bytes = refusing([&] { return readFile(path); });
  if (limit < bytes.size()) bytes.resize(static_cast<size_t>(limit));
  return decodeJournal(bytes, path.string(), expected);
}

namespace {

int openForAppend(const fs::path& path, int extra_flags) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC | extra_flags, 0644);
  if (fd < 0) throw std::runtime_error("cannot open " + path.string() + " for writing: " + std::strerror(errno));
  return fd;
}

/// Writes all of `data` at the end of `fd`; false (errno set) if any write fails.
bool writeAll(int fd, const char* data, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

}  // namespace

JournalWriter::JournalWriter(const fs::path& path, const Identity& id) : path_(path) {
  // The header goes in through a temporary file and a rename, so a journal file always opens
  // with a whole header.
  writeFileAtomic(path_, encodeHeader(id, kJournalKind));
  fd_ = openForAppend(path_, O_APPEND);
  durable_ = fs::file_size(path_);
}

JournalWriter::JournalWriter(const fs::path& path, uint64_t good_bytes) : path_(path) {
  fd_ = openForAppend(path_, O_APPEND);
  if (::ftruncate(fd_, static_cast<off_t>(good_bytes)) != 0) {
    const int err = errno;
    ::close(fd_);
    throw std::runtime_error("cannot cut " + path_.string() + " back to its last whole record: " + std::strerror(err));
  }
  durable_ = good_bytes;
}

JournalWriter::~JournalWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void JournalWriter::append(uint8_t type, std::string_view payload) {
  ByteWriter w;
  w.put(static_cast<uint32_t>(payload.size()));
  std::string body(1, static_cast<char>(type));
  body.append(payload.data(), payload.size());
  w.put(crc32(body.data(), body.size()));
  w.putBytes(body.data(), body.size());
  std::lock_guard<std::mutex> lock(mutex_);
  buffer_ += w.bytes();
}

void JournalWriter::flush() {
  std::lock_guard<std::mutex> one_flush_at_a_time(flush_mutex_);
  std::string out;
  uint64_t at = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (buffer_.empty()) return;
    out.swap(buffer_);
    at = durable_;
  }
  if (writeAll(fd_, out.data(), out.size()) && ::fdatasync(fd_) == 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    durable_ = at + out.size();
    return;
  }
  const int err = errno;
  // Part of the records may be on disk: cut them off, keep them all for the next flush.
  [[maybe_unused]] const int rc = ::ftruncate(fd_, static_cast<off_t>(at));
  {
    std::lock_guard<std::mutex> lock(mutex_);
    buffer_.insert(0, out);
  }
  throw std::runtime_error("write to " + path_.string() + " failed: " + writeError(err));
}

uint64_t JournalWriter::durableBytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return durable_;
}

uint64_t JournalWriter::bufferedBytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return buffer_.size();
}

}  // namespace gcslam::checkpoint
