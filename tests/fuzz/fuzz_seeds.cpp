// Writes the seed corpus of every fuzz harness into OUT/<harness>/: small valid inputs made
// here (our own messages, logs, rawlog, bag, configs) and, when the real data folder is given,
// pieces of the real recordings (a KITTI scan cut to 300 points, OXTS records, calibration,
// timestamps, ground-truth poses, an MRPT sample rawlog). Usage: gcslam-fuzz-seeds OUT [DATA_DIR]
#include <lcm/lcm-cpp.hpp>
#include <rosbag/bag.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/NavSatFix.h>
#include <sensor_msgs/PointCloud2.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "fixture_messages.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/drivers/imu_csv.hpp"
#include "gcslam/drivers/nmea.hpp"
#include "gcslam/io/rawlog.hpp"
#include "gcslam/common/checkpoint.hpp"
#include "gcslam/runtime/run_cut.hpp"
#include "gcslam/gravity/gravity.hpp"
#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/odometry/odometry.hpp"
#include "gcslam/scancontext/detector.hpp"
#include "ros2_bag_writer.hpp"

namespace fs = std::filesystem;
using namespace gcslam;

namespace {

void write(const fs::path& p, const void* data, size_t n) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary).write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
}
void write(const fs::path& p, const std::string& s) { write(p, s.data(), s.size()); }

std::vector<SensorEvent> smallEvents() {
  std::vector<SensorEvent> v;
  const int64_t t0 = 1'700'000'000'000'000;
  for (int k = 0; k < 3; ++k) {
    ImuSample imu;
    imu.utime = t0 + 5000 * k;
    imu.angular_velocity << 0.01, -0.02, 0.1;
    imu.specific_force << 0.1, 0, 9.81;
    v.push_back(imu);
  }
  LidarScan s;
  s.utime = t0 + 20000;
  s.sweep_duration = 0.1f;
  s.num_rings = 16;
  for (int i = 0; i < 40; ++i)
    s.points.push_back({5.0f + 0.1f * i, -2.0f, 0.5f, 10.0f, static_cast<int16_t>(i % 16), 0.0025f * i});
  v.push_back(s);
  GpsFix g;
  g.utime = t0 + 30000;
  g.latitude_deg = 48.1;
  g.longitude_deg = 11.5;
  g.altitude_m = 520;
  g.fix_type = FixType::Fixed;
  g.cov_enu = Eigen::Vector3d(0.01, 0.01, 0.04).asDiagonal();
  v.push_back(g);
  WheelOdom w;
  w.utime = t0 + 40000;
  w.linear_velocity << 1, 0, 0;
  v.push_back(w);
  return v;
}

