#include "gcslam/io/rosbag.hpp"

#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/NavSatFix.h>
#include <sensor_msgs/PointCloud2.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <stdexcept>

#include "gcslam/common/alloc_guard.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/io/pointcloud.hpp"

namespace gcslam::io {
namespace {

int64_t rosUtime(const ros::Time& t) {
  return static_cast<int64_t>(t.sec) * 1'000'000 + static_cast<int64_t>(t.nsec) / 1000;
}

/// The name=value fields of a bag record header (each an int32 length and its bytes), checked
/// to lie inside it. Throws `damaged(what)` otherwise.
template <class Damaged>
std::map<std::string, std::string> headerFields(const char* p, size_t n, const Damaged& damaged) {
  std::map<std::string, std::string> fields;
  for (size_t h = 0; h < n;) {
    if (n - h < 4) throw damaged("a header field cut short");
    uint32_t flen = 0;
    std::memcpy(&flen, p + h, 4);
    h += 4;
    if (flen > n - h) throw damaged("a header field longer than its header");
    const std::string field(p + h, flen);
    h += flen;
    const size_t eq = field.find('=');
    if (eq == std::string::npos) throw damaged("a header field without '='");
    fields[field.substr(0, eq)] = field.substr(eq + 1);
  }
  return fields;
}

constexpr char kOpChunk = 0x05, kOpConnection = 0x07;

/// Walks the bag's records (format 2.0: "#ROSBAG V2.0\n", then records of an int32 header
/// length, the header's name=value fields, an int32 data length and the data) before rosbag
/// reads it: rosbag sizes its buffers with realloc from these lengths, beyond the reach of the
/// allocation ceiling, and parses connection records without bounds (ros::Header::parse reads
/// past its buffer). Every length must fit in what holds it and in `max_bytes`, a chunk's
/// uncompressed size too; the records inside uncompressed chunks and the fields of every
/// connection record are checked the same way. Throws std::runtime_error naming the byte offset.
struct BagLayout {
  std::vector<std::pair<uint64_t, uint32_t>> chunks;  ///< offset and length of each chunk's data
  bool all_uncompressed = true;
  std::optional<std::string> damage;  ///< where the walk stopped, and why
  uint64_t damage_at = 0;
};

/// The walk below, recording the damage (and the chunks before it) instead of throwing it.
BagLayout bagLayout(const std::filesystem::path& path, uint64_t max_bytes);

/// The walk of checkBagStructure, one step per kind of record.
class BagWalker {
 public:
  BagWalker(const std::filesystem::path& path, uint64_t max_bytes, BagLayout* layout)
      : path_(path), max_bytes_(max_bytes), layout_(layout), in_(path, std::ios::binary) {
    if (!in_) throw std::runtime_error("cannot open bag " + path.string());
    size_ = std::filesystem::file_size(path);
  }

  void walk() {
    const std::string magic = "#ROSBAG V2.0\n";
    std::string head(magic.size(), '\0');
    if (!in_.read(head.data(), static_cast<std::streamsize>(head.size())) || head != magic)
      throw std::runtime_error("bag " + path_.string() + " is not a ROS1 bag of format 2.0 (no '#ROSBAG V2.0' line)");
    for (uint64_t pos = magic.size(); pos < size_;) pos = record(pos);
  }

 private:
  /// How the damage at byte `at` is told.
  auto damagedAt(uint64_t at) const {
    return [this, at](const std::string& what) {
      return std::runtime_error("bag " + path_.string() + " is damaged at byte " + std::to_string(at) + ": " + what +
                                " (rosbag cannot read such a bag; `rosbag reindex` repairs a bag cut short)");
    };
  }

  /// The int32 length at `at`, which must fit in the file and in max_bytes.
  uint32_t readLength(uint64_t at, const char* what) {
    const auto damaged = damagedAt(at);
    if (size_ - at < 4) throw damaged(std::string("truncated before the ") + what);
    uint32_t v = 0;
    in_.seekg(static_cast<std::streamoff>(at));
    in_.read(reinterpret_cast<char*>(&v), 4);
    if (!in_) throw damaged(std::string("unreadable ") + what);
    if (v > size_ - at - 4) throw damaged(std::string(what) + " " + std::to_string(v) + " runs past the end of the file");
    if (v > max_bytes_) throw damaged(std::string(what) + " " + std::to_string(v) + " above runtime.max_record_mb");
    return v;
  }

