#include "gcslam/io/ros2bag.hpp"

#include <mrpt/containers/yaml.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include "gcslam/common/fs.hpp"
#include "gcslam/io/cdr.hpp"
#include "gcslam/io/ros2_messages.hpp"
#include "ros2_storage.hpp"

namespace gcslam::io {
namespace fs = std::filesystem;

namespace {

constexpr int kNewestMetadata = 9;  ///< rosbag2's metadata.yaml versions this reader knows
constexpr char kMcapMagic[] = "\x89MCAP0\r\n";
constexpr char kSqliteMagic[] = "SQLite format 3";  // and a NUL: 16 bytes
constexpr char kZstdMagic[] = "\x28\xb5\x2f\xfd";
constexpr char kRos1Magic[] = "#ROSBAG V2.0\n";

enum class Format { None, Sqlite, Mcap, Zstd, Ros1 };

Format sniff(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  char b[16] = {};
  in.read(b, sizeof b);
  const auto n = static_cast<size_t>(in.gcount());
  if (n >= 8 && std::memcmp(b, kMcapMagic, 8) == 0) return Format::Mcap;
  if (n >= 16 && std::memcmp(b, kSqliteMagic, 16) == 0) return Format::Sqlite;
  if (n >= 4 && std::memcmp(b, kZstdMagic, 4) == 0) return Format::Zstd;
  if (n >= 13 && std::memcmp(b, kRos1Magic, 13) == 0) return Format::Ros1;
  return Format::None;
}

/// A file of a `compression_mode: file` bag, decompressed while it is read.
struct TempFile {
  fs::path path;
  ~TempFile() {
    std::error_code ec;
    if (!path.empty()) fs::remove(path, ec);
  }
};

struct Metadata {
  int version = 0;
  std::string storage;  ///< sqlite3, mcap
  std::vector<std::string> files;
  std::string compression_format, compression_mode;
  std::vector<BagTopic> topics;
};

using Node = mrpt::containers::yaml;

std::string scalar(const Node& n, const char* key) {
  if (!n.has(key)) return {};
  const auto& v = n[key];
  return v.isNullNode() ? std::string() : v.as<std::string>();
}

Metadata readMetadata(const fs::path& file) {
  Metadata m;
  Node doc;
  try {
    doc = Node::FromFile(file.string());
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": not readable YAML: " + std::string(e.what()).substr(0, 300));
  }
  try {
    if (!doc.isMap() || !doc.has("rosbag2_bagfile_information"))
      throw std::runtime_error("no rosbag2_bagfile_information");
    const Node info = doc["rosbag2_bagfile_information"];
    m.version = std::stoi(scalar(info, "version"));
    m.storage = scalar(info, "storage_identifier");
    m.compression_format = scalar(info, "compression_format");
    m.compression_mode = scalar(info, "compression_mode");
    if (info.has("relative_file_paths") && info["relative_file_paths"].isSequence())
      for (const auto& f : info["relative_file_paths"].asSequence()) m.files.push_back(f.as<std::string>());
    if (info.has("topics_with_message_count") && info["topics_with_message_count"].isSequence())
      for (const auto& t : info["topics_with_message_count"].asSequence()) {
        const Node entry(t);
        const Node meta = entry["topic_metadata"];
        BagTopic b;
        b.name = scalar(meta, "name");
        b.type = scalar(meta, "type");
        b.serialization = scalar(meta, "serialization_format");
        const std::string count = scalar(entry, "message_count");
        b.messages = count.empty() ? -1 : std::stoll(count);
        m.topics.push_back(b);
      }
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": not a rosbag2 metadata.yaml (" + std::string(e.what()).substr(0, 200) + ")");
  }
  if (m.version < 1 || m.version > kNewestMetadata)
    throw std::runtime_error(file.string() + ": rosbag2 metadata version " + std::to_string(m.version) +
                             ", which this reader does not know (1 to " + std::to_string(kNewestMetadata) + ")");
  if (m.files.empty()) throw std::runtime_error(file.string() + ": names no storage file (relative_file_paths)");
  if (!m.compression_format.empty() && m.compression_format != "zstd")
    throw std::runtime_error(file.string() + ": compression_format '" + m.compression_format +
                             "', which this reader does not know (zstd)");
  if (!m.compression_format.empty() && m.compression_mode != "file" && m.compression_mode != "message" &&
      m.compression_mode != "FILE" && m.compression_mode != "MESSAGE")
    throw std::runtime_error(file.string() + ": compression_mode '" + m.compression_mode + "' (file or message)");
  std::transform(m.compression_mode.begin(), m.compression_mode.end(), m.compression_mode.begin(), ::tolower);
  return m;
}

}  // namespace

