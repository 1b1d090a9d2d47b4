#include "gcslam/drivers/nmea.hpp"

#include <mrpt/hwdrivers/CGPSInterface.h>
#include <mrpt/obs/CObservationGPS.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>

#include "gcslam/common/time.hpp"
#include "gcslam/drivers/velodyne_packets.hpp"
#include "gcslam/io/mrpt_convert.hpp"

namespace gcslam::drivers {
namespace {

constexpr int64_t kDayUs = 86'400'000'000LL;

std::string trimEol(std::string s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

/// "hhmmss.ss" to microseconds of the day; -1 if malformed.
int64_t timeOfDayUs(const std::string& f) {
  if (f.size() < 6) return -1;
  for (int i = 0; i < 6; ++i)
    if (f[i] < '0' || f[i] > '9') return -1;
  const int h = std::stoi(f.substr(0, 2)), m = std::stoi(f.substr(2, 2));
  char* end = nullptr;
  const double s = std::strtod(f.c_str() + 4, &end);
  if (h > 23 || m > 59 || !(s >= 0 && s < 61) || (end && *end != '\0')) return -1;
  return (h * 3600LL + m * 60LL) * 1'000'000LL + std::llround(s * 1e6);
}

std::vector<std::string> fields(const std::string& body) {
  std::vector<std::string> out(1);
  for (char c : body) {
    if (c == ',') out.emplace_back();
    else out.back() += c;
  }
  return out;
}

int64_t hostMidnightUtime() {
  const int64_t now = std::chrono::duration_cast<std::chrono::microseconds>(
                          std::chrono::system_clock::now().time_since_epoch()).count();
  return now - now % kDayUs;
}

}  // namespace

NmeaDecoder::NmeaDecoder(std::string frame_id, double heading_sigma_deg)
    : frame_id_(std::move(frame_id)), heading_sigma_rad_(heading_sigma_deg * M_PI / 180.0) {}

std::optional<GpsFix> NmeaDecoder::decodeLine(const std::string& raw) {
  const std::string line = trimEol(raw);
  if (line.empty()) return std::nullopt;
  ++stats_.sentences;
  const size_t star = line.rfind('*');
  if (line[0] != '$' || star == std::string::npos || star + 3 != line.size()) {
    ++stats_.malformed;
    last_error_ = "not an NMEA sentence ($...*hh): '" + line.substr(0, 40) + "'";
    return std::nullopt;
  }
  const std::string body = line.substr(1, star - 1);
  if (nmeaChecksum(body) != line.substr(star + 1)) {
    ++stats_.bad_checksum;
    last_error_ = "checksum mismatch (" + line.substr(star + 1) + ", computed " + nmeaChecksum(body) + ")";
    return std::nullopt;
  }
  const auto f = fields(body);
  const std::string type = f[0].size() >= 5 ? f[0].substr(2) : "";
  if (type == "HDT") {
    // $xxHDT,heading,T: true heading of the antenna baseline [deg, clockwise from north].
    char* end = nullptr;
    const double h = f.size() > 1 ? std::strtod(f[1].c_str(), &end) : NAN;
    if (f.size() < 2 || f[1].empty() || (end && *end) || !std::isfinite(h) || h < 0 || h >= 360) {
      ++stats_.malformed;
      last_error_ = "HDT without a heading in [0, 360)";
      return std::nullopt;
    }
    heading_deg_ = h;
    heading_tod_us_ = -1;  // HDT has no time: it belongs to the next GGA
    return std::nullopt;
  }
  if (type != "GGA" && type != "RMC") {
    ++stats_.unused;
    return std::nullopt;
  }
  mrpt::obs::CObservationGPS obs;
  bool ok = false;
  try {
    ok = mrpt::hwdrivers::CGPSInterface::parse_NMEA(line, obs);
  } catch (const std::exception& e) {
    ok = false;
  }
  if (!ok) {
    ++stats_.malformed;
    last_error_ = type + " sentence MRPT could not parse: '" + line.substr(0, 60) + "'";
    return std::nullopt;
  }
  if (type == "RMC") {
    const auto* rmc = obs.getMsgByClassPtr<mrpt::obs::gnss::Message_NMEA_RMC>();
    if (rmc && rmc->fields.date_month >= 1 && rmc->fields.date_month <= 12 && rmc->fields.date_day >= 1) {
      date_utime_ = toUtime(rmc->getDateAsTimestamp());
      date_utime_ -= ((date_utime_ % kDayUs) + kDayUs) % kDayUs;
    }
    return std::nullopt;
  }
  const int64_t tod = f.size() > 1 ? timeOfDayUs(f[1]) : -1;
  auto fix = io::fixFromGps(obs);
  if (!fix || tod < 0 || !std::isfinite(fix->latitude_deg) || !std::isfinite(fix->longitude_deg) ||
      !std::isfinite(fix->altitude_m)) {
    ++stats_.malformed;
    last_error_ = "GGA without a time or a position: '" + line.substr(0, 60) + "'";
    return std::nullopt;
  }
  int64_t midnight = date_utime_;
  if (midnight == 0) {
    midnight = hostMidnightUtime();
    ++stats_.no_date;
  }
  fix->utime = midnight + tod;
  fix->frame_id = frame_id_;
  if (heading_deg_) {
    fix->heading_enu_rad = (90.0 - *heading_deg_) * M_PI / 180.0;
    fix->heading_sigma_rad = heading_sigma_rad_;
    heading_deg_.reset();
  }
  ++stats_.fixes;
  return fix;
}

std::vector<std::string> nmeaSentences(const GpsFix& f) {
  const std::time_t secs = static_cast<std::time_t>(f.utime / 1'000'000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  const double sec = tm.tm_sec + (f.utime % 1'000'000) * 1e-6;
  char hms[16];
  std::snprintf(hms, sizeof hms, "%02d%02d%06.3f", tm.tm_hour, tm.tm_min, sec);
  // Degrees and minutes: two digits of degrees for a latitude, three for a longitude.
  auto ddmm = [](double deg, int degree_digits) {
    const double a = std::fabs(deg);
    const int d = static_cast<int>(a);
    char b[32];
    std::snprintf(b, sizeof b, degree_digits == 2 ? "%02d%011.8f" : "%03d%011.8f", d, (a - d) * 60.0);
    return std::string(b);
  };
  int quality = 0;
  switch (f.fix_type) {
    case FixType::Fixed: quality = 4; break;
    case FixType::Float: quality = 5; break;
    case FixType::Dgps: quality = 2; break;
    case FixType::Single: quality = 1; break;
    case FixType::None: quality = 0; break;
  }
  const double sigma_h = std::sqrt(std::max(0.0, 0.5 * (f.cov_enu(0, 0) + f.cov_enu(1, 1))));
  const double hdop = sigma_h > 0 ? sigma_h / fixTypeSigmaM(f.fix_type) : 1.0;
  auto sentence = [](const std::string& body) { return "$" + body + "*" + nmeaChecksum(body) + "\r\n"; };
  std::vector<std::string> out;
  char body[192];
  if (f.heading_enu_rad) {
    double h = 90.0 - *f.heading_enu_rad * 180.0 / M_PI;
    h = std::fmod(h, 360.0);
    if (h < 0) h += 360.0;
    std::snprintf(body, sizeof body, "GPHDT,%.3f,T", h);
    out.push_back(sentence(body));
  }
  std::snprintf(body, sizeof body, "GPRMC,%s,A,%s,%c,%s,%c,0.0,0.0,%02d%02d%02d,,,A", hms,
                ddmm(f.latitude_deg, 2).c_str(), f.latitude_deg >= 0 ? 'N' : 'S',
                ddmm(f.longitude_deg, 3).c_str(), f.longitude_deg >= 0 ? 'E' : 'W', tm.tm_mday,
                tm.tm_mon + 1, tm.tm_year % 100);
  out.push_back(sentence(body));
  std::snprintf(body, sizeof body, "GPGGA,%s,%s,%c,%s,%c,%d,%02d,%.3f,%.4f,M,0.0,M,,", hms,
                ddmm(f.latitude_deg, 2).c_str(), f.latitude_deg >= 0 ? 'N' : 'S',
                ddmm(f.longitude_deg, 3).c_str(), f.longitude_deg >= 0 ? 'E' : 'W', quality,
                std::max(0, f.num_satellites), hdop, f.altitude_m);
  out.push_back(sentence(body));
  return out;
}

}  // namespace gcslam::drivers
