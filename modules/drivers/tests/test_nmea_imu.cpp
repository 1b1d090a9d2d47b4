// The GPS and IMU drivers on simulated data: NMEA written from the simulated receiver's fixes
// decodes back to them, through the library and through gcslam-driver-gps; CSV IMU lines from
// the simulated IMU go through a pseudo-terminal into gcslam-driver-imu, whose LCM output holds
// every sample bit for bit.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>
#include <fcntl.h>
#include <pty.h>
#include <unistd.h>

#include <fstream>

#include "gcslam/common/fs.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/drivers/imu_csv.hpp"
#include "gcslam/drivers/nmea.hpp"
#include "gcslam/drivers/velodyne_packets.hpp"
#include "gcslam/gps_fix_t.hpp"
#include "gcslam/imu_t.hpp"
#include "process.hpp"
#include "sim_events.hpp"

using namespace gcslam;
using namespace gcslam::drivers;
using namespace gcslam::testdata;
namespace fs = std::filesystem;

namespace {

const std::string kConfig = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";

template <class Msg>
std::vector<Msg> readLog(const fs::path& log, const std::string& channel) {
  std::vector<Msg> out;
  ::lcm::LogFile f(log.string(), "r");
  if (!f.good()) return out;
  while (const ::lcm::LogEvent* e = f.readNextEvent()) {
    if (e->channel != channel) continue;
    Msg m;
    if (m.decode(e->data, 0, e->datalen) >= 0) out.push_back(m);
  }
  return out;
}

}  // namespace

TEST(Nmea, SimulatedFixesRoundTrip) {
  auto fixes = simulated<GpsFix>(20, 3);
  ASSERT_GE(fixes.size(), 10u);
  fixes[3].heading_enu_rad = 0.3;  // a dual-antenna heading on one fix
  fixes[4].heading_enu_rad.reset();  // and none on another
  NmeaDecoder dec("gps");
  std::vector<GpsFix> got;
  for (const auto& f : fixes)
    for (const auto& line : nmeaSentences(f))
      if (auto g = dec.decodeLine(line)) got.push_back(*g);
  ASSERT_EQ(got.size(), fixes.size());
  EXPECT_EQ(dec.stats().no_date, 0) << "every GGA dated by its RMC";
  for (size_t i = 0; i < fixes.size(); ++i) {
    const auto &a = fixes[i], &b = got[i];
    EXPECT_NEAR(double(b.utime - a.utime), 0, 1000) << "NMEA time has milliseconds";
    EXPECT_NEAR(b.latitude_deg, a.latitude_deg, 1e-9);   // 0.1 mm
    EXPECT_NEAR(b.longitude_deg, a.longitude_deg, 1e-9);
    EXPECT_NEAR(b.altitude_m, a.altitude_m, 1e-4);
    EXPECT_EQ(b.fix_type, a.fix_type);
    // HDOP carries the horizontal sigma (3 decimals of HDOP).
    const double sa = std::sqrt(a.cov_enu(0, 0)), sb = std::sqrt(b.cov_enu(0, 0));
    EXPECT_NEAR(sb, sa, 0.0006 * fixTypeSigmaM(a.fix_type) + 1e-9) << i;
    ASSERT_EQ(b.heading_enu_rad.has_value(), a.heading_enu_rad.has_value()) << i;
    if (a.heading_enu_rad) {  // HDT: 3 decimals of a degree, wrapped differently
      EXPECT_NEAR(std::remainder(*b.heading_enu_rad - *a.heading_enu_rad, 2 * M_PI), 0, 1e-4) << i;
    }
  }
}

