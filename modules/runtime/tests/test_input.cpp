#include <gtest/gtest.h>

#include <cmath>
#include <deque>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "gcslam/common/config.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/imu_t.hpp"
#include "gcslam/drivers/drivers_config.hpp"
#include "gcslam/runtime/input.hpp"
#include "gcslam/runtime/modules.hpp"
#include "gcslam/runtime/player.hpp"
#include "gcslam/status2_t.hpp"

using namespace gcslam;

namespace {
class FakeSource : public io::EventSource {
 public:
  explicit FakeSource(std::deque<SensorEvent> e) : events_(std::move(e)) {}
  std::optional<SensorEvent> next() override {
    if (events_.empty()) return std::nullopt;
    auto e = events_.front();
    events_.pop_front();
    return e;
  }
  double progress() const override { return -1; }
  std::string describe() const override { return "fake"; }

 private:
  std::deque<SensorEvent> events_;
};

ImuSample imuAt(int64_t t) {
  ImuSample s;
  s.utime = t;
  s.specific_force << 0, 0, 9.81;
  return s;
}
}  // namespace

TEST(EventInput, RejectsBadSamplesAndTimestampRewinds) {
  std::deque<SensorEvent> ev;
  ev.push_back(imuAt(1000));
  ImuSample bad = imuAt(2000);
  bad.specific_force.x() = NAN;
  ev.push_back(bad);
  ev.push_back(imuAt(3000));
  ev.push_back(imuAt(2500));  // rewind
  ev.push_back(imuAt(3000));  // duplicate of the last accepted
  ev.push_back(imuAt(4000));
  LidarScan scan;
  scan.utime = 3500;
  scan.points = {{1, 2, 3, 0, 0, 0}, {NAN, 0, 0, 0, 0, 0}};
  ev.push_back(scan);
  LidarScan empty;
  empty.utime = 3600;
  empty.points = {{NAN, 0, 0, 0, 0, 0}};
  ev.push_back(empty);

  runtime::EventInput in(std::make_unique<FakeSource>(ev), gcslam::lcm::Channels{}, 1000000);
  std::vector<runtime::Encoded> out;
  while (auto m = in.next()) out.push_back(*m);
  ASSERT_EQ(out.size(), 4u);  // imu 1000, 3000, 4000 and the scan
  EXPECT_EQ(out[0].channel, "GCSLAM_IMU");
  EXPECT_EQ(out[3].channel, "GCSLAM_LIDAR");
  EXPECT_TRUE(out[3].is_scan);
  gcslam::imu_t decoded;
  ASSERT_GT(decoded.decode(out[2].bytes.data(), 0, static_cast<int>(out[2].bytes.size())), 0);
  EXPECT_EQ(decoded.utime, 4000);
  const auto rej = in.rejected();
  EXPECT_EQ(rej.at("imu: non-finite specific force"), 1);
  EXPECT_EQ(rej.at("imu: timestamp rewind"), 1);
  EXPECT_EQ(rej.at("imu: timestamp duplicate"), 1);
  EXPECT_EQ(rej.at("lidar_non_finite_points"), 2);
  EXPECT_EQ(rej.at("lidar: scan without finite points"), 1);
  EXPECT_EQ(in.counts().at("imu"), 3);
  EXPECT_EQ(in.timing().at("imu").at("rewinds"), 1);
}

namespace {
std::vector<int64_t> imuTimes(runtime::InputStream& in) {
  std::vector<int64_t> t;
  while (auto m = in.next()) {
    gcslam::imu_t d;
    EXPECT_GT(d.decode(m->bytes.data(), 0, static_cast<int>(m->bytes.size())), 0);
    t.push_back(d.utime);
  }
  return t;
}
constexpr int64_t kT0 = 1'700'000'000'000'000;  // [us]
constexpr int64_t kGap = 1'000'000;             // [us] the gap tolerance
}  // namespace

TEST(EventInput, OneBitFlippedTimestampCostsOneRecord) {
  // Defect: one flipped bit in a rawlog stamp made the next 39 good scans "rewinds".
  std::deque<SensorEvent> ev;
  for (int i = 0; i < 50; ++i) ev.push_back(imuAt(kT0 + 5000LL * i));
  std::get<ImuSample>(ev[20]).utime ^= int64_t{1} << 40;  // 12.7 days later
  runtime::EventInput in(std::make_unique<FakeSource>(ev), gcslam::lcm::Channels{}, kGap);
  const auto t = imuTimes(in);
  EXPECT_EQ(t.size(), 49u);
  EXPECT_EQ(in.rejected().at("imu: timestamp outlier"), 1);
  EXPECT_EQ(in.timing().at("imu").at("outliers"), 1);
  EXPECT_EQ(in.rejected().count("imu: timestamp rewind"), 0u);
}