namespace ros2 {

std::string zstdDecompress(std::string_view frame, uint64_t max_bytes) {
  const unsigned long long size = ZSTD_getFrameContentSize(frame.data(), frame.size());
  if (size == ZSTD_CONTENTSIZE_ERROR) throw std::runtime_error("not a zstd frame");
  if (size != ZSTD_CONTENTSIZE_UNKNOWN) {
    if (size > max_bytes) throw std::runtime_error("a zstd frame of " + std::to_string(size) + " bytes, above runtime.max_record_mb");
    std::string out(size, '\0');
    const size_t n = ZSTD_decompress(out.data(), out.size(), frame.data(), frame.size());
    if (ZSTD_isError(n) || n != size) throw std::runtime_error(std::string("zstd: ") + (ZSTD_isError(n) ? ZSTD_getErrorName(n) : "short frame"));
    return out;
  }
  std::string out;
  ZSTD_DStream* z = ZSTD_createDStream();
  ZSTD_inBuffer in{frame.data(), frame.size(), 0};
  std::string buf(ZSTD_DStreamOutSize(), '\0');
  size_t rc = 1;
  while (in.pos < in.size && rc != 0) {
    ZSTD_outBuffer o{buf.data(), buf.size(), 0};
    rc = ZSTD_decompressStream(z, &o, &in);
    if (ZSTD_isError(rc) || out.size() + o.pos > max_bytes) {
      ZSTD_freeDStream(z);
      throw std::runtime_error(ZSTD_isError(rc) ? std::string("zstd: ") + ZSTD_getErrorName(rc)
                                                : "a zstd frame above runtime.max_record_mb");
    }
    out.append(buf.data(), o.pos);
  }
  ZSTD_freeDStream(z);
  if (rc != 0) throw std::runtime_error("zstd frame cut short");
  return out;
}

void zstdDecompressFile(const fs::path& from, const fs::path& to) {
  // A bag file compresses 1.3-3x; beyond 200x (and 16 MiB) it is a decompression bomb, refused
  // before it fills the disk.
  const uint64_t limit = std::max<uint64_t>(uint64_t{16} << 20, 200 * fs::file_size(from));
  uint64_t written = 0;
  std::ifstream in(from, std::ios::binary);
  std::ofstream out(to, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + from.string());
  if (!out) throw std::runtime_error("cannot write " + to.string());
  ZSTD_DStream* z = ZSTD_createDStream();
  std::string ibuf(ZSTD_DStreamInSize(), '\0'), obuf(ZSTD_DStreamOutSize(), '\0');
  size_t rc = 0;
  uint64_t read = 0;
  while (in.read(ibuf.data(), static_cast<std::streamsize>(ibuf.size())) || in.gcount() > 0) {
    ZSTD_inBuffer i{ibuf.data(), static_cast<size_t>(in.gcount()), 0};
    while (i.pos < i.size) {
      ZSTD_outBuffer o{obuf.data(), obuf.size(), 0};
      rc = ZSTD_decompressStream(z, &o, &i);
      if (ZSTD_isError(rc)) {
        ZSTD_freeDStream(z);
        throw std::runtime_error(from.string() + ", byte " + std::to_string(read + i.pos) + ": zstd: " + ZSTD_getErrorName(rc));
      }
      out.write(obuf.data(), static_cast<std::streamsize>(o.pos));
      written += o.pos;
      if (written > limit) {
        ZSTD_freeDStream(z);
        throw std::runtime_error(from.string() + ": decompresses to more than " + std::to_string(limit >> 20) +
                                 " MiB (200 times its size): not a bag file");
      }
    }
    read += i.size;
  }
  // What the decompressor still holds once the input is consumed.
  for (ZSTD_inBuffer none{nullptr, 0, 0}; rc != 0;) {
    ZSTD_outBuffer o{obuf.data(), obuf.size(), 0};
    rc = ZSTD_decompressStream(z, &o, &none);
    if (ZSTD_isError(rc) || o.pos == 0 || (written += o.pos) > limit) break;
    out.write(obuf.data(), static_cast<std::streamsize>(o.pos));
  }
  ZSTD_freeDStream(z);
  if (!out) throw std::runtime_error("cannot write " + to.string() + " (disk full?)");
  // A file cut short decompresses to what it holds: its reader says where it ends.
}

}  // namespace ros2