TEST(Nmea, DamagedSentencesAreCountedNotFatal) {
  NmeaDecoder dec;
  GpsFix f;
  f.utime = 1700000000123000;
  f.latitude_deg = 48.1;
  f.longitude_deg = 11.5;
  f.altitude_m = 520;
  f.fix_type = FixType::Single;
  f.cov_enu = Eigen::Vector3d(9, 9, 36).asDiagonal();
  auto lines = nmeaSentences(f);
  std::string bad = lines.back();
  bad[10] = bad[10] == '1' ? '2' : '1';  // one flipped digit: the checksum no longer matches
  EXPECT_FALSE(dec.decodeLine(bad));
  EXPECT_EQ(dec.stats().bad_checksum, 1);
  EXPECT_NE(dec.lastError().find("checksum"), std::string::npos);
  EXPECT_FALSE(dec.decodeLine("garbage without a dollar"));
  EXPECT_FALSE(dec.decodeLine("$GPGGA,12*" + nmeaChecksum("GPGGA,12")));
  EXPECT_FALSE(dec.decodeLine("$GPGSV,3,1,11*" + nmeaChecksum("GPGSV,3,1,11")));
  EXPECT_EQ(dec.stats().unused, 1);
  EXPECT_GE(dec.stats().malformed, 2);
  for (const auto& l : lines) dec.decodeLine(l);
  EXPECT_EQ(dec.stats().fixes, 1);
}

TEST(Nmea, DriverPublishesEveryFixOfAFile) {
  const fs::path dir = freshDir("driver_gps");
  const auto fixes = simulated<GpsFix>(20, 4);
  {
    std::ofstream out(dir / "sim.nmea");
    for (const auto& f : fixes)
      for (const auto& line : nmeaSentences(f)) out << line;
    out << "$GPGGA,this line is damaged*00\r\n";
    out << "$GPGGA,999999,x*" << nmeaChecksum("GPGGA,999999,x") << "\r\n";
  }
  const fs::path log = dir / "gps.lcmlog";
  const auto r = runCmd(bin("gcslam-driver-gps") + " --config " + kConfig + " --source file:" +
                        (dir / "sim.nmea").string() + " --lcm-url 'file://" + log.string() + "?mode=w'");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("1 bad checksums, 1 malformed"), std::string::npos) << r.output;
  const auto msgs = readLog<gcslam::gps_fix_t>(log, "GCSLAM_GPS");
  ASSERT_EQ(msgs.size(), fixes.size()) << r.output;
  for (size_t i = 0; i < fixes.size(); ++i) {
    const GpsFix g = gcslam::lcm::fromLcm(msgs[i]);
    EXPECT_NEAR(g.latitude_deg, fixes[i].latitude_deg, 1e-9);
    EXPECT_NEAR(double(g.utime - fixes[i].utime), 0, 1000);
  }
}

TEST(ImuCsv, LinesParseAndRefuseClearly) {
  const auto a = parseImuLine("1700000000000000,0.1,0.2,0.3,0,0,9.81", 5);
  ASSERT_TRUE(a.sample);
  EXPECT_EQ(a.sample->utime, 1700000000000000);
  EXPECT_DOUBLE_EQ(a.sample->specific_force.z(), 9.81);
  EXPECT_EQ(parseImuLine("0,0,0,0,0,0,9.8", 42).sample->utime, 42) << "0: stamped on arrival";
  EXPECT_TRUE(parseImuLine("# comment", 0).comment);
  EXPECT_TRUE(parseImuLine("", 0).comment);
  EXPECT_NE(parseImuLine("1,2,3", 0).error.find("3 fields"), std::string::npos);
  EXPECT_NE(parseImuLine("1,2,3,nan,5,6,7", 0).error.find("field 4"), std::string::npos);
  EXPECT_NE(parseImuLine("x,2,3,4,5,6,7", 0).error.find("utime_us"), std::string::npos);
  EXPECT_NE(parseImuLine("1,0,0,0,0,0,9.8,2,0,0,0", 0).error.find("norm"), std::string::npos);
  EXPECT_TRUE(parseImuLine("1,0,0,0,0,0,9.8,1,0,0,0", 0).sample->q_world_body);
}

