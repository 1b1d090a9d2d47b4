#include "ros2_bag_writer.hpp"

#include <lz4frame.h>
#include <sqlite3.h>
#include <zlib.h>
#include <zstd.h>

#include <cstring>
#include <fstream>
#include <map>
#include <stdexcept>

#include "gcslam/io/cdr.hpp"
#include "gcslam/io/ros2_messages.hpp"

namespace gcslam::testdata {
namespace fs = std::filesystem;

namespace {

struct Topic {
  const char* name;
  const char* type;
};

Topic topicOf(const SensorEvent& e, bool livox) {
  if (std::holds_alternative<LidarScan>(e)) return {"/points", livox ? io::ros2::kLivoxCustomMsg : io::ros2::kPointCloud2};
  if (std::holds_alternative<ImuSample>(e)) return {"/imu", io::ros2::kImu};
  if (std::holds_alternative<GpsFix>(e)) return {"/fix", io::ros2::kNavSatFix};
  return {"/odom", io::ros2::kOdometry};
}

void putHeader(io::cdr::Writer& w, int64_t utime, const std::string& frame) {
  w.put(static_cast<int32_t>(utime / 1'000'000));
  w.put(static_cast<uint32_t>((utime % 1'000'000) * 1000));
  w.putString(frame);
}

void putVector3(io::cdr::Writer& w, const Eigen::Vector3d& v) {
  for (int i = 0; i < 3; ++i) w.put(v[i]);
}

void putZeros(io::cdr::Writer& w, int n) {
  for (int i = 0; i < n; ++i) w.put(0.0);
}

// A Velodyne driver's layout: x y z intensity (float32), ring (uint16), time (float32 s after
// the stamp), 22 bytes a point.
void putCloud(io::cdr::Writer& w, const LidarScan& s, bool big) {
  putHeader(w, s.utime, s.frame_id);
  w.put(uint32_t{1});
  w.put(static_cast<uint32_t>(s.points.size()));
  const std::pair<const char*, std::pair<uint32_t, uint8_t>> fields[] = {
      {"x", {0, 7}}, {"y", {4, 7}}, {"z", {8, 7}}, {"intensity", {12, 7}}, {"ring", {16, 4}}, {"time", {18, 7}}};
  w.putCount(6);
  for (const auto& [name, f] : fields) {
    w.putString(name);
    w.put(f.first);
    w.put(f.second);
    w.put(uint32_t{1});
  }
  w.put(static_cast<uint8_t>(big));
  const uint32_t step = 22;
  w.put(step);
  w.put(static_cast<uint32_t>(step * s.points.size()));
  std::string data(step * s.points.size(), '\0');
  auto store = [&](char* at, auto v) {
    std::memcpy(at, &v, sizeof v);
    if (big) std::reverse(at, at + sizeof v);
  };
  for (size_t i = 0; i < s.points.size(); ++i) {
    const LidarPoint& p = s.points[i];
    char* at = data.data() + i * step;
    store(at, p.x), store(at + 4, p.y), store(at + 8, p.z), store(at + 12, p.intensity);
    store(at + 16, static_cast<uint16_t>(p.ring)), store(at + 18, p.t);
  }
  w.putCount(static_cast<uint32_t>(data.size()));
  w.putBytes(data);
  w.put(uint8_t{1});
}

void putLivox(io::cdr::Writer& w, const LidarScan& s) {
  putHeader(w, s.utime, s.frame_id);
  w.put(static_cast<uint64_t>(s.utime) * 1000);
  w.put(static_cast<uint32_t>(s.points.size()));
  w.put(uint8_t{0});
  for (int i = 0; i < 3; ++i) w.put(uint8_t{0});
  w.putCount(static_cast<uint32_t>(s.points.size()));
  for (const LidarPoint& p : s.points) {
    w.put(static_cast<uint32_t>(std::llround(static_cast<double>(p.t) * 1e9)));
    w.put(p.x), w.put(p.y), w.put(p.z);
    w.put(static_cast<uint8_t>(std::min(255.0f, std::max(0.0f, p.intensity))));
    w.put(uint8_t{0});
    w.put(static_cast<uint8_t>(std::max<int16_t>(0, p.ring)));
  }
}

std::string zstd(std::string_view in) {
  std::string out(ZSTD_compressBound(in.size()), '\0');
  out.resize(ZSTD_compress(out.data(), out.size(), in.data(), in.size(), 3));
  return out;
}

std::string lz4(std::string_view in) {
  std::string out(LZ4F_compressFrameBound(in.size(), nullptr), '\0');
  out.resize(LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), nullptr));
  return out;
}