template <class Msg>
std::vector<uint8_t> encode(const Msg& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

void lcmSeeds(const fs::path& out) {
  // lcm_decode: selector byte + message, for every type (the fixture messages, in the order of
  // fuzz_lcm_decode.cpp's switch).
  const std::vector<std::string> order = {"lidar_scan_t", "imu_t",   "wheel_odom_t", "gps_fix_t", "odometry_t",
                                          "keyframe_t",   "gravity_t", "loop_t",      "path_t",    "pose_t",
                                          "octomap_t",    "status_t",  "status2_t",  "map_match_t"};
  std::vector<fixture::Message> all;
  for (int r = 1; r <= fixture::kLatestRelease; ++r) {
    auto m = fixture::messagesAddedIn(r);
    all.insert(all.end(), m.begin(), m.end());
  }
  for (const auto& m : all) {
    const auto it = std::find(order.begin(), order.end(), m.type);
    if (it == order.end()) continue;
    std::vector<uint8_t> b{static_cast<uint8_t>(it - order.begin())};
    b.insert(b.end(), m.bytes.begin(), m.bytes.end());
    write(out / "lcm_decode" / m.type, b.data(), b.size());
  }
  // lcm_log: a small log of our sensor messages.
  const fs::path log = out / "lcm_log" / "sensors.lcmlog";
  fs::create_directories(log.parent_path());
  ::lcm::LogFile f(log.string(), "w");
  int64_t n = 0;
  for (const auto& e : smallEvents()) {
    std::vector<uint8_t> b;
    std::string ch;
    if (auto* s = std::get_if<LidarScan>(&e)) b = encode(gcslam::lcm::toLcm(*s)), ch = "GCSLAM_LIDAR";
    else if (auto* i = std::get_if<ImuSample>(&e)) b = encode(gcslam::lcm::toLcm(*i)), ch = "GCSLAM_IMU";
    else if (auto* g = std::get_if<GpsFix>(&e)) b = encode(gcslam::lcm::toLcm(*g)), ch = "GCSLAM_GPS";
    else b = encode(gcslam::lcm::toLcm(std::get<WheelOdom>(e))), ch = "GCSLAM_WHEEL";
    ::lcm::LogEvent ev;
    ev.eventnum = n++;
    ev.timestamp = eventUtime(e);
    ev.channel = ch;
    ev.datalen = static_cast<int32_t>(b.size());
    ev.data = b.data();
    f.writeEvent(&ev);
  }
}

void rawlogSeeds(const fs::path& out) {
  fs::create_directories(out / "rawlog");
  for (int level : {0, 1}) {
    io::RawlogWriter w(out / "rawlog" / ("small_gz" + std::to_string(level) + ".rawlog"), level);
    for (const auto& e : smallEvents()) w.write(e);
    w.close();
  }
}

void bagSeeds(const fs::path& out) {
  fs::create_directories(out / "rosbag");
  rosbag::Bag bag((out / "rosbag" / "small.bag").string(), rosbag::bagmode::Write);
  for (int k = 0; k < 2; ++k) {
    const ros::Time t(1.7e9 + 0.1 * k);
    sensor_msgs::Imu imu;
    imu.header.stamp = t;
    imu.orientation.w = 1;
    imu.linear_acceleration.z = 9.81;
    bag.write("/imu", t, imu);
    sensor_msgs::PointCloud2 pc;
    pc.header.stamp = t;
    pc.height = 1;
    pc.width = 8;
    const char* names[] = {"x", "y", "z", "intensity"};
    for (uint32_t i = 0; i < 4; ++i) {
      sensor_msgs::PointField fld;
      fld.name = names[i];
      fld.offset = 4 * i;
      fld.datatype = sensor_msgs::PointField::FLOAT32;
      fld.count = 1;
      pc.fields.push_back(fld);
    }
    pc.point_step = 16;
    pc.row_step = 16 * pc.width;
    pc.data.resize(pc.row_step);
    for (uint32_t i = 0; i < pc.width; ++i) {
      const float p[4] = {5.0f + i, 1.0f, 0.2f, 7.0f};
      std::memcpy(pc.data.data() + 16 * i, p, 16);
    }
    bag.write("/points", t, pc);
    sensor_msgs::NavSatFix fix;
    fix.header.stamp = t;
    fix.latitude = 48.1;
    fix.longitude = 11.5;
    fix.position_covariance_type = sensor_msgs::NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN;
    fix.position_covariance[0] = fix.position_covariance[4] = fix.position_covariance[8] = 0.01;
    bag.write("/fix", t, fix);
  }
}

void copyHead(const fs::path& from, const fs::path& to, size_t bytes, const std::string& prefix = "") {
  if (!fs::exists(from)) return;
  std::string s = readFile(from);
  if (s.size() > bytes) s.resize(bytes);
  write(to, prefix + s);
}

/// ROS 2: a small bag of each storage written from hand-made sensor events (MCAP with zstd,
/// lz4 and no compression; sqlite3), and each sensor message's CDR for the decoders.
void ros2Seeds(const fs::path& out) {
  std::vector<SensorEvent> events;
  for (int k = 0; k < 4; ++k) {
    ImuSample imu;
    imu.utime = 1'700'000'000'000'000 + k * 10'000;
    imu.specific_force = {0, 0, 9.81};
    events.push_back(imu);
  }
  LidarScan scan;
  scan.utime = 1'700'000'000'005'000;
  for (int i = 0; i < 40; ++i) scan.points.push_back({5.0f + i, 1.0f, 0.5f, 10.0f, static_cast<int16_t>(i % 16), 0.0025f * i});
  events.push_back(scan);
  GpsFix fix;
  fix.utime = 1'700'000'000'006'000;
  fix.fix_type = FixType::Fixed;
  events.push_back(fix);
  WheelOdom odom;
  odom.utime = 1'700'000'000'007'000;
  events.push_back(odom);
  const fs::path tmp = fs::temp_directory_path() / ("gcslam_fuzz_seed_bag_" + std::to_string(::getpid()));
  int n = 0;
  for (const std::string c : {"zstd", "lz4", ""}) {
    testdata::Ros2BagOptions o;
    o.chunk_compression = c;
    o.summary = c != "";
    testdata::writeRos2Bag(tmp, events, o);
    copyHead(tmp / (tmp.filename().string() + "_0.mcap"), out / "mcap" / ("own_" + std::to_string(n++) + ".mcap"), 1 << 16);
  }
  testdata::Ros2BagOptions o;
  o.storage = testdata::Ros2BagOptions::Storage::Sqlite;
  testdata::writeRos2Bag(tmp, events, o);
  copyHead(tmp / (tmp.filename().string() + "_0.db3"), out / "ros2_sqlite" / "own.db3", 1 << 16);
  fs::remove_all(tmp);
  const int kind[] = {2, 2, 2, 2, 0, 3, 4};
  for (size_t i = 0; i < events.size(); ++i)
    write(out / "cdr" / ("own_" + std::to_string(i)), std::string(1, static_cast<char>(kind[i])) + testdata::encodeRos2(events[i]));
  write(out / "cdr" / "own_livox", std::string(1, '\1') + testdata::encodeRos2(events[4], false, true));
  write(out / "cdr" / "own_big_endian_cloud", std::string(1, '\0') + testdata::encodeRos2(events[4], true));
}

void textSeeds(const fs::path& out) {
  // kitti: selector byte 0 scan, 1 OXTS, 2 calibration, 3 timestamps (fuzz_kitti.cpp).
  std::string scan(1, '\0');
  for (int i = 0; i < 50; ++i) {
    const float p[4] = {10.0f * std::cos(0.1f * i), 10.0f * std::sin(0.1f * i), -1.5f + 0.01f * i, 0.3f};
    scan.append(reinterpret_cast<const char*>(p), 16);
  }
  write(out / "kitti" / "scan", scan);
  std::string oxts(1, '\1');
  oxts += "49.0 8.4 112.0 0.01 0.02 1.5";
  for (int i = 6; i < 30; ++i) oxts += " " + std::to_string(i % 7 == 0 ? 4 : 0.1 * i);
  write(out / "kitti" / "oxts", oxts + "\n");
  write(out / "kitti" / "calib", std::string(1, '\2') + "calib_time: x\nR: 1 0 0 0 1 0 0 0 1\nT: 0.8 -0.3 0.8\n");
  write(out / "kitti" / "timestamps",
        std::string(1, '\3') + "2011-09-26 13:02:25.964389445\n2011-09-26 13:02:26.068358167\n");
  // trajectory: TUM and KITTI.
  write(out / "trajectory" / "tum.txt", "# t x y z qx qy qz qw\n1.0 0 0 0 0 0 0 1\n1.1 0.5 0 0 0 0 0.0499792 0.9987503\n");
  write(out / "trajectory" / "kitti.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0.5 0 1 0 0 0 0 1 1.2\n");
  // driver_lines: NMEA from the writer (with a heading), IMU lines with and without attitude.
  GpsFix f;
  f.utime = 1700000000250000;
  f.latitude_deg = 36.7;
  f.longitude_deg = -4.47;
  f.altitude_m = 48.5;
  f.fix_type = FixType::Fixed;
  f.num_satellites = 14;
  f.cov_enu = Eigen::Vector3d(4e-4, 4e-4, 1.6e-3).asDiagonal();
  f.heading_enu_rad = 1.2;
  std::string nmea;
  for (const auto& line : drivers::nmeaSentences(f)) nmea += line;
  write(out / "driver_lines" / "nmea.txt", nmea);
  ImuSample m;
  m.utime = 1700000000005000;
  m.angular_velocity = Eigen::Vector3d(0.001, -0.002, 0.01);
  m.specific_force = Eigen::Vector3d(0.1, 0.0, 9.81);
  std::string imu = "# utime_us,gx,gy,gz,ax,ay,az\n" + drivers::imuLine(m);
  m.q_world_body = Eigen::Quaterniond(0.9998, 0.01, 0.01, 0.0099).normalized();
  imu += drivers::imuLine(m) + "0,0,0,0,0,0,9.8\n";
  write(out / "driver_lines" / "imu.txt", imu);
}

/// checkpoint: selector byte 0 snapshot, 1 journal, 2 keyframe file, 3 odometry state, 4 gravity
/// state, 5 Scan Context places, 6 gcslam run's cut (fuzz_checkpoint.cpp); the identity is the harness's.
void checkpointSeeds(const fs::path& out) {
  const checkpoint::Identity id{"fuzz", std::string(32, 'a'), 7};
  ByteWriter odo_state;
  odometry::Odometry(odometry::Params{}).save(odo_state);
  write(out / "checkpoint" / "snapshot", std::string(1, '\0') + checkpoint::encodeSnapshot(id, 1, odo_state.bytes()));
  const fs::path jpath = out / "checkpoint" / "journal.tmp";
  {
    checkpoint::JournalWriter j(jpath, id);
    j.append(0, "first record");
    j.append(128, std::string(40, 'x'));
    j.flush();
  }
  write(out / "checkpoint" / "journal", std::string(1, '\1') + readFile(jpath));
  fs::remove(jpath);
  mapping::StoredKeyframe kf;
  kf.id = 0;
  kf.utime = 1700000000000000;
  for (int i = 0; i < 20; ++i) kf.points.push_back({float(i), 1.0f, 0.5f, 3.0f});
  write(out / "checkpoint" / "keyframe", std::string(1, '\2') + mapping::KeyframeStore::encode(kf));
  write(out / "checkpoint" / "odometry_state", std::string(1, '\3') + odo_state.bytes());
  ByteWriter grav;
  gravity::Extractor(gravity::Params{}).save(grav, gravity::Extractor::ImuBuffer::Keep);
  write(out / "checkpoint" / "gravity_state", std::string(1, '\4') + grav.bytes());
  scancontext::Detector det{scancontext::Params{}};
  Keyframe k;
  k.id = 0;
  k.utime = 1700000000000000;
  for (int i = 0; i < 200; ++i) k.cloud.emplace_back(10.0f * std::cos(0.03f * i), 10.0f * std::sin(0.03f * i), 0.2f);
  det.addKeyframe(k);
  ByteWriter place;
  det.writePlace(place, 0);
  write(out / "checkpoint" / "place", std::string(1, '\5') + place.bytes());
  runtime::RunCut cut;
  cut.input = "sim:demo";
  cut.modules = {"odometry", "graph"};
  cut.messages_in = 120;
  cut.scans = 5;
  cut.next_known = true;
  cut.next_utime = 1700000000500000;
  cut.next_channel = "GCSLAM_LIDAR";
  cut.timing_csv = "scan,utime,input_ms,odometry_ms,graph_ms,total_ms\n0,1700000000000000,1.0,2.0,0.5,3.5\n";
  cut.parts = {gcslam::lcm::CutPart{1, odo_state.bytes(), 0, std::string(45, '\0')}, gcslam::lcm::CutPart{0, std::string(12, '\0'), 63, {}}};
  cut.resumes = {runtime::RunResume{60, 2}};
  write(out / "checkpoint" / "run_cut", std::string(1, '\6') + runtime::encodeRunCut(cut));
}

void realDataSeeds(const fs::path& out, const fs::path& data) {
  const fs::path date = data / "kitti_raw_0013/raw_data/2011_09_26";
  const fs::path drive = date / "2011_09_26_drive_0013_sync";
  copyHead(drive / "velodyne_points/data/0000000000.bin", out / "kitti/real_scan", 300 * 16, std::string(1, '\0'));
  copyHead(drive / "oxts/data/0000000000.txt", out / "kitti/real_oxts", 4096, std::string(1, '\1'));
  copyHead(date / "calib_imu_to_velo.txt", out / "kitti/real_calib", 4096, std::string(1, '\2'));
  copyHead(drive / "velodyne_points/timestamps_start.txt", out / "kitti/real_timestamps", 300, std::string(1, '\3'));
  copyHead(data / "kitti_odom_eval/dataset/kitti_odom/gt_poses/07.txt", out / "trajectory/real_kitti07.txt", 2000);
  copyHead(data / "mrpt_common_samples/test_rtk_path.rawlog", out / "rawlog/real_rtk_path.rawlog", 1 << 20);
  // rosbag2's own bags (the small ones: the fuzzers' inputs are at most 64 kB).
  for (const std::string b : {"talker/talker", "cdr_test/cdr_test_0", "wbag/wbag_0"}) {
    copyHead(data / "ros2_bags/mcap" / (b + ".mcap"), out / "mcap" / ("real_" + fs::path(b).filename().string() + ".mcap"), 1 << 16);
    const fs::path db = data / "ros2_bags/sqlite3" / (b + ".db3");
    if (fs::exists(db) && fs::file_size(db) <= (1 << 16))
      copyHead(db, out / "ros2_sqlite" / ("real_" + fs::path(b).filename().string() + ".db3"), 1 << 16);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: gcslam-fuzz-seeds OUT [DATA_DIR]\n");
    return 2;
  }
  const fs::path out = argv[1];
  lcmSeeds(out);
  rawlogSeeds(out);
  bagSeeds(out);
  ros2Seeds(out);
  textSeeds(out);
  checkpointSeeds(out);
  // config: our configs are the seeds (copied so that the corpus folder is self-contained).
  for (const auto& e : fs::directory_iterator(fs::path(GCSLAM_SOURCE_DIR) / "configs"))
    if (e.path().extension() == ".yaml") copyHead(e.path(), out / "config" / e.path().filename(), 1 << 20);
  // The real data: GCSLAM_DATA_DIR, else the folder given.
  const char* env = std::getenv("GCSLAM_DATA_DIR");
  const fs::path data = env && *env ? fs::path(env) : argc > 2 ? fs::path(argv[2]) : fs::path();
  if (!data.empty() && fs::is_directory(data)) realDataSeeds(out, data);
  else std::printf("no real data folder: seeds from our own inputs only\n");
  std::printf("seeds written to %s\n", out.c_str());
  return 0;
}