TEST(ImuCsv, SerialLinesThroughAPseudoTerminalReachLcm) {
  const fs::path dir = freshDir("driver_imu");
  const auto samples = simulated<ImuSample>(5, 6);
  ASSERT_GE(samples.size(), 500u);
  int master = -1, slave = -1;
  char name[256];
  ASSERT_EQ(::openpty(&master, &slave, name, nullptr, nullptr), 0);
  // Not inherited by the driver: it must see the hang-up when we close them.
  ::fcntl(master, F_SETFD, FD_CLOEXEC);
  ::fcntl(slave, F_SETFD, FD_CLOEXEC);
  const fs::path log = dir / "imu.lcmlog";
  // The driver reads the terminal's other end as a serial port; it ends when we hang up.
  const std::string cmd = bin("gcslam-driver-imu") + " --config " + kConfig + " --source 'serial:" +
                          std::string(name) + "?baud=921600' --lcm-url 'file://" + log.string() +
                          "?mode=w' > " + (dir / "driver.log").string() + " 2>&1";
  FILE* proc = ::popen(cmd.c_str(), "w");
  ASSERT_TRUE(proc);
  ::usleep(500000);  // the driver opens the port
  std::string text = "# utime_us,gx,gy,gz,ax,ay,az\n";
  for (const auto& s : samples) text += imuLine(s);
  text += "1700000000000000,not,a,number,0,0,0\n";
  for (size_t off = 0; off < text.size();) {
    const ssize_t n = ::write(master, text.data() + off, std::min<size_t>(4096, text.size() - off));
    ASSERT_GT(n, 0);
    off += static_cast<size_t>(n);
  }
  ::usleep(500000);
  ::close(slave);
  ::close(master);
  const int st = ::pclose(proc);
  const std::string out = readFile(dir / "driver.log");
  ASSERT_EQ(WEXITSTATUS(st), 0) << out;
  EXPECT_NE(out.find("1 bad"), std::string::npos) << out;
  const auto msgs = readLog<gcslam::imu_t>(log, "GCSLAM_IMU");
  ASSERT_EQ(msgs.size(), samples.size()) << out;
  for (size_t i = 0; i < samples.size(); ++i) {
    const ImuSample g = gcslam::lcm::fromLcm(msgs[i]);
    EXPECT_EQ(g.utime, samples[i].utime);
    EXPECT_EQ(g.angular_velocity, samples[i].angular_velocity);
    EXPECT_EQ(g.specific_force, samples[i].specific_force);
  }
}

TEST(ImuCsv, MrptImuClassesAreCheckedBeforeMrptRunsThem) {
  // Without a device the Xsens driver fails at start with MRPT's reason; the classes Debian's
  // MRPT cannot drive as 6-axis IMUs are refused by name (one of them crashes inside MRPT).
  const fs::path dir = freshDir("driver_imu_mrpt");
  {
    std::ofstream ini(dir / "imu.ini");
    ini << "[IMU]\n";
  }
  auto run = [&](const std::string& cls) {
    return runCmd(bin("gcslam-driver-imu") + " --config " + kConfig + " --source mrpt --set drivers.imu.mrpt_class=" + cls +
                  " --set drivers.imu.mrpt_ini=" + (dir / "imu.ini").string() +
                  " --set drivers.imu.mrpt_section=IMU --lcm-url 'file://" + (dir / "x.lcmlog").string() + "?mode=w'");
  };
  const auto xsens = run("CIMUXSens_MT4");
  EXPECT_EQ(xsens.code, 1) << xsens.output;
  EXPECT_NE(xsens.output.find("XSens device"), std::string::npos) << xsens.output;
  for (const char* refused : {"CGyroKVHDSP3000", "CIMUIntersense", "CNoSuchClass"}) {
    const auto r = run(refused);
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("is not supported"), std::string::npos) << r.output;
  }
}