BagKind bagKind(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return fs::exists(path / "metadata.yaml") ? BagKind::Ros2 : BagKind::None;
  if (path.filename() == "metadata.yaml") return BagKind::Ros2;
  switch (sniff(path)) {
    case Format::Ros1: return BagKind::Ros1;
    case Format::Sqlite: case Format::Mcap: case Format::Zstd: return BagKind::Ros2;
    default: return BagKind::None;
  }
}

struct Ros2Bag::Impl {
  fs::path shown;  ///< the path as given
  uint64_t max_bytes = 0;
  std::optional<Metadata> meta;
  std::vector<fs::path> files;  ///< storage files, in order
  bool message_compression = false, file_compression = false;
  std::vector<BagTopic> topics;
  std::map<std::string, size_t> topic_index;
  size_t file = 0;  ///< the one being read
  std::unique_ptr<ros2::Storage> storage;
  std::unique_ptr<TempFile> temp;
  std::map<uint32_t, size_t> to_topic;  ///< the storage's topic ids -> topics
  std::set<uint32_t> unknown_reported;
  std::string decompressed;  ///< a message of a compression_mode: message bag
  std::vector<InputDamage> damage;
  std::vector<std::string> storage_lines;
  int64_t messages_read = 0, messages_total = 0;

  size_t topicFor(const ros2::StorageTopic& t) {
    const auto [it, fresh] = topic_index.emplace(t.name, topics.size());
    if (fresh) {
      topics.push_back({t.name, t.type, t.serialization, t.messages});
    } else if (!t.type.empty() && !topics[it->second].type.empty() && t.type != topics[it->second].type) {
      // The schema (MCAP) or the topics table (sqlite3) and metadata.yaml disagree: which one
      // describes the bytes is not known, so neither is trusted.
      throw std::runtime_error(files[file].string() + ": topic " + t.name + " is " + t.type + " in the file, but " +
                               topics[it->second].type + (meta ? " in metadata.yaml" : " in an earlier file"));
    }
    return it->second;
  }
  void mapTopics() {
    for (const auto& t : storage->topics()) to_topic[t.id] = topicFor(t);
  }
  /// Opens files[file] (decompressing it if the bag says so). Throws what is wrong.
  void openFile() {
    storage.reset();
    temp.reset();
    to_topic.clear();
    unknown_reported.clear();
    const fs::path f = files[file];
    if (!fs::exists(f)) throw std::runtime_error(f.string() + ": missing (named by the bag's metadata.yaml)");
    fs::path read = f;
    Format fmt = sniff(f);
    if (fmt == Format::Zstd) {
      temp = std::make_unique<TempFile>();
      temp->path = fs::temp_directory_path() / ("gcslam_ros2bag_" + std::to_string(::getpid()) + "_" +
                                                 f.filename().replace_extension().string());
      ros2::zstdDecompressFile(f, temp->path);
      read = temp->path;
      fmt = sniff(read);
    }
    const std::string name = f.string();
    if (fmt == Format::Sqlite) storage = ros2::openSqlite(read, name, max_bytes);
    else if (fmt == Format::Mcap) storage = ros2::openMcap(read, name, max_bytes);
    else throw std::runtime_error(name + ", byte 0: neither an sqlite3 database nor an MCAP file");
    mapTopics();
    storage_lines.push_back(f.filename().string() + ": " + storage->describe());
  }
};

