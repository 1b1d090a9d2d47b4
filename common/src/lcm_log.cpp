#include "gcslam/common/lcm_log.hpp"

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace gcslam {
namespace {

uint32_t be32(const uint8_t* b) {
  return (uint32_t{b[0]} << 24) | (uint32_t{b[1]} << 16) | (uint32_t{b[2]} << 8) | uint32_t{b[3]};
}
uint64_t be64(const uint8_t* b) { return (uint64_t{be32(b)} << 32) | be32(b + 4); }

constexpr size_t kHeaderBytes = 4 + 8 + 8 + 4 + 4;

}  // namespace

LcmLogReader::LcmLogReader(const std::filesystem::path& path, uint64_t max_event_bytes)
    : path_(path), max_event_bytes_(max_event_bytes) {
  std::error_code ec;
  size_ = std::filesystem::file_size(path, ec);
  if (ec) throw std::runtime_error("cannot read LCM log " + path.string() + ": " + ec.message());
  f_ = std::fopen(path.c_str(), "rb");
  if (!f_)
    throw std::runtime_error("cannot open LCM log " + path.string() + ": " + std::strerror(errno));
}

LcmLogReader::~LcmLogReader() {
  if (f_) std::fclose(f_);
}

bool LcmLogReader::readAt(uint64_t offset, void* out, size_t n) {
  if (offset > size_ || size_ - offset < n) return false;
  if (std::fseek(f_, static_cast<long>(offset), SEEK_SET) != 0) return false;
  return std::fread(out, 1, n, f_) == n;
}

std::string LcmLogReader::checkHeader(uint64_t offset, Header* h) {
  uint8_t b[kHeaderBytes];
  if (!readAt(offset, b, kHeaderBytes))
    return "truncated: an event header needs " + std::to_string(kHeaderBytes) + " bytes, the file holds " +
           std::to_string(size_ - offset) + " more";
  if (be32(b) != kSyncWord) return "no sync word";
  h->eventnum = static_cast<int64_t>(be64(b + 4));
  h->timestamp = static_cast<int64_t>(be64(b + 12));
  h->channel_len = static_cast<int32_t>(be32(b + 20));
  h->data_len = static_cast<int32_t>(be32(b + 24));
  const uint64_t left = size_ - offset - kHeaderBytes;
  if (h->channel_len <= 0 || h->channel_len > kMaxChannelLength)
    return "channel length " + std::to_string(h->channel_len) + " outside 1.." +
           std::to_string(kMaxChannelLength);
  if (h->data_len < 0) return "negative data length " + std::to_string(h->data_len);
  if (static_cast<uint64_t>(h->data_len) > max_event_bytes_)
    return "data length " + std::to_string(h->data_len) + " above the maximum of " +
           std::to_string(max_event_bytes_) + " bytes (runtime.max_record_mb)";
  const uint64_t need = static_cast<uint64_t>(h->channel_len) + static_cast<uint64_t>(h->data_len);
  if (need > left)
    return "truncated: the event needs " + std::to_string(need) + " bytes after its header, the file holds " +
           std::to_string(left);
  return {};
}

uint64_t LcmLogReader::resync(uint64_t from) {
  // Reads in blocks and looks for the sync word's first byte; each candidate's header is checked.
  std::vector<uint8_t> block(1 << 16);
  uint64_t at = from;
  while (at + 4 <= size_) {
    const size_t n = static_cast<size_t>(std::min<uint64_t>(block.size(), size_ - at));
    if (!readAt(at, block.data(), n)) break;
    for (size_t i = 0; i + 4 <= n; ++i) {
      if (block[i] != 0xED || be32(&block[i]) != kSyncWord) continue;
      Header h;
      if (checkHeader(at + i, &h).empty()) return at + i;
    }
    if (n < 4) break;
    at += n - 3;  // a sync word may straddle two blocks
  }
  return size_;
}

void LcmLogReader::addDamage(uint64_t offset, const std::string& what) {
  damage_.push_back({path_.string(), "event at byte " + std::to_string(offset), what});
}

std::optional<LcmLogEvent> LcmLogReader::next() {
  while (pos_ < size_) {
    Header h;
    const std::string problem = checkHeader(pos_, &h);
    if (!problem.empty()) {
      const uint64_t found = resync(pos_ + 1);
      addDamage(pos_, problem + (found < size_ ? "; reading resumed at the next event, byte " + std::to_string(found)
                                               : std::string("; no intact event after it")));
      skipped_bytes_ += found - pos_;
      pos_ = found;
      continue;
    }
    LcmLogEvent e;
    e.offset = pos_;
    e.eventnum = h.eventnum;
    e.timestamp = h.timestamp;
    e.channel.resize(static_cast<size_t>(h.channel_len));
    e.data.resize(static_cast<size_t>(h.data_len));
    const uint64_t body = pos_ + kHeaderBytes;
    if (!readAt(body, e.channel.data(), e.channel.size()) ||
        !readAt(body + e.channel.size(), e.data.data(), e.data.size()))
      throw std::runtime_error("LCM log " + path_.string() + ": read error at byte " +
                               std::to_string(body));
    pos_ = body + e.channel.size() + e.data.size();
    return e;
  }
  return std::nullopt;
}

}  // namespace gcslam