TEST(EventInput, AJumpTheNextRecordConfirmsIsAGapNotAnOutlier) {
  std::deque<SensorEvent> ev;
  for (int i = 0; i < 10; ++i) ev.push_back(imuAt(kT0 + 5000LL * i));
  for (int i = 0; i < 10; ++i) ev.push_back(imuAt(kT0 + 60'000'000 + 5000LL * i));  // a minute later
  runtime::EventInput in(std::make_unique<FakeSource>(ev), gcslam::lcm::Channels{}, kGap);
  EXPECT_EQ(imuTimes(in).size(), 20u);
  EXPECT_TRUE(in.rejected().empty());
  EXPECT_EQ(in.timing().at("imu").at("gaps"), 1);
}

TEST(EventInput, ABadFirstOrLastStampIsAnOutlierToo) {
  std::deque<SensorEvent> ev;
  ev.push_back(imuAt(kT0 - 3'000'000'000));  // an hour early
  for (int i = 0; i < 10; ++i) ev.push_back(imuAt(kT0 + 5000LL * i));
  ev.push_back(imuAt(kT0 + 3'000'000'000));
  runtime::EventInput in(std::make_unique<FakeSource>(ev), gcslam::lcm::Channels{}, kGap);
  const auto t = imuTimes(in);
  ASSERT_EQ(t.size(), 10u);
  EXPECT_EQ(t.front(), kT0);
  EXPECT_EQ(in.rejected().at("imu: timestamp outlier"), 2);
}

TEST(EventInput, AbsurdTimestampsAreDroppedBeforeTheyBecomePoses) {
  // Defect: scans stamped at 0, INT64_MAX or 29,000 years ahead became poses.
  std::deque<SensorEvent> ev;
  for (int i = 0; i < 5; ++i) ev.push_back(imuAt(kT0 + 5000LL * i));
  LidarScan s;
  s.points = {{1, 2, 3, 0, 0, 0}};
  for (int64_t t : {int64_t{0}, INT64_MAX, kT0 + int64_t{29000} * 31'557'600'000'000}) {
    s.utime = t;
    ev.push_back(s);
  }
  for (int i = 5; i < 10; ++i) ev.push_back(imuAt(kT0 + 5000LL * i));
  runtime::EventInput in(std::make_unique<FakeSource>(ev), gcslam::lcm::Channels{}, kGap);
  int scans = 0, imu = 0;
  while (auto m = in.next()) (m->is_scan ? scans : imu)++;
  EXPECT_EQ(scans, 0);
  EXPECT_EQ(imu, 10);
  int64_t rejected = 0;
  for (const auto& [reason, n] : in.rejected()) rejected += reason.rfind("lidar: timestamp", 0) == 0 ? n : 0;
  EXPECT_EQ(rejected, 3);
}

namespace {
/// Events, then damage the reader cannot step over.
class DamagedSource : public FakeSource {
 public:
  using FakeSource::FakeSource;
  std::optional<SensorEvent> next() override {
    auto e = FakeSource::next();
    if (!e) throw io::DamagedInput({"fake.rawlog", "record 7", "truncated"});
    return e;
  }
};
}  // namespace

TEST(EventInput, DamageEndsTheInputAndKeepsWhatCameBefore) {
  std::deque<SensorEvent> ev;
  for (int i = 0; i < 6; ++i) ev.push_back(imuAt(kT0 + 5000LL * i));
  runtime::EventInput in(std::make_unique<DamagedSource>(ev), gcslam::lcm::Channels{}, kGap);
  EXPECT_EQ(imuTimes(in).size(), 6u);
  ASSERT_EQ(in.damage().size(), 1u);
  EXPECT_EQ(in.damage()[0].describe(), "fake.rawlog, record 7: truncated");
}

TEST(Modules, TheRegistryHoldsEveryModuleOfThisBuildInPipelineOrder) {
  // gcslam run's registry (factories) and the config sections every process accepts (from
  // CMake) name the same modules, in the same order.
  std::vector<std::string> registered;
  for (const auto& m : runtime::availableModules()) registered.push_back(m.name);
  EXPECT_EQ(registered, gcslam::lcm::stackModules());
  EXPECT_FALSE(registered.empty());
  EXPECT_THROW(runtime::findModule("nosuchmodule"), config::ConfigError);
}

TEST(Player, ReportsWhatValidationDroppedOnTheStatusChannel) {
  // An LCM log with one IMU sample of a non-finite force among good ones, played over memq://:
  // the good ones are published, and the player's status counts the drop by reason.
  const auto log = std::filesystem::temp_directory_path() / ("gcslam_player_status_" + std::to_string(::getpid()) + ".lcmlog");
  {
    ::lcm::LogFile f(log.string(), "w");
    for (int k = 0; k < 10; ++k) {
      ImuSample s = imuAt(kT0 + 5000LL * k);
      if (k == 4) s.specific_force.x() = NAN;
      auto m = gcslam::lcm::toLcm(s);
      std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
      m.encode(b.data(), 0, static_cast<int>(b.size()));
      ::lcm::LogEvent e;
      e.eventnum = k;
      e.timestamp = s.utime;
      e.channel = "GCSLAM_IMU";
      e.datalen = static_cast<int32_t>(b.size());
      e.data = b.data();
      ASSERT_EQ(f.writeEvent(&e), 0);
    }
  }
  ::lcm::LCM lcm("memq://");
  int imu = 0;
  std::optional<gcslam::status2_t> status;
  struct Sink {
    int* imu;
    std::optional<gcslam::status2_t>* status;
    void onImu(const ::lcm::ReceiveBuffer*, const std::string&) { ++*imu; }
    void onStatus(const ::lcm::ReceiveBuffer*, const std::string&, const gcslam::status2_t* m) {
      if (m->module == "player") *status = *m;
    }
  } sink{&imu, &status};
  lcm.subscribe("GCSLAM_IMU", &Sink::onImu, &sink);
  lcm.subscribe("GCSLAM_STATUS", &Sink::onStatus, &sink);
  runtime::PlayerOptions o;
  o.input = log.string();
  o.speed = 0;
  o.progress = false;
  o.after_publish = [&] { while (lcm.handleTimeout(0) > 0) {} };
  const auto s = runtime::play(lcm, o, gcslam::lcm::loadStackConfig({}, {}));
  while (lcm.handleTimeout(0) > 0) {
  }
  EXPECT_EQ(s.messages, 9);
  EXPECT_EQ(imu, 9);
  ASSERT_TRUE(status);
  std::map<std::string, double> values;
  for (int i = 0; i < status->num_values; ++i) values[status->names[i]] = status->values[i];
  EXPECT_EQ(values["input_rejected"], 1);
  EXPECT_EQ(values["rejected imu: non-finite specific force"], 1);
  std::filesystem::remove(log);
}

namespace {
/// The README table row documenting `key` (a key table's first cell lists keys separated by
/// commas; later ones share the first one's prefix, as in "features.sectors, edges_per_sector").
std::string readmeRow(const std::filesystem::path& readme, const std::string& key) {
  std::ifstream in(readme);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("| ", 0) != 0) continue;
    const size_t end = line.find(" |", 2);
    if (end == std::string::npos) continue;
    std::string first = line.substr(2, end - 2);
    first.erase(std::remove(first.begin(), first.end(), '`'), first.end());
    std::stringstream ss(first);
    std::string prefix;
    for (std::string k; std::getline(ss, k, ',');) {
      k.erase(0, k.find_first_not_of(' '));
      if (prefix.empty()) prefix = k.substr(0, k.rfind('.') == std::string::npos ? 0 : k.rfind('.') + 1);
      else if (k.find('.') == std::string::npos) k = prefix + k;
      if (k == key) return line;
    }
  }
  return {};
}
}  // namespace

TEST(Config, EveryDeclaredRangeIsInTheReadmeKeyTables) {
  // The ranges are written once, where each parameter is read; the READMEs must say the same.
  const auto stack = gcslam::lcm::loadStackConfig({}, {});
  ::lcm::LCM lcm("memq://");
  for (const auto& m : runtime::availableModules()) m.create(lcm, stack, gcslam::lcm::NodeOptions{});
  drivers::DriversParams::fromYaml(stack.config.section("drivers"));
  const auto ranges = config::declaredRanges();
  ASSERT_GT(ranges.size(), 40u);
  const std::filesystem::path src = GCSLAM_SOURCE_DIR;
  for (const auto& [key, range] : ranges) {
    const std::string section = key.substr(0, key.find('.'));
    const bool stack_section = section == "runtime" || section == "channels";
    const auto readme = stack_section ? src / "modules/runtime/README.md" : src / "modules" / section / "README.md";
    const std::string row = readmeRow(readme, stack_section ? key : key.substr(section.size() + 1));
    ASSERT_FALSE(row.empty()) << key << " has no row in " << readme;
    EXPECT_NE(row.find(range), std::string::npos) << key << ": the code says " << range << ", " << readme << " says\n" << row;
  }
}