Ros2Bag::Ros2Bag(const fs::path& path, uint64_t max_record_bytes) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.shown = path;
  m.max_bytes = max_record_bytes;
  if (!fs::exists(path)) throw std::runtime_error("bag " + path.string() + " does not exist");
  fs::path metadata;
  if (fs::is_directory(path)) {
    metadata = path / "metadata.yaml";
    if (!fs::exists(metadata))
      throw std::runtime_error(path.string() + ": a folder without metadata.yaml (give its .db3 or .mcap file instead)");
  } else if (path.filename() == "metadata.yaml") {
    metadata = path;
  }
  if (!metadata.empty()) {
    m.meta = readMetadata(metadata);
    for (const auto& f : m.meta->files) m.files.push_back(metadata.parent_path() / f);
    m.message_compression = m.meta->compression_mode == "message";
    m.file_compression = m.meta->compression_mode == "file";
    for (const auto& t : m.meta->topics) {
      m.topic_index.emplace(t.name, m.topics.size());
      m.topics.push_back(t);
      m.messages_total += std::max<int64_t>(0, t.messages);
    }
    // A file the metadata names but that is missing is refused before anything is read.
    for (const auto& f : m.files)
      if (!fs::exists(f)) throw std::runtime_error(f.string() + ": missing (named by " + metadata.string() + ")");
  } else {
    m.files.push_back(path);
  }
  m.openFile();
  if (!m.meta)
    for (const auto& t : m.topics) m.messages_total += std::max<int64_t>(0, t.messages);
}

Ros2Bag::~Ros2Bag() = default;

const std::vector<BagTopic>& Ros2Bag::topics() const { return impl_->topics; }
const std::vector<InputDamage>& Ros2Bag::damage() const { return impl_->damage; }

std::optional<BagMessage> Ros2Bag::next() {
  Impl& m = *impl_;
  while (true) {
    if (!m.storage) {
      if (m.file + 1 >= m.files.size()) return std::nullopt;
      ++m.file;
      try {
        m.openFile();
      } catch (const std::exception& e) {
        m.damage.push_back({m.files[m.file].string(), "the file", std::string(e.what()) + "; stepped over"});
        continue;
      }
    }
    auto raw = m.storage->next(&m.damage);
    if (!raw) {
      m.storage.reset();
      m.temp.reset();
      if (m.file + 1 >= m.files.size()) return std::nullopt;
      continue;
    }
    auto t = m.to_topic.find(raw->topic_id);
    if (t == m.to_topic.end()) {
      m.mapTopics();  // an MCAP channel defined since the file was opened
      t = m.to_topic.find(raw->topic_id);
    }
    if (t == m.to_topic.end()) {
      if (m.unknown_reported.insert(raw->topic_id).second)
        m.damage.push_back({raw->where, "topic id " + std::to_string(raw->topic_id),
                            "messages of a topic id the file's topics do not define; stepped over"});
      continue;
    }
    ++m.messages_read;
    BagMessage out;
    out.topic = t->second;
    out.log_time_ns = raw->log_time_ns;
    out.where = std::move(raw->where);
    out.data = raw->data;
    if (m.message_compression) {
      try {
        m.decompressed = ros2::zstdDecompress(raw->data, m.max_bytes);
      } catch (const std::exception& e) {
        m.damage.push_back({out.where, "its data", std::string(e.what()) + " (compression_mode: message); stepped over"});
        continue;
      }
      out.data = m.decompressed;
    }
    return out;
  }
}

void Ros2Bag::count() {
  for (auto& t : impl_->topics) t.messages = 0;
  while (const auto msg = next()) ++impl_->topics[msg->topic].messages;
}

double Ros2Bag::progress() const {
  const Impl& m = *impl_;
  if (m.messages_total > 0) return std::min(1.0, static_cast<double>(m.messages_read) / static_cast<double>(m.messages_total));
  const double within = m.storage ? std::max(0.0, m.storage->progress()) : 1.0;
  return (static_cast<double>(m.file) + within) / static_cast<double>(m.files.size());
}

