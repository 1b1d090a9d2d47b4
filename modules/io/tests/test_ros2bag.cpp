// ROS 2 bags: rosbag2's own test bags (../shared/data/ros2_bags, both storage formats), and
// bags written here from the simulator in every layout the reader knows, read back event for
// event; and the damage a bag can carry, each named.
#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>

#include "data_dir.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/io/cdr.hpp"
#include "gcslam/io/ros2_messages.hpp"
#include "gcslam/io/ros2bag.hpp"
#include "gcslam/simulator/simulator.hpp"
#include "ros2_bag_writer.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

namespace {

fs::path bags() { return testdata::dataDir() / "ros2_bags"; }

std::map<std::string, int64_t> readAll(io::Ros2Bag& bag, std::vector<std::pair<std::string, std::string>>* data = nullptr) {
  std::map<std::string, int64_t> n;
  while (const auto m = bag.next()) {
    ++n[bag.topics()[m->topic].name];
    if (data) data->emplace_back(bag.topics()[m->topic].name, std::string(m->data));
  }
  return n;
}

std::vector<SensorEvent> demoEvents(double seconds) {
  auto sp = sim::ScenarioParams::preset("demo");
  sp.duration_s = seconds;
  sim::Simulator s(sp);
  std::vector<SensorEvent> out;
  while (auto e = s.next()) out.push_back(std::move(*e));
  return out;
}

std::vector<SensorEvent> readSource(io::EventSource& src) {
  std::vector<SensorEvent> out;
  while (auto e = src.next()) out.push_back(std::move(*e));
  return out;
}

fs::path tmp(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("gcslam_ros2bag_" + name);
  fs::remove_all(d);
  return d;
}

}  // namespace

TEST(Ros2Bag, EveryRealBagOfRosbag2IsReadWithItsTopicsAndCounts) {
  GCSLAM_REQUIRE_DATA(bags());
  // The counts each bag's metadata.yaml gives; every message is read.
  const std::map<std::string, std::map<std::string, int64_t>> expected = {
      {"talker", {{"/topic", 10}, {"/rosout", 10}}},
      {"cdr_test", {{"/test_topic", 3}, {"/array_topic", 4}}},
  };
  for (const std::string storage : {"sqlite3", "mcap"}) {
    for (const auto& [name, counts] : expected) {
      SCOPED_TRACE(storage + "/" + name);
      io::Ros2Bag bag(bags() / storage / name);
      std::vector<std::pair<std::string, std::string>> data;
      const auto n = readAll(bag, &data);
      EXPECT_TRUE(bag.damage().empty()) << bag.damage()[0].describe();
      for (const auto& [topic, count] : counts) EXPECT_EQ(n.count(topic) ? n.at(topic) : 0, count) << topic;
      if (name == "talker") {
        int k = 0;
        for (const auto& [topic, bytes] : data)
          if (topic == "/topic") {
            EXPECT_EQ(io::ros2::decodeString(bytes), "Hello, world! " + std::to_string(k++));
          }
      }
    }
    // One bag over five files, in metadata.yaml's order: every message once.
    io::Ros2Bag wbag(bags() / storage / "wbag");
    int64_t total = 0;
    for (const auto& [topic, count] : readAll(wbag)) total += count;
    EXPECT_EQ(total, 6074) << storage;
    // --list's counts: the metadata's, or counted.
    const auto listing = io::listBag(bags() / storage / "wbag" / "metadata.yaml");
    int64_t listed = 0;
    for (const auto& t : listing.topics) listed += t.messages;
    EXPECT_EQ(listed, 6074) << listing.storage;
    EXPECT_EQ(listing.topics.size(), 8u);
  }
  // A single storage file, without its metadata.yaml: told apart by content.
  EXPECT_EQ(io::bagKind(bags() / "mcap/talker/talker.mcap"), io::BagKind::Ros2);
  EXPECT_EQ(io::bagKind(bags() / "sqlite3/talker/talker.db3"), io::BagKind::Ros2);
  for (const fs::path& f : {bags() / "mcap/talker/talker.mcap", bags() / "sqlite3/talker/talker.db3"}) {
    const auto l = io::listBag(f);
    std::map<std::string, int64_t> n;
    for (const auto& t : l.topics) n[t.name] = t.messages;
    EXPECT_EQ(n["/topic"], 10) << f;
    EXPECT_EQ(n["/rosout"], 10) << f;
  }
}

