#pragma once
// Our own reader of LCM log files, bounded: liblcm 1.3's lcm_eventlog_read_next_event() trusts
// the event's data length, so one corrupt length makes it allocate or read past the end and
// crash (PITFALLS.md). The format is small (lcm-logger's documentation, "Log file format"):
// every event is
//
//   uint32 sync word 0xEDA1DA01 | int64 event number | int64 timestamp [us] |
//   int32 channel length | int32 data length | channel bytes | data bytes
//
// all big-endian. Every length is checked against the bytes the file still holds and a maximum
// before anything is allocated. A damaged event is skipped by searching for the next sync word
// whose header is plausible, so one flipped bit costs one event, not the rest of the log; every
// damage is recorded with its byte offset. No LCM include: the reader is plain file I/O.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/validate.hpp"

namespace gcslam {

struct LcmLogEvent {
  int64_t eventnum = 0;
  int64_t timestamp = 0;  ///< [us] as the logger stamped it
  std::string channel;
  std::vector<uint8_t> data;
  uint64_t offset = 0;  ///< byte offset of the event's sync word in the file
};

class LcmLogReader {
 public:
  static constexpr uint32_t kSyncWord = 0xEDA1DA01u;
  /// LCM refuses channel names longer than this when publishing (LCM_MAX_CHANNEL_NAME_LENGTH).
  static constexpr int32_t kMaxChannelLength = 63;

  /// Opens `path`; throws std::runtime_error naming it if it cannot be read. Events whose data
  /// is longer than `max_event_bytes` are refused as damage (no allocation is made for them).
  explicit LcmLogReader(const std::filesystem::path& path, uint64_t max_event_bytes);
  ~LcmLogReader();
  LcmLogReader(const LcmLogReader&) = delete;
  LcmLogReader& operator=(const LcmLogReader&) = delete;

  /// The next intact event, or nullopt at the end of the file. Damage on the way is skipped and
  /// recorded in damage().
  std::optional<LcmLogEvent> next();

  uint64_t position() const { return pos_; }
  uint64_t size() const { return size_; }
  /// Every damaged stretch met so far, in file order.
  const std::vector<InputDamage>& damage() const { return damage_; }
  /// Bytes skipped over while searching for the next event after damage.
  uint64_t skippedBytes() const { return skipped_bytes_; }

 private:
  struct Header {
    int64_t eventnum, timestamp;
    int32_t channel_len, data_len;
  };
  /// Why the header at `offset` cannot start an event (empty if it can).
  std::string checkHeader(uint64_t offset, Header* h);
  bool readAt(uint64_t offset, void* out, size_t n);
  /// The offset of the next sync word after `from` whose header is plausible, or size_.
  uint64_t resync(uint64_t from);
  void addDamage(uint64_t offset, const std::string& what);

  std::filesystem::path path_;
  std::FILE* f_ = nullptr;
  uint64_t size_ = 0, pos_ = 0, max_event_bytes_;
  uint64_t skipped_bytes_ = 0;
  std::vector<InputDamage> damage_;
};

}  // namespace gcslam