std::string Ros2Bag::describe() const { return "ROS 2 bag " + impl_->shown.string(); }

std::string Ros2Bag::summary() const {
  const Impl& m = *impl_;
  std::string s = m.meta ? "ROS 2 bag, metadata version " + std::to_string(m.meta->version) + ", storage " + m.meta->storage +
                               ", " + std::to_string(m.files.size()) + " file(s)"
                         : std::string("ROS 2 storage file (no metadata.yaml)");
  if (m.meta && !m.meta->compression_format.empty())
    s += ", " + m.meta->compression_format + " compression per " + m.meta->compression_mode;
  for (const auto& l : m.storage_lines) s += "\n  " + l;
  return s;
}

// --- the sensor source ------------------------------------------------------------------

namespace {

/// ROS 1 and ROS 2 name a type with and without its "/msg/".
bool sameType(std::string a, std::string b) {
  for (std::string* s : {&a, &b})
    if (const auto at = s->find("/msg/"); at != std::string::npos) s->erase(at, 4);
  return a == b;
}

std::string topicList(const std::vector<BagTopic>& topics) {
  std::string list;
  for (const auto& t : topics) list += "\n  " + t.name + " (" + t.type + ")";
  return list;
}

}  // namespace

Ros2BagSource::Ros2BagSource(const fs::path& bag, const RosbagTopics& topics, const Eigen::Isometry3d& T_body_lidar,
                             uint64_t max_record_bytes)
    : bag_(std::make_unique<Ros2Bag>(bag, max_record_bytes)), topics_(topics), T_body_lidar_(T_body_lidar) {
  if (topics.lidar.empty() || topics.imu.empty()) throw std::runtime_error("bag import needs a LiDAR topic and an IMU topic");
  const auto& all = bag_->topics();
  const std::vector<std::pair<std::string, std::vector<std::string>>> wanted = {
      {topics.lidar, {ros2::kPointCloud2, ros2::kLivoxCustomMsg}},
      {topics.imu, {ros2::kImu}},
      {topics.gps, {ros2::kNavSatFix}},
      {topics.odom, {ros2::kOdometry}}};
  role_.assign(all.size(), -1);
  for (size_t r = 0; r < wanted.size(); ++r) {
    const std::string& name = wanted[r].first;  // (a structured binding cannot be captured in C++17)
    const std::vector<std::string>& types = wanted[r].second;
    if (name.empty()) continue;
    const auto it = std::find_if(all.begin(), all.end(), [&](const BagTopic& t) { return t.name == name; });
    if (it == all.end()) throw std::runtime_error("bag " + bag.string() + " has no topic " + name + "; its topics are:" + topicList(all));
    if (std::find(types.begin(), types.end(), it->type) == types.end())
      throw std::runtime_error("bag " + bag.string() + ": topic " + name + " is " + it->type + ", expected " + types[0] +
                               (types.size() > 1 ? " or " + types[1] : std::string()));
    if (it->serialization != "cdr")
      throw std::runtime_error("bag " + bag.string() + ": topic " + name + " is serialised as '" + it->serialization +
                               "', not cdr");
    role_[static_cast<size_t>(it - all.begin())] = static_cast<int>(r);
    if (r == 0) {
      livox_ = it->type == ros2::kLivoxCustomMsg;
      total_scans_ = it->messages;
    }
  }
}

Ros2BagSource::~Ros2BagSource() = default;

std::vector<InputDamage> Ros2BagSource::damage() const { return bag_->damage(); }