// test_msgs/msg/BasicTypes and Arrays (their definitions are the MCAP files' schema records):
// every CDR primitive and the alignment after arrays.
TEST(Ros2Bag, TheCdrTestBagsBasicTypesAndArraysDecodeToTheirValues) {
  GCSLAM_REQUIRE_DATA(bags());
  for (const std::string storage : {"sqlite3", "mcap"}) {
    SCOPED_TRACE(storage);
    io::Ros2Bag bag(bags() / storage / "cdr_test");
    std::vector<std::pair<std::string, std::string>> data;
    readAll(bag, &data);
    int basic = 0, arrays = 0;
    for (const auto& [topic, bytes] : data) {
      io::cdr::Reader r(bytes.data(), bytes.size());
      auto basicTypes = [&](bool check) {
        EXPECT_FALSE(r.getBool("bool")) << check;
        r.get<uint8_t>("byte"), r.get<uint8_t>("char");
        const float f32 = r.get<float>("float32");
        const double f64 = r.get<double>("float64");
        r.get<int8_t>("int8"), r.get<uint8_t>("uint8"), r.get<int16_t>("int16"), r.get<uint16_t>("uint16");
        const int32_t i32 = r.get<int32_t>("int32");
        r.get<uint32_t>("uint32"), r.get<int64_t>("int64"), r.get<uint64_t>("uint64");
        if (check) {
          EXPECT_EQ(f32, 0.0f);
          EXPECT_EQ(f64, 0.0);
          EXPECT_EQ(i32, 123);  // the one value rosbag2's test sets: lands here only if aligned
        }
      };
      if (topic == "/test_topic") {
        basicTypes(true);
        ++basic;
      } else {
        bool b[3];
        uint8_t u8[3];
        float f32[3];
        double f64[3];
        int8_t i8[3];
        int16_t i16[3];
        uint16_t u16[3];
        int32_t i32[3];
        uint32_t u32[3];
        int64_t i64[3];
        uint64_t u64[3];
        auto all = [&] {
          r.getArray(reinterpret_cast<uint8_t*>(b), 3, "bool[3]");
          r.getArray(u8, 3, "byte[3]"), r.getArray(u8, 3, "char[3]");
          r.getArray(f32, 3, "float32[3]"), r.getArray(f64, 3, "float64[3]");
          r.getArray(i8, 3, "int8[3]"), r.getArray(u8, 3, "uint8[3]");
          r.getArray(i16, 3, "int16[3]"), r.getArray(u16, 3, "uint16[3]");
          r.getArray(i32, 3, "int32[3]"), r.getArray(u32, 3, "uint32[3]");
          r.getArray(i64, 3, "int64[3]"), r.getArray(u64, 3, "uint64[3]");
        };
        all();
        EXPECT_TRUE(b[0] && !b[1] && b[2]);
        for (int k = 0; k < 3; ++k) r.getString("string_values[3]");
        for (int k = 0; k < 3; ++k) basicTypes(false);
        for (int k = 0; k < 3; ++k) r.get<uint8_t>("Constants (an empty struct's one byte)");
        for (int k = 0; k < 3; ++k) {  // Defaults: bool true, byte 50, char 100, float32 1.125, ...
          EXPECT_TRUE(r.getBool("Defaults.bool"));
          EXPECT_EQ(r.get<uint8_t>("Defaults.byte"), 50);
          EXPECT_EQ(r.get<uint8_t>("Defaults.char"), 100);
          EXPECT_EQ(r.get<float>("Defaults.float32"), 1.125f);
          EXPECT_EQ(r.get<double>("Defaults.float64"), 1.125);
          EXPECT_EQ(r.get<int8_t>("Defaults.int8"), -50);
          EXPECT_EQ(r.get<uint8_t>("Defaults.uint8"), 200);
          EXPECT_EQ(r.get<int16_t>("Defaults.int16"), -1000);
          EXPECT_EQ(r.get<uint16_t>("Defaults.uint16"), 2000);
          EXPECT_EQ(r.get<int32_t>("Defaults.int32"), -30000);
          EXPECT_EQ(r.get<uint32_t>("Defaults.uint32"), 60000u);
          EXPECT_EQ(r.get<int64_t>("Defaults.int64"), -40000000);
          EXPECT_EQ(r.get<uint64_t>("Defaults.uint64"), 50000000u);
        }
        all();  // the *_default arrays
        EXPECT_TRUE(!b[0] && b[1] && !b[2]);
        EXPECT_EQ(f32[0], 1.125f);
        EXPECT_EQ(f32[2], -1.125f);
        EXPECT_EQ(f64[0], 3.1415);
        EXPECT_EQ(f64[2], -3.1415);
        EXPECT_EQ(i8[1], 127);
        EXPECT_EQ(i8[2], -128);
        EXPECT_EQ(i16[1], 32767);
        EXPECT_EQ(i16[2], -32768);
        EXPECT_EQ(u16[2], 65535);
        EXPECT_EQ(i32[1], std::numeric_limits<int32_t>::max());
        EXPECT_EQ(i32[2], std::numeric_limits<int32_t>::min());
        EXPECT_EQ(u32[2], std::numeric_limits<uint32_t>::max());
        EXPECT_EQ(i64[1], std::numeric_limits<int64_t>::max());
        EXPECT_EQ(i64[2], std::numeric_limits<int64_t>::min());
        EXPECT_EQ(u64[2], std::numeric_limits<uint64_t>::max());
        EXPECT_EQ(r.getString("string_values_default[0]"), "");
        EXPECT_EQ(r.getString("string_values_default[1]"), "max value");
        EXPECT_EQ(r.getString("string_values_default[2]"), "min value");
        r.get<int32_t>("alignment_check");
        EXPECT_EQ(r.remaining(), 0u) << "every byte of the message read, and no more";
        ++arrays;
      }
    }
    EXPECT_EQ(basic, 3);
    EXPECT_EQ(arrays, 4);
  }
}