// --- MCAP ---------------------------------------------------------------------------------

class McapFile {
 public:
  McapFile(const fs::path& path, const Ros2BagOptions& o) : out_(path, std::ios::binary), o_(o) {
    out_.write("\x89MCAP0\r\n", 8);
    std::string h;
    str(h, "ros2"), str(h, "gcslam tests");
    record(0x01, h, &top_);
    flushTop();
  }
  void message(const std::string& topic, const std::string& type, int64_t log_ns, const std::string& data) {
    auto [it, fresh] = channels_.emplace(topic, static_cast<uint16_t>(channels_.size() + 1));
    std::string* into = o_.chunked ? &chunk_ : &top_;
    if (fresh) {
      std::string sc, ch;
      u16(sc, it->second), str(sc, type), str(sc, "ros2msg"), str(sc, "");
      record(0x03, sc, into);
      u16(ch, it->second), u16(ch, it->second), str(ch, topic), str(ch, "cdr"), u32(ch, 0);
      record(0x04, ch, into);
      summary_schemas_ += last_two_;
    }
    std::string m;
    u16(m, it->second), u32(m, 0), u64(m, static_cast<uint64_t>(log_ns)), u64(m, static_cast<uint64_t>(log_ns));
    m += data;
    record(0x05, m, into);
    ++counts_[it->second];
    start_ = std::min(start_, log_ns), end_ = std::max(end_, log_ns);
    if (!o_.chunked) flushTop();
    else if (chunk_.size() >= o_.chunk_bytes) closeChunk();
  }
  void close() {
    closeChunk();
    flushTop();
    std::string data_end;
    u32(data_end, 0);
    record(0x0F, data_end, &top_);
    flushTop();
    uint64_t summary_start = 0;
    if (o_.summary) {
      summary_start = static_cast<uint64_t>(out_.tellp());
      std::string stats;
      uint64_t total = 0;
      for (const auto& [id, n] : counts_) total += n;
      u64(stats, total), u16(stats, static_cast<uint16_t>(channels_.size())), u32(stats, static_cast<uint32_t>(channels_.size()));
      u32(stats, 0), u32(stats, 0), u32(stats, chunks_), u64(stats, static_cast<uint64_t>(start_)), u64(stats, static_cast<uint64_t>(end_));
      std::string map;
      for (const auto& [id, n] : counts_) u16(map, id), u64(map, n);
      u32(stats, static_cast<uint32_t>(map.size()));
      stats += map;
      top_ += summary_schemas_;
      record(0x0B, stats, &top_);
      flushTop();
    }
    std::string footer;
    u64(footer, summary_start), u64(footer, 0), u32(footer, 0);
    record(0x02, footer, &top_);
    flushTop();
    out_.write("\x89MCAP0\r\n", 8);
  }