  /// One record of the file at `pos`; returns where the next starts.
  uint64_t record(uint64_t pos) {
    const uint64_t start = pos;
    layout_->damage_at = start;
    const auto damaged = damagedAt(start);
    const uint32_t header_len = readLength(pos, "record header length");
    std::string header(header_len, '\0');
    in_.read(header.data(), header_len);
    const auto fields = headerFields(header.data(), header.size(), damaged);
    pos += 4 + header_len;
    const uint32_t data_len = readLength(pos, "record data length");
    const auto op = fields.find("op");
    const char code = op != fields.end() && op->second.size() == 1 ? op->second[0] : 0;
    if (code == kOpChunk) {
      chunk(fields, pos + 4, data_len, damaged);
    } else if (code == kOpConnection) {
      std::string data(data_len, '\0');
      in_.read(data.data(), data_len);
      headerFields(data.data(), data.size(), damaged);
    }
    return pos + 4 + uint64_t{data_len};
  }

  /// A chunk record whose data (`data_len` bytes) starts at `data_at`: its declared size within
  /// max_bytes, and an uncompressed chunk's records walked in memory.
  template <class Damaged>
  void chunk(const std::map<std::string, std::string>& fields, uint64_t data_at, uint32_t data_len,
             const Damaged& damaged) {
    const auto sz = fields.find("size");
    uint32_t chunk_size = 0;
    if (sz == fields.end() || sz->second.size() != 4) throw damaged("a chunk without its size");
    std::memcpy(&chunk_size, sz->second.data(), 4);
    if (chunk_size > max_bytes_) throw damaged("a chunk of " + std::to_string(chunk_size) + " bytes, above runtime.max_record_mb");
    const auto comp = fields.find("compression");
    if (comp != fields.end() && comp->second == "none") {
      if (chunk_size != data_len) throw damaged("an uncompressed chunk whose size is not its data length");
      std::string data(data_len, '\0');
      in_.read(data.data(), data_len);
      chunkRecords(data, data_at);
    } else {
      layout_->all_uncompressed = false;
    }
    layout_->chunks.emplace_back(data_at, data_len);
  }

  /// The records of an uncompressed chunk (held in memory, from file byte `base`): the same
  /// checks against the chunk's bytes.
  void chunkRecords(const std::string& bytes, uint64_t base) const {
    for (size_t pos = 0; pos < bytes.size();) {
      const auto damaged = damagedAt(base + pos);
      uint32_t len = 0;
      if (bytes.size() - pos < 4) throw damaged("a record in a chunk cut short");
      std::memcpy(&len, bytes.data() + pos, 4);
      if (len > bytes.size() - pos - 4) throw damaged("a record header longer than its chunk");
      const auto fields = headerFields(bytes.data() + pos + 4, len, damaged);
      pos += 4 + len;
      if (bytes.size() - pos < 4) throw damaged("a record in a chunk cut short");
      std::memcpy(&len, bytes.data() + pos, 4);
      if (len > bytes.size() - pos - 4) throw damaged("record data longer than its chunk");
      const auto op = fields.find("op");
      if (op != fields.end() && op->second == std::string(1, kOpConnection))
        headerFields(bytes.data() + pos + 4, len, damaged);
      pos += 4 + len;
    }
  }

