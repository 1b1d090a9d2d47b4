#pragma once
// Checkpoints: what a module keeps on disk so that a process started again after a crash carries
// on where the killed one stopped (docs/DECISIONS.md 78). Two kinds of file, little-endian, both
// opening with the same header:
//
//   char[8] "GCSLCKPT", uint32 format, uint8 kind (1 snapshot, 2 journal),
//   uint8 n + n chars: the module, char[32] the session (hex), uint64 the config hash,
//   uint32 CRC-32 of the header's bytes before it.
//
// - A snapshot holds one state whole: uint32 payload version, uint64 n, n bytes of payload,
//   uint32 CRC-32 of the payload. Written atomically (temporary file, fsync, rename): a crash
//   leaves the previous snapshot or the new one, never a torn one.
// - A journal is appended to: records of uint32 n, uint32 CRC-32 of the type and payload,
//   uint8 type, n bytes of payload. A process killed while appending leaves its last record
//   torn: the reader keeps every whole record before it and says how many bytes it dropped. A
//   whole record whose checksum does not match is damage: the journal is refused.
//
// A reader refuses, with the file and the byte, anything it was not written for: another
// module, another session or config, a newer format or payload version, a bad checksum, a
// truncated file. The caller decides what a refusal means (a module does not start; decision 78).
//
// Formats: 1 (first).
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace gcslam::checkpoint {

/// Who wrote a checkpoint: only the same module of the same session with the same config reads it.
struct Identity {
  std::string module;        ///< "odometry", "graph", ...
  std::string session;       ///< 32 hex digits (newSessionId)
  uint64_t config_hash = 0;  ///< hashText of the module's config section
};

/// The session a run folder's checkpoints belong to: RUN/checkpoint/session, its 32 hex digits
/// and a newline (written by whoever starts the run: gcslam run, gcslam launch, or a module
/// started with --out on a folder without one).
std::filesystem::path sessionFile(const std::filesystem::path& checkpoint_dir);
/// The session of `checkpoint_dir`, if it has one. Throws Refused on a malformed file.
std::optional<std::string> readSession(const std::filesystem::path& checkpoint_dir);
void writeSession(const std::filesystem::path& checkpoint_dir, const std::string& session);

/// 128 random bits as 32 lowercase hex digits.
std::string newSessionId();
/// True for 32 hex digits.
bool isSessionId(const std::string& s);
/// FNV-1a, 64 bits.
uint64_t hashText(std::string_view text);
/// CRC-32 (zlib's) of `n` bytes.
uint32_t crc32(const void* data, size_t n);

/// A checkpoint that cannot be used, and why: "<file>: byte <b>: <reason>".
class Refused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The bytes of a snapshot file holding `payload` (what writeSnapshot writes).
std::string encodeSnapshot(const Identity& id, uint32_t version, std::string_view payload);
/// Writes a snapshot atomically. Throws std::runtime_error naming the file and the reason.
void writeSnapshot(const std::filesystem::path& path, const Identity& id, uint32_t version, std::string_view payload);

struct Snapshot {
  uint32_t version = 0;
  std::string payload;
};
/// Reads a snapshot written for `expected` with a payload version in [1, max_version]. Throws
/// Refused naming the file and the byte.
Snapshot readSnapshot(const std::filesystem::path& path, const Identity& expected, uint32_t max_version);
/// The same, of bytes already read (`name` names them in errors; the fuzz harness).
Snapshot decodeSnapshot(const std::string& bytes, const std::string& name, const Identity& expected,
                        uint32_t max_version);

struct Record {
  uint8_t type = 0;
  std::string payload;
  uint64_t offset = 0;  ///< [byte] of the record in its file
};

struct JournalContents {
  std::vector<Record> records;
  uint64_t good_bytes = 0;  ///< the header and every whole record
  uint64_t torn_bytes = 0;  ///< after them: a record cut short by a crash (dropped)
};
/// Reads a journal written for `expected`, at most its first `limit` bytes (a cut: what came after
/// is ignored). Throws Refused naming the file and the byte.
JournalContents readJournal(const std::filesystem::path& path, const Identity& expected,
                            uint64_t limit = UINT64_MAX);
JournalContents decodeJournal(const std::string& bytes, const std::string& name, const Identity& expected);

/// Appends records to a journal. append() buffers (any thread); flush() writes what is buffered
/// and syncs it to disk (fdatasync). A flush that fails (a full disk) cuts the file back to its
/// last whole record and keeps the records buffered for the next flush, so the file on disk is
/// always a run of whole records.
class JournalWriter {
 public:
  /// A new journal at `path` (any file there is replaced).
  JournalWriter(const std::filesystem::path& path, const Identity& id);
  /// Continues the journal at `path` after readJournal: cut to `good_bytes` (the torn tail gone).
  JournalWriter(const std::filesystem::path& path, uint64_t good_bytes);
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;

  void append(uint8_t type, std::string_view payload);
  /// Throws std::runtime_error naming the file and the reason; nothing is lost.
  void flush();
  /// [byte] on disk, whole records only (after the last successful flush).
  uint64_t durableBytes() const;
  /// [byte] buffered, not yet on disk.
  uint64_t bufferedBytes() const;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
  mutable std::mutex mutex_;  ///< buffer_ and durable_
  std::mutex flush_mutex_;     ///< one flush at a time
  std::string buffer_;
  uint64_t durable_ = 0;
};

}  // namespace gcslam::checkpoint
