// MCAP (mcap.dev/spec, version 0): the magic "\x89MCAP0\r\n", then records of an opcode (uint8),
// a length (uint64) and that many bytes, little-endian. What a ROS 2 reader needs: Schema
// (0x03: id, name = the message type, encoding, data), Channel (0x04: id, schema id, topic,
// message encoding, metadata), Message (0x05: channel id, sequence, log time, publish time, data)
// and Chunk (0x06: start and end time, uncompressed size and CRC-32, compression "" / "zstd" /
// "lz4", the records it holds); DataEnd (0x0F) or the Footer (0x02) end the data section.
// The summary section after it (found from the Footer: the last 37 bytes are the Footer record
// and the magic again) gives the channels and their message counts (Statistics, 0x0B) up front;
// without a summary the file is read once beforehand to find them.
#include <lz4frame.h>
#include <zlib.h>
#include <zstd.h>

#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <stdexcept>

#include "ros2_storage.hpp"

namespace gcslam::io::ros2 {
namespace fs = std::filesystem;

namespace {

constexpr char kMagic[] = "\x89MCAP0\r\n";
constexpr size_t kMagicSize = 8, kRecordHead = 9, kFooterTail = 9 + 20 + 8;
enum Op : uint8_t {
  kHeader = 0x01, kFooter = 0x02, kSchema = 0x03, kChannel = 0x04, kMessage = 0x05, kChunk = 0x06,
  kStatistics = 0x0B, kDataEnd = 0x0F
};

/// A record's fields, each read checked against the record's length.
class Fields {
 public:
  explicit Fields(std::string_view bytes) : b_(bytes) {}
  template <class T>
  T get(const char* what) {
    if (b_.size() - pos_ < sizeof(T)) throw std::runtime_error(std::string("cut short in its ") + what);
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  /// uint32 length-prefixed bytes (a string, or a Schema's data).
  std::string_view bytes(const char* what) { return take(get<uint32_t>(what), what); }
  std::string_view take(uint64_t n, const char* what) {
    if (n > b_.size() - pos_)
      throw std::runtime_error(std::string("its ") + what + " of " + std::to_string(n) + " bytes runs past the record");
    const std::string_view v = b_.substr(pos_, n);
    pos_ += n;
    return v;
  }
  std::string_view rest() { return take(b_.size() - pos_, "data"); }
  size_t remaining() const { return b_.size() - pos_; }

 private:
  std::string_view b_;
  size_t pos_ = 0;
};

uint64_t le64(const char* p) {
  uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}

std::string lz4Decompress(std::string_view frame, uint64_t size) {
  LZ4F_dctx* ctx = nullptr;
  if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION))) throw std::runtime_error("lz4: no context");
  std::string out(size, '\0');
  size_t in_done = 0, out_done = 0;
  size_t hint = 1;
  while (hint != 0 && in_done < frame.size()) {
    size_t in_n = frame.size() - in_done, out_n = out.size() - out_done;
    hint = LZ4F_decompress(ctx, out.data() + out_done, &out_n, frame.data() + in_done, &in_n, nullptr);
    if (LZ4F_isError(hint)) {
      const std::string why = LZ4F_getErrorName(hint);
      LZ4F_freeDecompressionContext(ctx);
      throw std::runtime_error("lz4: " + why);
    }
    in_done += in_n, out_done += out_n;
    if (in_n == 0 && out_n == 0) break;
  }
  LZ4F_freeDecompressionContext(ctx);
  if (hint != 0 || out_done != size)
    throw std::runtime_error("lz4 frame gives " + std::to_string(out_done) + " bytes" + (hint ? " and is cut short" : "") +
                             ", the chunk says " + std::to_string(size));
  return out;
}

class McapStorage : public Storage {
 public:
  McapStorage(const fs::path& file, const std::string& shown, uint64_t max_bytes)
      : shown_(shown), max_(max_bytes), in_(file, std::ios::binary) {
    if (!in_) throw std::runtime_error("cannot open " + shown);
    size_ = fs::file_size(file);
    char magic[kMagicSize] = {};
    if (size_ < kMagicSize || !in_.read(magic, kMagicSize) || std::memcmp(magic, kMagic, kMagicSize) != 0)
      throw std::runtime_error(shown + ", byte 0: not an MCAP file (no \\x89MCAP0 magic)");
    pos_ = kMagicSize;
    readSummary();
  }

