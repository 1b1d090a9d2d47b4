// Our bounded LCM log reader against logs written by liblcm's own writer, intact and damaged.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include "gcslam/common/alloc_guard.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/lcm_log.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

namespace {

struct TestLog {
  fs::path path;
  std::vector<uint64_t> offsets;  ///< each event's byte offset
  std::string bytes;
};

/// `n` events on two channels, data of 1..300 bytes, written by ::lcm::LogFile.
TestLog writeLog(const std::string& name, int n) {
  TestLog t;
  t.path = fs::temp_directory_path() / ("gcslam_lcm_log_" + name + "_" + std::to_string(::getpid()) + ".lcmlog");
  {
    ::lcm::LogFile log(t.path.string(), "w");
    EXPECT_TRUE(log.good());
    for (int i = 0; i < n; ++i) {
      std::vector<uint8_t> data(1 + (i * 37) % 300, static_cast<uint8_t>(i));
      ::lcm::LogEvent e;
      e.eventnum = i;
      e.timestamp = 1'000'000 + 10'000LL * i;
      e.channel = i % 3 ? "GCSLAM_IMU" : "GCSLAM_LIDAR";
      e.datalen = static_cast<int32_t>(data.size());
      e.data = data.data();
      EXPECT_EQ(log.writeEvent(&e), 0);
    }
  }
  t.bytes = readFile(t.path);
  uint64_t off = 0;
  while (off < t.bytes.size()) {
    t.offsets.push_back(off);
    auto be32 = [&](size_t at) {
      uint32_t v;
      std::memcpy(&v, t.bytes.data() + at, 4);
      return __builtin_bswap32(v);
    };
    off += 28 + be32(off + 20) + be32(off + 24);
  }
  return t;
}

void save(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::vector<LcmLogEvent> readAll(const fs::path& p, std::vector<InputDamage>* damage, uint64_t max = 1 << 20) {
  LcmLogReader r(p, max);
  std::vector<LcmLogEvent> out;
  while (auto e = r.next()) out.push_back(std::move(*e));
  if (damage) *damage = r.damage();
  return out;
}

void putBe32(std::string& b, size_t at, uint32_t v) {
  v = __builtin_bswap32(v);
  std::memcpy(b.data() + at, &v, 4);
}

}  // namespace

TEST(LcmLogReader, ReadsWhatLiblcmWrote) {
  const auto t = writeLog("intact", 50);
  std::vector<InputDamage> damage;
  const auto ev = readAll(t.path, &damage);
  ASSERT_EQ(ev.size(), 50u);
  EXPECT_TRUE(damage.empty());
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(ev[i].eventnum, i);
    EXPECT_EQ(ev[i].timestamp, 1'000'000 + 10'000LL * i);
    EXPECT_EQ(ev[i].data.size(), 1u + (i * 37) % 300);
    EXPECT_EQ(ev[i].data.front(), static_cast<uint8_t>(i));
    EXPECT_EQ(ev[i].offset, t.offsets[i]);
  }
  fs::remove(t.path);
}

TEST(LcmLogReader, AHugeDataLengthCostsOneEventNotTheRun) {
  // Defect: a data length of 0x7fffffff made liblcm's reader segfault, losing 400 good events.
  auto t = writeLog("hugelen", 450);
  std::string b = t.bytes;
  putBe32(b, t.offsets[400] + 24, 0x7fffffff);
  const fs::path bad = t.path.string() + ".bad";
  save(bad, b);
  std::vector<InputDamage> damage;
  const auto ev = readAll(bad, &damage);
  ASSERT_EQ(ev.size(), 449u);  // the damaged event only
  EXPECT_EQ(ev[399].eventnum, 399);
  EXPECT_EQ(ev[400].eventnum, 401);
  ASSERT_EQ(damage.size(), 1u);
  EXPECT_EQ(damage[0].location, "event at byte " + std::to_string(t.offsets[400]));
  EXPECT_NE(damage[0].problem.find("data length 2147483647"), std::string::npos) << damage[0].problem;
  EXPECT_NE(damage[0].problem.find("resumed"), std::string::npos);
  fs::remove(t.path);
  fs::remove(bad);
}

TEST(LcmLogReader, ATruncatedLogKeepsEveryWholeEvent) {
  auto t = writeLog("trunc", 100);
  const fs::path cut = t.path.string() + ".cut";
  save(cut, t.bytes.substr(0, t.offsets[70] + 31));  // inside event 70's channel name
  std::vector<InputDamage> damage;
  const auto ev = readAll(cut, &damage);
  EXPECT_EQ(ev.size(), 70u);
  ASSERT_EQ(damage.size(), 1u);
  EXPECT_NE(damage[0].problem.find("truncated"), std::string::npos);
  fs::remove(t.path);
  fs::remove(cut);
}

TEST(LcmLogReader, GarbageBetweenEventsIsSteppedOver) {
  auto t = writeLog("garbage", 30);
  std::string b = t.bytes;
  b.insert(t.offsets[10], std::string(1000, '\xED'));  // sync-word prefixes that are no sync word
  b[t.offsets[20] + 1000 + 2] ^= 0x40;                  // a flipped bit in event 20's sync word
  putBe32(b, t.offsets[25] + 1000 + 20, 0);             // event 25: empty channel name
  const fs::path bad = t.path.string() + ".bad";
  save(bad, b);
  std::vector<InputDamage> damage;
  const auto ev = readAll(bad, &damage);
  EXPECT_EQ(ev.size(), 28u);  // events 20 and 25 lost
  EXPECT_EQ(damage.size(), 3u);
  fs::remove(t.path);
  fs::remove(bad);
}

TEST(LcmLogReader, EmptyAndNonLogFilesGiveNoEventsAndSaySo) {
  const fs::path p = fs::temp_directory_path() / ("gcslam_lcm_log_empty_" + std::to_string(::getpid()));
  save(p, "");
  std::vector<InputDamage> damage;
  EXPECT_TRUE(readAll(p, &damage).empty());
  EXPECT_TRUE(damage.empty());
  save(p, std::string(5000, 'x'));
  EXPECT_TRUE(readAll(p, &damage).empty());
  ASSERT_EQ(damage.size(), 1u);
  EXPECT_EQ(damage[0].location, "event at byte 0");
  fs::remove(p);
  EXPECT_THROW(LcmLogReader(p, 100), std::runtime_error);
}

TEST(LcmLogReader, EventsAboveTheConfiguredMaximumAreRefused) {
  auto t = writeLog("max", 20);
  std::vector<InputDamage> damage;
  const auto ev = readAll(t.path, &damage, 100);  // events hold up to 300 bytes
  for (const auto& e : ev) EXPECT_LE(e.data.size(), 100u);
  EXPECT_FALSE(damage.empty());
  fs::remove(t.path);
}

TEST(AllocationCeiling, RefusesLargeAllocationsInsideItsScopeOnly) {
  {
    AllocationCeiling c(1 << 20);
    EXPECT_THROW(std::vector<char>(2 << 20), std::bad_alloc);
    EXPECT_TRUE(c.refused());
    EXPECT_NO_THROW(std::vector<char>(1 << 19));
  }
  EXPECT_NO_THROW(std::vector<char>(2 << 20));
}