TEST(Ros2Bag, SensorMessagesWrittenInEveryLayoutReadBackAsTheSameEvents) {
  const auto events = demoEvents(4.0);
  size_t scans = 0;
  for (const auto& e : events) scans += std::holds_alternative<LidarScan>(e);
  ASSERT_GT(scans, 30u);
  using S = testdata::Ros2BagOptions::Storage;
  struct Case {
    const char* name;
    testdata::Ros2BagOptions o;
  };
  std::vector<Case> cases;
  auto add = [&](const char* name, auto change) {
    testdata::Ros2BagOptions o;
    change(o);
    cases.push_back({name, o});
  };
  add("sqlite3", [](auto& o) { o.storage = S::Sqlite; });
  add("sqlite3_split_message_zstd", [](auto& o) { o.storage = S::Sqlite, o.files = 3, o.compression_mode = "message"; });
  add("sqlite3_file_zstd", [](auto& o) { o.storage = S::Sqlite, o.compression_mode = "file"; });
  add("mcap_zstd", [](auto& o) { o.chunk_compression = "zstd"; });
  add("mcap_lz4_small_chunks", [](auto& o) { o.chunk_compression = "lz4", o.chunk_bytes = 200000; });
  add("mcap_uncompressed_no_summary", [](auto& o) { o.chunk_compression = "", o.summary = false; });
  add("mcap_unchunked", [](auto& o) { o.chunked = false, o.summary = false; });
  add("mcap_split_file_zstd", [](auto& o) { o.files = 2, o.compression_mode = "file"; });
  add("mcap_big_endian", [](auto& o) { o.big_endian = true; });
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path dir = tmp(c.name);
    testdata::writeRos2Bag(dir, events, c.o);
    // The topics chosen by type: the bag has one of each.
    io::Ros2BagSource src(dir, {"/points", "/imu", "/fix", "/odom"});
    const auto back = readSource(src);
    EXPECT_TRUE(src.damage().empty()) << src.damage()[0].describe();
    EXPECT_EQ(src.totalScans(), static_cast<int64_t>(scans));
    ASSERT_EQ(back.size(), events.size());
    for (size_t i = 0; i < events.size(); ++i) {
      ASSERT_EQ(eventUtime(back[i]), eventUtime(events[i])) << i;
      if (const auto* s = std::get_if<LidarScan>(&events[i])) {
        const auto& b = std::get<LidarScan>(back[i]);
        ASSERT_EQ(b.points.size(), s->points.size());
        for (size_t k = 0; k < s->points.size(); k += 97) {
          EXPECT_EQ(b.points[k].x, s->points[k].x);
          EXPECT_EQ(b.points[k].ring, s->points[k].ring);
          EXPECT_EQ(b.points[k].t, s->points[k].t);
        }
      } else if (const auto* m = std::get_if<ImuSample>(&events[i])) {
        EXPECT_EQ(std::get<ImuSample>(back[i]).angular_velocity, m->angular_velocity);
        EXPECT_EQ(std::get<ImuSample>(back[i]).specific_force, m->specific_force);
      }
    }
  }
  // Livox's own message: times in nanoseconds after a time base, the line as the ring.
  const fs::path livox = tmp("livox");
  testdata::Ros2BagOptions o;
  o.livox = true;
  testdata::writeRos2Bag(livox, events, o);
  io::Ros2BagSource src(livox, {"/points", "/imu", "/fix", "/odom"});
  const auto back = readSource(src);
  ASSERT_EQ(back.size(), events.size());
  for (size_t i = 0; i < events.size(); ++i)
    if (const auto* s = std::get_if<LidarScan>(&events[i])) {
      const auto& b = std::get<LidarScan>(back[i]);
      ASSERT_EQ(b.points.size(), s->points.size());
      EXPECT_NEAR(b.points.back().t, s->points.back().t, 2e-6);
      EXPECT_EQ(b.points.back().ring, s->points.back().ring);
    }
}