  const std::filesystem::path& path_;
  uint64_t max_bytes_;
  BagLayout* layout_;
  std::ifstream in_;
  uint64_t size_ = 0;
};

void checkBagStructure(const std::filesystem::path& path, uint64_t max_bytes, BagLayout* layout) {
  BagWalker(path, max_bytes, layout).walk();
}

BagLayout bagLayout(const std::filesystem::path& path, uint64_t max_bytes) {
  BagLayout layout;
  try {
    checkBagStructure(path, max_bytes, &layout);
  } catch (const std::runtime_error& e) {
    if (layout.damage_at == 0) throw;  // not a bag at all
    layout.damage = e.what();
  }
  return layout;
}

}  // namespace

struct RosbagSource::Impl {
  std::filesystem::path path;
  RosbagTopics topics;
  Eigen::Isometry3d T_body_lidar;
  rosbag::Bag bag;
  std::unique_ptr<rosbag::View> view;
  rosbag::View::iterator it;
  ros::Time begin, end;
  std::ifstream seq_in;
  // A damaged bag (rosbag cannot open it without its index) is read record by record from its
  // uncompressed chunks up to the damage.
  bool sequential = false;
  BagLayout layout;
  size_t next_chunk = 0;
  std::string chunk;  ///< the chunk being read
  size_t chunk_pos = 0;
  std::map<uint32_t, std::string> connection_topic;
  struct Raw {
    std::string topic;
    ros::Time time;
    const uint8_t* data;
    uint32_t size;
  };
  /// The next message record of the chunks before the damage, or nullopt at the damage.
  std::optional<Raw> nextRaw(std::ifstream& in);
};

std::optional<RosbagSource::Impl::Raw> RosbagSource::Impl::nextRaw(std::ifstream& in) {
  auto le32 = [&](size_t at) {
    uint32_t v;
    std::memcpy(&v, chunk.data() + at, 4);
    return v;
  };
  auto noDamage = [](const std::string&) { return std::runtime_error("bag chunk changed while read"); };
  while (true) {
    if (chunk_pos >= chunk.size()) {
      if (next_chunk >= layout.chunks.size()) return std::nullopt;
      const auto [offset, len] = layout.chunks[next_chunk++];
      chunk.assign(len, '\0');
      in.seekg(static_cast<std::streamoff>(offset));
      in.read(chunk.data(), len);
      chunk_pos = 0;
      continue;
    }
    // bagLayout() checked every length of these records.
    const uint32_t hlen = le32(chunk_pos);
    const auto fields = headerFields(chunk.data() + chunk_pos + 4, hlen, noDamage);
    const size_t data_at = chunk_pos + 8 + hlen;
    const uint32_t dlen = le32(chunk_pos + 4 + hlen);
    chunk_pos = data_at + dlen;
    const auto op = fields.find("op");
    if (op == fields.end() || op->second.size() != 1) continue;
    const auto conn = fields.find("conn");
    if (op->second[0] == kOpConnection) {
      const auto topic = fields.find("topic");
      if (conn != fields.end() && conn->second.size() == 4 && topic != fields.end()) {
        uint32_t id;
        std::memcpy(&id, conn->second.data(), 4);
        connection_topic[id] = topic->second;
      }
    } else if (op->second[0] == 0x02) {  // message data
      const auto time = fields.find("time");
      if (conn == fields.end() || conn->second.size() != 4 || time == fields.end() || time->second.size() != 8) continue;
      uint32_t id, sec, nsec;
      std::memcpy(&id, conn->second.data(), 4);
      std::memcpy(&sec, time->second.data(), 4);
      std::memcpy(&nsec, time->second.data() + 4, 4);
      const auto t = connection_topic.find(id);
      if (t == connection_topic.end()) continue;
      return Raw{t->second, ros::Time(sec, std::min<uint32_t>(nsec, 999999999)),
                 reinterpret_cast<const uint8_t*>(chunk.data() + data_at), dlen};
    }
  }
}

RosbagSource::RosbagSource(const std::filesystem::path& bag, const RosbagTopics& topics,
                           const Eigen::Isometry3d& T_body_lidar, uint64_t max_record_bytes)
    : impl_(std::make_unique<Impl>()), max_record_bytes_(max_record_bytes) {
  impl_->path = bag;
  impl_->topics = topics;
  impl_->T_body_lidar = T_body_lidar;
  if (!std::filesystem::exists(bag)) throw std::runtime_error("bag " + bag.string() + " does not exist");
  if (topics.lidar.empty() || topics.imu.empty())
    throw std::runtime_error("bag import needs a LiDAR topic and an IMU topic");
  impl_->layout = bagLayout(bag, max_record_bytes);
  if (impl_->layout.damage) {
    if (impl_->layout.chunks.empty()) throw std::runtime_error(*impl_->layout.damage + "; nothing before it to read");
    if (!impl_->layout.all_uncompressed)
      throw std::runtime_error(*impl_->layout.damage + "; its chunks are compressed, which this reader cannot read without the index");
    // Read what comes before the damage record by record; the damage is reported at its end.
    impl_->sequential = true;
    impl_->seq_in.open(bag, std::ios::binary);
    return;
  }
  try {
    AllocationCeiling ceiling(static_cast<size_t>(max_record_bytes));
    impl_->bag.open(bag.string(), rosbag::bagmode::Read);
  } catch (const std::bad_alloc&) {
    throw std::runtime_error("cannot open bag " + bag.string() + ": its index asks for more than runtime.max_record_mb");
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot open bag " + bag.string() + ": " + e.what());
  }
  // Check that every requested topic exists with the expected type.
  const std::map<std::string, std::string> expected = {
      {topics.lidar, "sensor_msgs/PointCloud2"},
      {topics.imu, "sensor_msgs/Imu"},
      {topics.gps, "sensor_msgs/NavSatFix"},
      {topics.odom, "nav_msgs/Odometry"}};
  rosbag::View all(impl_->bag);
  std::map<std::string, std::string> present;
  for (const auto* c : all.getConnections()) present[c->topic] = c->datatype;
  std::vector<std::string> wanted;
  for (const auto& [topic, type] : expected) {
    if (topic.empty()) continue;
    auto p = present.find(topic);
    if (p == present.end()) {
      std::string list;
      for (const auto& kv : present) list += "\n  " + kv.first + " (" + kv.second + ")";
      throw std::runtime_error("bag " + bag.string() + " has no topic " + topic +
                               "; its topics are:" + list);
    }
    if (p->second != type)
      throw std::runtime_error("bag " + bag.string() + ": topic " + topic + " is " + p->second +
                               ", expected " + type);
    wanted.push_back(topic);
  }
  impl_->view = std::make_unique<rosbag::View>(impl_->bag, rosbag::TopicQuery(wanted));
  impl_->it = impl_->view->begin();
  impl_->begin = impl_->view->getBeginTime();
  impl_->end = impl_->view->getEndTime();
  total_scans_ = rosbag::View(impl_->bag, rosbag::TopicQuery(topics.lidar)).size();
}

RosbagSource::~RosbagSource() = default;

std::vector<BagTopic> listRos1Bag(const std::filesystem::path& path, uint64_t max_record_bytes) {
  const BagLayout layout = bagLayout(path, max_record_bytes);
  if (layout.damage) throw std::runtime_error(*layout.damage);
  rosbag::Bag bag;
  try {
    AllocationCeiling ceiling(static_cast<size_t>(max_record_bytes));
    bag.open(path.string(), rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot open bag " + path.string() + ": " + e.what());
  }
  std::map<std::string, BagTopic> topics;
  rosbag::View all(bag);
  for (const auto* c : all.getConnections()) topics[c->topic] = BagTopic{c->topic, c->datatype, "ros1", 0};
  std::vector<BagTopic> out;
  for (auto& [name, t] : topics) {
    t.messages = static_cast<int64_t>(rosbag::View(bag, rosbag::TopicQuery(name)).size());
    out.push_back(t);
  }
  return out;
}

namespace {

/// The PointCloud2 as the shared conversion reads it.
LidarScan fromPointCloud2(const sensor_msgs::PointCloud2& pc, const Eigen::Isometry3d& T_body_lidar,
                          CloudCounts* counts) {
  CloudView v;
  v.stamp_utime = rosUtime(pc.header.stamp);
  v.frame_id = pc.header.frame_id;
  v.height = pc.height, v.width = pc.width, v.point_step = pc.point_step;
  v.big_endian = pc.is_bigendian;
  for (const auto& f : pc.fields) v.fields.push_back({f.name, f.offset, f.datatype, f.count});
  v.data = pc.data.data();
  v.size = pc.data.size();
  return scanFromCloud(v, T_body_lidar, counts);
}

ImuSample fromImu(const sensor_msgs::Imu& msg) {
  ImuSample s;
  s.utime = rosUtime(msg.header.stamp);
  s.frame_id = msg.header.frame_id.empty() ? "body" : msg.header.frame_id;
  s.angular_velocity = {msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z};
  s.specific_force = {msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z};
  s.q_world_body = imuOrientation(msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z,
                                  msg.orientation_covariance[0]);
  return s;
}

GpsFix fromNavSatFix(const sensor_msgs::NavSatFix& msg) {
  GpsFix f;
  f.utime = rosUtime(msg.header.stamp);
  f.frame_id = msg.header.frame_id.empty() ? "gps" : msg.header.frame_id;
  f.latitude_deg = msg.latitude;
  f.longitude_deg = msg.longitude;
  f.altitude_m = msg.altitude;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) f.cov_enu(r, c) = msg.position_covariance[3 * r + c];
  f.fix_type = navSatFixType(msg.status.status, f.cov_enu);
  return f;
}

WheelOdom fromOdometry(const nav_msgs::Odometry& msg) {
  WheelOdom w;
  w.utime = rosUtime(msg.header.stamp);
  w.frame_id = msg.child_frame_id.empty() ? "body" : msg.child_frame_id;
  const auto& tw = msg.twist.twist;
  w.linear_velocity = {tw.linear.x, tw.linear.y, tw.linear.z};
  w.angular_velocity = {tw.angular.x, tw.angular.y, tw.angular.z};
  for (int i = 0; i < 6; ++i) {
    const double v = msg.twist.covariance[7 * i];  // the diagonal of the 6x6
    if (v > 0 && std::isfinite(v)) w.velocity_variance[i] = v;
  }
  return w;
}

/// A message record's bytes as `Msg` (ros::serialization throws on a short buffer).
template <class Msg>
Msg deserializeRaw(const uint8_t* data, uint32_t size) {
  Msg m;
  ros::serialization::IStream stream(const_cast<uint8_t*>(data), size);
  ros::serialization::deserialize(stream, m);
  return m;
}

template <class Msg>
boost::shared_ptr<Msg> instantiate(const rosbag::MessageInstance& m) {
  auto msg = m.instantiate<Msg>();
  if (!msg) throw std::runtime_error(std::string("not a ") + ros::message_traits::datatype<Msg>());
  return msg;
}

/// A message type as a value, to pass to a generic lambda.
template <class Msg>
struct Type {
  using type = Msg;
};

}  // namespace

bool RosbagSource::readOne() {
  const RosbagTopics& topics = impl_->topics;
  std::optional<SensorEvent> ev;
  std::string topic;
  double stamp_s = 0;
  // rosbag sizes its buffers and the messages' arrays from the bag's length fields: a forged
  // one is refused by the ceiling instead of allocated.
  AllocationCeiling ceiling(static_cast<size_t>(max_record_bytes_));
  auto damaged = [&](const std::string& what) {
    done_ = true;
    return DamagedInput({impl_->path.string(),
                         "message " + std::to_string(messages_) +
                             (topic.empty() ? std::string() : " (" + topic + " at " + std::to_string(stamp_s) + " s)"),
                         what});
  };
  // One conversion per topic, whichever way the message is decoded: `as(Type<Msg>{})` returns
  // the message as Msg.
  auto convert = [&](const auto& as) -> std::optional<SensorEvent> {
    if (topic == topics.lidar) {
      CloudCounts counts;
      auto scan = fromPointCloud2(as(Type<sensor_msgs::PointCloud2>{}), impl_->T_body_lidar, &counts);
      dropped_points_ += counts.dropped_points;
      if (!counts.had_time) ++scans_without_time_;
      return scan;
    }
    if (topic == topics.imu) return fromImu(as(Type<sensor_msgs::Imu>{}));
    if (!topics.gps.empty() && topic == topics.gps) return fromNavSatFix(as(Type<sensor_msgs::NavSatFix>{}));
    if (!topics.odom.empty() && topic == topics.odom) return fromOdometry(as(Type<nav_msgs::Odometry>{}));
    return std::nullopt;
  };
  try {
    if (impl_->sequential) {
      const auto raw = impl_->nextRaw(impl_->seq_in);
      if (!raw) {
        done_ = true;
        throw DamagedInput({impl_->path.string(), "byte " + std::to_string(impl_->layout.damage_at),
                            *impl_->layout.damage + "; every message before it was read"});
      }
      topic = raw->topic;
      stamp_s = raw->time.toSec();
      ev = convert([&](auto type) { return deserializeRaw<typename decltype(type)::type>(raw->data, raw->size); });
    } else {
      if (impl_->it == impl_->view->end()) return false;
      const rosbag::MessageInstance& m = *impl_->it;
      topic = m.getTopic();
      stamp_s = m.getTime().toSec();
      ev = convert([&](auto type) { return *instantiate<typename decltype(type)::type>(m); });
      ++impl_->it;
    }
  } catch (const DamagedInput&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw damaged("a length field asks for more than " + std::to_string(max_record_bytes_ >> 20) +
                  " MB (runtime.max_record_mb): corrupt message");
  } catch (const std::exception& e) {
    throw damaged(e.what());
  }
  ++messages_;
  if (ev) window_.push(std::move(*ev));
  return true;
}

std::optional<SensorEvent> RosbagSource::next() {
  return window_.next([this] { return readOne(); }, &done_, &pending_damage_);
}

double RosbagSource::progress() const {
  if (impl_->sequential)
    return impl_->layout.chunks.empty() ? 1.0 : static_cast<double>(impl_->next_chunk) / impl_->layout.chunks.size();
  if (impl_->it == impl_->view->end()) return 1.0;
  const double span = (impl_->end - impl_->begin).toSec();
  if (span <= 0) return -1;
  return std::clamp(((*impl_->it).getTime() - impl_->begin).toSec() / span, 0.0, 1.0);
}

std::string RosbagSource::describe() const { return "ROS bag " + impl_->path.string(); }

}  // namespace gcslam::io