  bool hasSummary() const { return summary_; }
  void adopt(const std::vector<StorageTopic>& topics) {
    for (const auto& t : topics) {
      const auto [it, fresh] = channel_.emplace(static_cast<uint16_t>(t.id), topics_.size());
      if (fresh) topics_.push_back(t);
      else topics_[it->second].messages = t.messages;
    }
  }
  const std::vector<StorageTopic>& topics() const override { return topics_; }
  double progress() const override { return size_ ? static_cast<double>(pos_) / static_cast<double>(size_) : 1.0; }
  std::string describe() const override {
    std::string c;
    for (const auto& k : compressions_) c += (c.empty() ? "" : ", ") + (k.empty() ? std::string("uncompressed") : k);
    return "MCAP, " + std::to_string(chunks_) + " chunk(s)" + (c.empty() ? "" : " (" + c + ")") +
           (summary_ ? ", with a summary" : ", no summary");
  }

  std::optional<RawMessage> next(std::vector<InputDamage>* damage) override {
    while (true) {
      if (chunk_pos_ < chunk_.size()) {
        if (auto m = innerRecord(damage)) return m;
        continue;
      }
      if (ended_) return std::nullopt;
      if (auto m = topRecord(damage)) return m;
    }
  }

 private:
  InputDamage damageAt(uint64_t at, const std::string& what) const { return {shown_, "byte " + std::to_string(at), what}; }

  /// The next record of the data section; a message outside chunks is returned.
  std::optional<RawMessage> topRecord(std::vector<InputDamage>* damage) {
    const uint64_t at = pos_;
    if (size_ - pos_ < kRecordHead) {
      ended_ = true;
      if (size_ > pos_) damage->push_back(damageAt(at, "the file ends inside a record's opcode and length (cut short)"));
      else damage->push_back(damageAt(at, "the file ends without its footer (cut short); every record before was read"));
      return std::nullopt;
    }
    char head[kRecordHead];
    in_.seekg(static_cast<std::streamoff>(pos_));
    in_.read(head, kRecordHead);
    const auto op = static_cast<uint8_t>(head[0]);
    const uint64_t len = le64(head + 1);
    if (len > size_ - pos_ - kRecordHead) {
      ended_ = true;
      damage->push_back(damageAt(at, "a record (opcode 0x" + hex(op) + ") of " + std::to_string(len) +
                                         " bytes runs past the end of the file (cut short); every record before it was read"));
      return std::nullopt;
    }
    pos_ += kRecordHead + len;
    if (op == kFooter || op == kDataEnd) {
      ended_ = true;
      return std::nullopt;
    }
    if (op != kSchema && op != kChannel && op != kMessage && op != kChunk) return std::nullopt;  // skipped
    if (len > max_) {
      ended_ = true;
      damage->push_back(damageAt(at, "a record of " + std::to_string(len) + " bytes, above runtime.max_record_mb"));
      return std::nullopt;
    }
    record_.resize(len);
    if (!in_.read(record_.data(), static_cast<std::streamsize>(len))) {
      ended_ = true;
      damage->push_back(damageAt(at, "unreadable record"));
      return std::nullopt;
    }
    try {
      if (op == kChunk) {
        openChunk(at);
        return std::nullopt;
      }
      return handle(op, record_, "byte " + std::to_string(at));
    } catch (const std::exception& e) {
      // A record whose fields do not fit is stepped over: the framing around it is intact.
      damage->push_back(damageAt(at, std::string(op == kChunk ? "a chunk" : "a record (opcode 0x" + hex(op) + ")") +
                                         ": " + e.what() + "; stepped over"));
      return std::nullopt;
    }
  }