TEST(Ros2Bag, DamageIsNamedWithTheFileAndWhereAndThePartBeforeItIsKept) {
  const auto events = demoEvents(3.0);
  testdata::Ros2BagOptions o;
  o.chunk_compression = "";
  o.chunk_bytes = 300000;
  const fs::path good = tmp("damage_good");
  testdata::writeRos2Bag(good, events, o);
  const std::string name = good.filename().string() + "_0.mcap";
  const fs::path file = good / name;
  std::string bytes;
  {
    std::ifstream in(file, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  auto variant = [&](const std::string& label, const std::string& content) {
    const fs::path dir = tmp(label);
    fs::create_directories(dir);
    fs::copy_file(good / "metadata.yaml", dir / "metadata.yaml");
    std::ofstream(dir / name, std::ios::binary) << content;
    return dir;
  };
  // A file cut short: read to its last intact chunk, the cut named.
  {
    io::Ros2BagSource src(variant("cut", bytes.substr(0, bytes.size() * 2 / 3)), {"/points", "/imu", "", ""});
    const auto back = readSource(src);
    EXPECT_GT(back.size(), events.size() / 4);
    EXPECT_LT(back.size(), events.size());
    ASSERT_EQ(src.damage().size(), 1u);
    EXPECT_NE(src.damage()[0].describe().find("runs past the end of the file (cut short)"), std::string::npos)
        << src.damage()[0].describe();
  }
  // A chunk whose CRC fails: that chunk stepped over, the others read.
  {
    std::string bad = bytes;
    bad[bytes.size() / 3] ^= 0x5a;
    io::Ros2BagSource src(variant("crc", bad), {"/points", "/imu", "", ""});
    const auto back = readSource(src);
    ASSERT_FALSE(src.damage().empty());
    EXPECT_NE(src.damage()[0].describe().find("CRC-32"), std::string::npos) << src.damage()[0].describe();
    EXPECT_LT(back.size(), events.size());
    EXPECT_GT(back.size(), events.size() / 3);
  }
  // Not an MCAP at all.
  {
    std::string bad = bytes;
    bad[1] = 'X';
    EXPECT_THROW(
        {
          try {
            io::Ros2Bag bag(variant("magic", bad) / name);
          } catch (const std::runtime_error& e) {
            EXPECT_NE(std::string(e.what()).find("byte 0: neither an sqlite3 database nor an MCAP file"), std::string::npos) << e.what();
            throw;
          }
        },
        std::runtime_error);
  }
  // metadata.yaml naming a file that is missing: refused before anything is read.
  {
    const fs::path dir = variant("missing", bytes);
    fs::remove(dir / name);
    try {
      io::Ros2Bag bag(dir);
      ADD_FAILURE() << "a bag without its file opened";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(name + ": missing"), std::string::npos) << e.what();
    }
  }
  // A schema that does not match the type metadata.yaml names.
  {
    const fs::path dir = variant("schema", bytes);
    std::string meta = readFile(dir / "metadata.yaml");
    const auto at = meta.find("type: sensor_msgs/msg/Imu");
    ASSERT_NE(at, std::string::npos);
    meta.replace(at, 25, "type: sensor_msgs/msg/NavSatFix");
    std::ofstream(dir / "metadata.yaml") << meta;
    try {
      io::Ros2Bag bag(dir);
      ADD_FAILURE() << "a schema at odds with the metadata opened";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("topic /imu is sensor_msgs/msg/Imu in the file, but sensor_msgs/msg/NavSatFix in metadata.yaml"),
                std::string::npos)
          << e.what();
    }
  }
  // A topic of another type than asked for.
  try {
    io::Ros2BagSource src(good, {"/imu", "/points", "", ""});
    ADD_FAILURE() << "an IMU topic taken as LiDAR";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("topic /imu is sensor_msgs/msg/Imu, expected sensor_msgs/msg/PointCloud2"),
              std::string::npos)
        << e.what();
  }
}

