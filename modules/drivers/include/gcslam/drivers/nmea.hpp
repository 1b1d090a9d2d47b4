#pragma once
// NMEA 0183 GPS: sentences decoded with MRPT's CGPSInterface::parse_NMEA (GGA, RMC) into fixes,
// HDT heading by our own parser (MRPT 2.5 has no HDT message), and the reverse, for tests and
// for bridging a simulated receiver. No LCM.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam::drivers {

/// Combines the sentences of one receiver into fixes: a GGA is the fix (position, fix type,
/// satellites, HDOP scaling the fix type's error into the covariance, as modules/io does for
/// rawlogs); its date comes from the last RMC (GGA has only the time of day), or from the host
/// clock until an RMC arrives; an HDT within 0.5 s before the GGA gives its heading.
class NmeaDecoder {
 public:
  struct Stats {
    int64_t sentences = 0, fixes = 0;
    int64_t bad_checksum = 0, malformed = 0, unused = 0;  ///< dropped sentences
    int64_t no_date = 0;  ///< fixes dated from the host clock (no RMC yet)
  };
  explicit NmeaDecoder(std::string frame_id = "gps", double heading_sigma_deg = 0.5);
  /// One line, with or without the trailing CR LF; returns a fix when the line completes one.
  /// Never throws on bad input: it is counted in stats() and described by lastError().
  std::optional<GpsFix> decodeLine(const std::string& raw);
  const Stats& stats() const { return stats_; }
  const std::string& lastError() const { return last_error_; }

 private:
  std::string frame_id_;
  double heading_sigma_rad_;
  Stats stats_;
  std::string last_error_;
  int64_t date_utime_ = 0;  ///< UTC midnight of the last RMC's date, 0 if none yet
  std::optional<double> heading_deg_;
  int64_t heading_tod_us_ = -1;  ///< time of day of the heading, -1 if unknown
};

/// `$GPGGA`, `$GPRMC` and (with a heading) `$GPHDT` sentences of a fix, with checksums and
/// CR LF. HDOP is the fix's horizontal sigma over the fix type's error (sigma = HDOP x UERE).
std::vector<std::string> nmeaSentences(const GpsFix& f);

}  // namespace gcslam::drivers