  /// The chunk in record_, decompressed into chunk_ and its CRC checked. Throws what is wrong.
  void openChunk(uint64_t at) {
    Fields f(record_);
    f.get<uint64_t>("message start time"), f.get<uint64_t>("message end time");
    const uint64_t size = f.get<uint64_t>("uncompressed size");
    const uint32_t crc = f.get<uint32_t>("uncompressed CRC");
    const std::string compression(f.bytes("compression"));
    const std::string_view records = f.take(f.get<uint64_t>("records length"), "records");
    if (size > max_) throw std::runtime_error("uncompressed size " + std::to_string(size) + " above runtime.max_record_mb");
    ++chunks_;
    compressions_.insert(compression);
    if (compression.empty()) {
      if (records.size() != size)
        throw std::runtime_error("uncompressed, but its records are " + std::to_string(records.size()) +
                                 " bytes, not " + std::to_string(size));
      chunk_.assign(records);
    } else if (compression == "zstd") {
      chunk_.assign(size, '\0');
      const size_t n = ZSTD_decompress(chunk_.data(), size, records.data(), records.size());
      if (ZSTD_isError(n)) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(n));
      if (n != size) throw std::runtime_error("zstd gives " + std::to_string(n) + " bytes, the chunk says " + std::to_string(size));
    } else if (compression == "lz4") {
      chunk_ = lz4Decompress(records, size);
    } else {
      throw std::runtime_error("compression '" + compression + "', which this reader does not know (zstd, lz4 or none)");
    }
    if (crc != 0) {
      const uint32_t got = static_cast<uint32_t>(::crc32(0L, reinterpret_cast<const Bytef*>(chunk_.data()),
                                                         static_cast<uInt>(chunk_.size())));
      if (got != crc) {
        chunk_.clear();
        throw std::runtime_error("CRC-32 of its records 0x" + hex32(got) + ", the chunk says 0x" + hex32(crc));
      }
    }
    chunk_pos_ = 0;
    chunk_at_ = at;
  }

  std::optional<RawMessage> innerRecord(std::vector<InputDamage>* damage) {
    const size_t at = chunk_pos_;
    const auto where = [&] { return "chunk at byte " + std::to_string(chunk_at_) + ", its byte " + std::to_string(at); };
    if (chunk_.size() - at < kRecordHead) {
      damage->push_back({shown_, where(), "a record cut short inside its chunk; the rest of the chunk stepped over"});
      chunk_.clear(), chunk_pos_ = 0;
      return std::nullopt;
    }
    const auto op = static_cast<uint8_t>(chunk_[at]);
    const uint64_t len = le64(chunk_.data() + at + 1);
    if (len > chunk_.size() - at - kRecordHead) {
      damage->push_back({shown_, where(), "a record of " + std::to_string(len) +
                                              " bytes runs past its chunk; the rest of the chunk stepped over"});
      chunk_.clear(), chunk_pos_ = 0;
      return std::nullopt;
    }
    chunk_pos_ = at + kRecordHead + len;
    try {
      return handle(op, std::string_view(chunk_).substr(at + kRecordHead, len), where());
    } catch (const std::exception& e) {
      damage->push_back({shown_, where(), std::string("a record (opcode 0x") + hex(op) + "): " + e.what() + "; stepped over"});
      return std::nullopt;
    }
  }

  /// A Schema, Channel or Message record's content.
  std::optional<RawMessage> handle(uint8_t op, std::string_view bytes, const std::string& where) {
    Fields f(bytes);
    if (op == kSchema) {
      const auto id = f.get<uint16_t>("schema id");
      const std::string name(f.bytes("schema name"));
      const std::string encoding(f.bytes("schema encoding"));
      f.bytes("schema data");
      schemas_[id] = {name, encoding};
    } else if (op == kChannel) {
      const auto id = f.get<uint16_t>("channel id");
      const auto schema = f.get<uint16_t>("schema id");
      const std::string topic(f.bytes("topic"));
      const std::string encoding(f.bytes("message encoding"));
      const auto s = schemas_.find(schema);
      StorageTopic t;
      t.id = id, t.name = topic, t.serialization = encoding;
      t.type = s != schemas_.end() ? s->second.first : "";
      if (channel_.emplace(id, topics_.size()).second) topics_.push_back(t);
      else if (topics_[channel_[id]].type.empty()) topics_[channel_[id]].type = t.type;
    } else if (op == kMessage) {
      RawMessage m;
      const auto channel = f.get<uint16_t>("channel id");
      f.get<uint32_t>("sequence");
      m.log_time_ns = static_cast<int64_t>(f.get<uint64_t>("log time"));
      f.get<uint64_t>("publish time");
      m.data = f.rest();
      if (channel_.find(channel) == channel_.end())
        throw std::runtime_error("a message on channel " + std::to_string(channel) + ", which no Channel record defined");
      m.topic_id = channel;
      m.where = shown_ + ", " + where;
      return m;
    }
    return std::nullopt;
  }

  /// The channels (and their counts) from the summary section, if the file has a valid one.
  void readSummary() {
    if (size_ < kMagicSize + kFooterTail) return;
    std::string tail(kFooterTail, '\0');
    in_.seekg(static_cast<std::streamoff>(size_ - kFooterTail));
    if (!in_.read(tail.data(), kFooterTail)) return in_.clear();
    if (static_cast<uint8_t>(tail[0]) != kFooter || le64(tail.data() + 1) != 20 ||
        std::memcmp(tail.data() + kRecordHead + 20, kMagic, kMagicSize) != 0)
      return;
    const uint64_t start = le64(tail.data() + kRecordHead), end = size_ - kFooterTail;
    if (start < kMagicSize || start >= end || end - start > max_) return;
    std::string summary(end - start, '\0');
    in_.seekg(static_cast<std::streamoff>(start));
    if (!in_.read(summary.data(), static_cast<std::streamsize>(summary.size()))) return in_.clear();
    std::map<uint16_t, uint64_t> counts;
    bool statistics = false;
    try {
      for (size_t p = 0; p + kRecordHead <= summary.size();) {
        const auto op = static_cast<uint8_t>(summary[p]);
        const uint64_t len = le64(summary.data() + p + 1);
        if (len > summary.size() - p - kRecordHead) return;
        const std::string_view body = std::string_view(summary).substr(p + kRecordHead, len);
        if (op == kSchema || op == kChannel) handle(op, body, "summary");
        if (op == kStatistics) statistics = readStatistics(body, &counts);
        p += kRecordHead + len;
      }
    } catch (const std::exception&) {
      topics_.clear(), channel_.clear(), schemas_.clear();
      return;
    }
    if (topics_.empty()) return;
    if (statistics)
      for (auto& t : topics_) t.messages = static_cast<int64_t>(counts.count(t.id) ? counts[t.id] : 0);
    summary_ = true;
  }

  static bool readStatistics(std::string_view body, std::map<uint16_t, uint64_t>* counts) {
    Fields f(body);
    f.get<uint64_t>("message count"), f.get<uint16_t>("schema count"), f.get<uint32_t>("channel count");
    f.get<uint32_t>("attachment count"), f.get<uint32_t>("metadata count"), f.get<uint32_t>("chunk count");
    f.get<uint64_t>("start time"), f.get<uint64_t>("end time");
    Fields m(f.bytes("channel message counts"));
    while (m.remaining() >= sizeof(uint16_t) + sizeof(uint64_t)) {
      const auto id = m.get<uint16_t>("channel id");
      (*counts)[id] = m.get<uint64_t>("count");
    }
    return true;
  }

  static std::string hex(uint8_t v) {
    char b[3];
    std::snprintf(b, sizeof b, "%02x", v);
    return b;
  }
  static std::string hex32(uint32_t v) {
    char b[9];
    std::snprintf(b, sizeof b, "%08x", v);
    return b;
  }

  std::string shown_;
  uint64_t max_;
  std::ifstream in_;
  uint64_t size_ = 0, pos_ = 0;
  std::vector<StorageTopic> topics_;
  std::map<uint16_t, size_t> channel_;  ///< channel id -> topics_ index
  std::map<uint16_t, std::pair<std::string, std::string>> schemas_;  ///< id -> name, encoding
  std::string record_, chunk_;
  size_t chunk_pos_ = 0;
  uint64_t chunk_at_ = 0;
  bool ended_ = false, summary_ = false;
  int64_t chunks_ = 0;
  std::set<std::string> compressions_;
};

}  // namespace

std::unique_ptr<Storage> openMcap(const fs::path& file, const std::string& shown, uint64_t max_bytes) {
  auto s = std::make_unique<McapStorage>(file, shown, max_bytes);
  if (!s->hasSummary()) {
    // No summary (or a file cut short): one pass to find every channel and count its messages.
    McapStorage scan(file, shown, max_bytes);
    std::vector<InputDamage> ignored;
    std::map<uint32_t, int64_t> counts;
    while (const auto m = scan.next(&ignored)) ++counts[m->topic_id];
    std::vector<StorageTopic> topics = scan.topics();
    for (auto& t : topics) t.messages = counts.count(t.id) ? counts[t.id] : 0;
    s->adopt(topics);
  }
  return s;
}

}  // namespace gcslam::io::ros2