TEST(Ros2Bag, ASqliteBagCorruptOrLockedIsNamedAndItsGoodRowsKept) {
  const auto events = demoEvents(3.0);
  testdata::Ros2BagOptions o;
  o.storage = testdata::Ros2BagOptions::Storage::Sqlite;
  const fs::path dir = tmp("sqlite_damage");
  testdata::writeRos2Bag(dir, events, o);
  const fs::path db = dir / (dir.filename().string() + "_0.db3");
  // Locked by another process holding an exclusive lock (a recorder mid-transaction).
  {
    int ready[2];
    ASSERT_EQ(::pipe(ready), 0);
    const pid_t child = ::fork();
    if (child == 0) {
      sqlite3* writer = nullptr;
      sqlite3_open(db.c_str(), &writer);
      sqlite3_exec(writer, "BEGIN EXCLUSIVE; UPDATE topics SET name = name;", nullptr, nullptr, nullptr);
      (void)!::write(ready[1], "x", 1);
      ::sleep(5);
      ::_exit(0);
    }
    char c;
    ASSERT_EQ(::read(ready[0], &c, 1), 1);
    try {
      io::Ros2Bag bag(dir);
      ADD_FAILURE() << "a locked bag opened";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("locked by another process"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(db.filename().string()), std::string::npos) << e.what();
    }
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
    ::close(ready[0]), ::close(ready[1]);
  }
  // Pages zeroed past the middle (a disk that lost them): the rows before are read, the damage
  // named with the last good row.
  {
    std::fstream f(db, std::ios::in | std::ios::out | std::ios::binary);
    const auto size = static_cast<std::streamoff>(fs::file_size(db));
    const std::string zeros(static_cast<size_t>(size / 10), '\0');
    f.seekp(size * 6 / 10 / 4096 * 4096);
    f.write(zeros.data(), static_cast<std::streamsize>(zeros.size()));
  }
  try {
    io::Ros2BagSource src(dir, {"/points", "/imu", "", ""});
    size_t n = 0;
    try {
      while (src.next()) ++n;
    } catch (const io::DamagedInput& d) {
      ADD_FAILURE() << d.what();
    }
    EXPECT_GT(n, 0u);
    EXPECT_LT(n, events.size());
    ASSERT_FALSE(src.damage().empty());
    EXPECT_NE(src.damage()[0].describe().find(db.filename().string()), std::string::npos) << src.damage()[0].describe();
    EXPECT_NE(src.damage()[0].describe().find("row"), std::string::npos) << src.damage()[0].describe();
  } catch (const std::runtime_error& e) {
    ADD_FAILURE() << "refused at once: " << e.what();
  }
}