bool Ros2BagSource::readOne() {
  const auto msg = bag_->next();
  if (!msg) return false;
  const int role = msg->topic < role_.size() ? role_[msg->topic] : -1;
  if (role < 0) return true;
  std::optional<SensorEvent> ev;
  try {
    if (role == 0) {
      CloudCounts counts;
      ev = livox_ ? ros2::decodeLivoxCustomMsg(msg->data, T_body_lidar_, &counts)
                  : ros2::decodePointCloud2(msg->data, T_body_lidar_, &counts);
      dropped_points_ += counts.dropped_points;
      if (!counts.had_time) ++scans_without_time_;
    } else if (role == 1) {
      ev = ros2::decodeImu(msg->data);
    } else if (role == 2) {
      ev = ros2::decodeNavSatFix(msg->data);
    } else {
      ev = ros2::decodeOdometry(msg->data);
    }
  } catch (const std::exception& e) {
    // One message that does not decode ends the import there, as in the ROS 1 reader: what
    // follows a corrupt message cannot be trusted to be what the recorder wrote.
    done_ = true;
    throw DamagedInput({msg->where, "a " + bag_->topics()[msg->topic].type + " message on " + bag_->topics()[msg->topic].name,
                        e.what()});
  }
  window_.push(std::move(*ev));
  return true;
}

std::optional<SensorEvent> Ros2BagSource::next() {
  return window_.next([this] { return readOne(); }, &done_, &pending_damage_);
}

double Ros2BagSource::progress() const { return bag_->progress(); }
std::string Ros2BagSource::describe() const { return bag_->describe(); }

// --- either ROS version -------------------------------------------------------------------

BagListing listBag(const fs::path& path, uint64_t max_record_bytes) {
  BagListing l;
  l.kind = bagKind(path);
  if (l.kind == BagKind::Ros1) {
    l.storage = "ROS 1 bag (format 2.0)";
    l.topics = listRos1Bag(path, max_record_bytes);
  } else if (l.kind == BagKind::Ros2) {
    Ros2Bag bag(path, max_record_bytes);
    const bool known = std::all_of(bag.topics().begin(), bag.topics().end(), [](const BagTopic& t) { return t.messages >= 0; });
    if (!known) bag.count();
    l.storage = bag.summary();
    l.topics = bag.topics();
  } else {
    throw std::runtime_error(path.string() + " is neither a ROS 1 bag nor a ROS 2 bag (a folder with metadata.yaml, "
                                             "its metadata.yaml, an .db3 or an .mcap file)");
  }
  return l;
}

std::unique_ptr<EventSource> openBag(const fs::path& path, RosbagTopics topics, const Eigen::Isometry3d& T_body_lidar,
                                     uint64_t max_record_bytes) {
  const BagKind kind = bagKind(path);
  if (kind == BagKind::None)
    throw std::runtime_error(path.string() + " is neither a ROS 1 bag nor a ROS 2 bag");
  // Named LiDAR and IMU topics: the bag is not listed first (a ROS 1 bag cut short has no index
  // to list), and GPS and odometry are read only when named too, as before topics were chosen.
  if (topics.lidar.empty() || topics.imu.empty()) {
    const std::vector<BagTopic> all =
        kind == BagKind::Ros1 ? listRos1Bag(path, max_record_bytes) : Ros2Bag(path, max_record_bytes).topics();
    auto pick = [&](std::string& chosen, std::vector<std::string> types, const char* what, bool required) {
      if (!chosen.empty()) return;
      std::vector<std::string> found;
      for (const auto& t : all)
        for (const auto& type : types)
          if (sameType(t.type, type)) found.push_back(t.name);
      if (found.size() == 1) chosen = found[0];
      else if (required)
        throw std::runtime_error(path.string() + ": " + (found.empty() ? "no " : "more than one ") + what +
                                 " topic; name it (" + (found.empty() ? "its topics are:" : "candidates:") +
                                 topicList(all) + ")");
    };
    pick(topics.lidar, {ros2::kPointCloud2, ros2::kLivoxCustomMsg}, "LiDAR", true);
    pick(topics.imu, {ros2::kImu}, "IMU", true);
    pick(topics.gps, {ros2::kNavSatFix}, "GPS", false);
    pick(topics.odom, {ros2::kOdometry}, "odometry", false);
  }
  if (kind == BagKind::Ros1) return std::make_unique<RosbagSource>(path, topics, T_body_lidar, max_record_bytes);
  return std::make_unique<Ros2BagSource>(path, topics, T_body_lidar, max_record_bytes);
}

}  // namespace gcslam::io