 private:
  static void u16(std::string& s, uint16_t v) { s.append(reinterpret_cast<const char*>(&v), 2); }
  static void u32(std::string& s, uint32_t v) { s.append(reinterpret_cast<const char*>(&v), 4); }
  static void u64(std::string& s, uint64_t v) { s.append(reinterpret_cast<const char*>(&v), 8); }
  static void str(std::string& s, std::string_view v) {
    u32(s, static_cast<uint32_t>(v.size()));
    s += v;
  }
  void record(uint8_t op, const std::string& body, std::string* into) {
    std::string r(1, static_cast<char>(op));
    u64(r, body.size());
    r += body;
    if (op == 0x03) last_two_ = r;
    else if (op == 0x04) last_two_ += r;
    *into += r;
  }
  void flushTop() {
    out_.write(top_.data(), static_cast<std::streamsize>(top_.size()));
    top_.clear();
  }
  void closeChunk() {
    if (chunk_.empty()) return;
    const std::string packed = o_.chunk_compression == "zstd" ? zstd(chunk_) : o_.chunk_compression == "lz4" ? lz4(chunk_) : chunk_;
    std::string c;
    u64(c, 0), u64(c, 0), u64(c, chunk_.size());
    u32(c, static_cast<uint32_t>(::crc32(0L, reinterpret_cast<const Bytef*>(chunk_.data()), static_cast<uInt>(chunk_.size()))));
    str(c, o_.chunk_compression);
    u64(c, packed.size());
    c += packed;
    record(0x06, c, &top_);
    flushTop();
    chunk_.clear();
    ++chunks_;
  }

  std::ofstream out_;
  Ros2BagOptions o_;
  std::map<std::string, uint16_t> channels_;
  std::map<uint16_t, uint64_t> counts_;
  std::string top_, chunk_, summary_schemas_, last_two_;
  uint32_t chunks_ = 0;
  int64_t start_ = INT64_MAX, end_ = 0;
};

// --- sqlite3 ------------------------------------------------------------------------------

class SqliteFile {
 public:
  explicit SqliteFile(const fs::path& path) {
    if (sqlite3_open(path.c_str(), &db_) != SQLITE_OK) throw std::runtime_error("cannot create " + path.string());
    exec("CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);"
         "INSERT INTO schema VALUES (4, 'jazzy');"
         "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,"
         " serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL, type_description_hash TEXT NOT NULL);"
         "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, data BLOB NOT NULL);"
         "CREATE INDEX timestamp_idx ON messages (timestamp ASC);"
         "BEGIN;");
    sqlite3_prepare_v2(db_, "INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)", -1, &insert_, nullptr);
  }
  void message(const std::string& topic, const std::string& type, int64_t log_ns, const std::string& data) {
    auto [it, fresh] = topics_.emplace(topic, static_cast<int>(topics_.size() + 1));
    if (fresh)
      exec("INSERT INTO topics VALUES (" + std::to_string(it->second) + ", '" + topic + "', '" + type + "', 'cdr', '', '');");
    sqlite3_bind_int(insert_, 1, it->second);
    sqlite3_bind_int64(insert_, 2, log_ns);
    sqlite3_bind_blob(insert_, 3, data.data(), static_cast<int>(data.size()), SQLITE_TRANSIENT);
    if (sqlite3_step(insert_) != SQLITE_DONE) throw std::runtime_error("sqlite3 insert failed");
    sqlite3_reset(insert_);
  }
  void close() {
    sqlite3_finalize(insert_);
    exec("COMMIT;");
    sqlite3_close(db_);
  }

 private:
  void exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string why = err ? err : "?";
      sqlite3_free(err);
      throw std::runtime_error("sqlite3: " + why);
    }
  }
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_ = nullptr;
  std::map<std::string, int> topics_;
};

}  // namespace