TEST(Ros2Cdr, ForgedLengthsAndBadLayoutsAreRefusedBeforeAnyAllocation) {
  const auto events = demoEvents(1.0);
  std::string cloud;
  for (const auto& e : events)
    if (std::holds_alternative<LidarScan>(e)) {
      cloud = testdata::encodeRos2(e);
      break;
    }
  ASSERT_FALSE(cloud.empty());
  io::CloudCounts counts;
  EXPECT_NO_THROW(io::ros2::decodePointCloud2(cloud, Eigen::Isometry3d::Identity(), &counts));
  // The fields' count (after the 4-byte header, the stamp, the frame id "lidar", height, width)
  // forged to 2^31.
  const size_t fields_at = 4 + 8 + 4 + 8 + 8;  // header, stamp, frame_id length + "lidar\0" padded to 8, height, width
  std::string forged = cloud;
  const uint32_t huge = 1u << 31;
  std::memcpy(forged.data() + fields_at, &huge, 4);
  try {
    io::ros2::decodePointCloud2(forged, Eigen::Isometry3d::Identity(), &counts);
    ADD_FAILURE() << "a count of 2^31 decoded";
  } catch (const io::cdr::Error& e) {
    EXPECT_NE(std::string(e.what()).find("fields: a count of 2147483648"), std::string::npos) << e.what();
  }
  // point_step smaller than its fields: the field that does not fit is named.
  // Rebuild the message with point_step 12 (x y z only fit; intensity at 12 does not).
  io::cdr::Writer w;
  w.put(int32_t{1}), w.put(uint32_t{0}), w.putString("lidar");
  w.put(uint32_t{1}), w.put(uint32_t{1});
  w.putCount(4);
  for (const auto& [name, off] : std::vector<std::pair<const char*, uint32_t>>{{"x", 0}, {"y", 4}, {"z", 8}, {"intensity", 12}}) {
    w.putString(name), w.put(off), w.put(uint8_t{7}), w.put(uint32_t{1});
  }
  w.put(uint8_t{0}), w.put(uint32_t{12}), w.put(uint32_t{12});
  w.putCount(12), w.putBytes(std::string(12, '\1'));
  w.put(uint8_t{1});
  try {
    io::ros2::decodePointCloud2(w.bytes(), Eigen::Isometry3d::Identity(), &counts);
    ADD_FAILURE() << "a field past point_step decoded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("field intensity (float32 at offset 12) does not fit in point_step 12"),
              std::string::npos)
        << e.what();
  }
  // width x height x point_step past 2^64: refused, not wrapped into a small size.
  {
    io::cdr::Writer big;
    big.put(int32_t{1}), big.put(uint32_t{0}), big.putString("lidar");
    big.put(uint32_t{0xFFFFFFFF}), big.put(uint32_t{0xFFFFFFFF});
    big.putCount(3);
    for (const auto& [name, off] : std::vector<std::pair<const char*, uint32_t>>{{"x", 0}, {"y", 4}, {"z", 8}}) {
      big.putString(name), big.put(off), big.put(uint8_t{7}), big.put(uint32_t{1});
    }
    big.put(uint8_t{0}), big.put(uint32_t{0x80000001}), big.put(uint32_t{0});
    big.putCount(16), big.putBytes(std::string(16, '\1'));
    big.put(uint8_t{1});
    try {
      io::ros2::decodePointCloud2(big.bytes(), Eigen::Isometry3d::Identity(), &counts);
      ADD_FAILURE() << "a cloud of 2^64 points decoded";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("smaller than width*height*point_step"), std::string::npos) << e.what();
    }
  }
  // XCDR2 and a message cut short.
  EXPECT_THROW(io::ros2::decodeImu(std::string("\0\x07\0\0", 4)), io::cdr::Error);
  std::string imu;
  for (const auto& e : events)
    if (std::holds_alternative<ImuSample>(e) && imu.empty()) imu = testdata::encodeRos2(e);
  EXPECT_NO_THROW(io::ros2::decodeImu(imu));
  EXPECT_THROW(io::ros2::decodeImu(imu.substr(0, imu.size() - 3)), io::cdr::Error);
}