std::string encodeRos2(const SensorEvent& e, bool big, bool livox) {
  io::cdr::Writer w(big);
  if (const auto* s = std::get_if<LidarScan>(&e)) {
    if (livox) putLivox(w, *s);
    else putCloud(w, *s, big);
  } else if (const auto* i = std::get_if<ImuSample>(&e)) {
    putHeader(w, i->utime, i->frame_id);
    const Eigen::Quaterniond q = i->q_world_body.value_or(Eigen::Quaterniond::Identity());
    w.put(q.x()), w.put(q.y()), w.put(q.z()), w.put(q.w());
    w.put(i->q_world_body ? 0.0 : -1.0);
    putZeros(w, 8);
    putVector3(w, i->angular_velocity);
    putZeros(w, 9);
    putVector3(w, i->specific_force);
    putZeros(w, 9);
  } else if (const auto* g = std::get_if<GpsFix>(&e)) {
    putHeader(w, g->utime, g->frame_id);
    const int8_t status = g->fix_type == FixType::None ? -1 : g->fix_type == FixType::Single ? 0 : g->fix_type == FixType::Dgps ? 1 : 2;
    w.put(status);
    w.put(uint16_t{1});
    w.put(g->latitude_deg), w.put(g->longitude_deg), w.put(g->altitude_m);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) w.put(g->cov_enu(r, c));
    w.put(uint8_t{3});
  } else if (const auto* o = std::get_if<WheelOdom>(&e)) {
    putHeader(w, o->utime, "odom");
    w.putString(o->frame_id);
    putZeros(w, 6);
    w.put(1.0);  // pose.orientation.w
    putZeros(w, 36);
    putVector3(w, o->linear_velocity);
    putVector3(w, o->angular_velocity);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) w.put(r == c ? o->velocity_variance[r] : 0.0);
  }
  return w.bytes();
}

void writeRos2Bag(const fs::path& dir, const std::vector<SensorEvent>& events, const Ros2BagOptions& o) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  const bool mcap = o.storage == Ros2BagOptions::Storage::Mcap;
  const std::string ext = mcap ? ".mcap" : ".db3";
  std::vector<std::string> files;
  std::map<std::string, std::pair<std::string, int64_t>> topics;  // name -> type, count
  const size_t per_file = (events.size() + static_cast<size_t>(o.files) - 1) / static_cast<size_t>(o.files);
  for (int f = 0; f < o.files; ++f) {
    const std::string name = dir.filename().string() + "_" + std::to_string(f) + ext;
    const fs::path path = dir / name;
    std::unique_ptr<McapFile> m;
    std::unique_ptr<SqliteFile> q;
    if (mcap) m = std::make_unique<McapFile>(path, o);
    else q = std::make_unique<SqliteFile>(path);
    for (size_t k = f * per_file; k < std::min(events.size(), (f + 1) * per_file); ++k) {
      const Topic t = topicOf(events[k], o.livox);
      std::string data = encodeRos2(events[k], o.big_endian, o.livox);
      if (o.compression_mode == "message") data = zstd(data);
      const int64_t ns = eventUtime(events[k]) * 1000;
      if (m) m->message(t.name, t.type, ns, data);
      else q->message(t.name, t.type, ns, data);
      auto& entry = topics[t.name];
      entry.first = t.type;
      ++entry.second;
    }
    if (m) m->close();
    else q->close();
    m.reset();  // its stream flushed and closed before the file is read again
    if (o.compression_mode == "file") {
      std::ifstream in(path, std::ios::binary);
      const std::string raw((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      std::ofstream(dir / (name + ".zstd"), std::ios::binary) << zstd(raw);
      fs::remove(path);
      files.push_back(name + ".zstd");
    } else {
      files.push_back(name);
    }
  }
  std::ofstream meta(dir / "metadata.yaml");
  meta << "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: " << (mcap ? "mcap" : "sqlite3")
       << "\n  relative_file_paths:\n";
  for (const auto& f : files) meta << "    - " << f << "\n";
  meta << "  topics_with_message_count:\n";
  for (const auto& [name, tc] : topics)
    meta << "    - topic_metadata:\n        name: " << name << "\n        type: " << tc.first
         << "\n        serialization_format: cdr\n        offered_qos_profiles: \"\"\n      message_count: " << tc.second << "\n";
  meta << "  compression_format: \"" << (o.compression_mode.empty() ? "" : "zstd") << "\"\n  compression_mode: \""
       << o.compression_mode << "\"\n";
}

}  // namespace gcslam::testdata
