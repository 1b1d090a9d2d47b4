#pragma once
// Text lines from a serial port, a UDP port, a file or stdin: what the NMEA and the CSV IMU
// drivers read. A source is named by a URL-like text:
//   serial:/dev/ttyUSB0?baud=115200   raw 8N1 at the baud rate (default 115200)
//   udp:5600                          datagrams to this port on every local address, each one
//                                     or more lines
//   file:/path/log.nmea               a recording, read to its end
//   stdin  (or -)                     standard input, to its end
// No LCM.
#include <cstdint>
#include <optional>
#include <string>

namespace gcslam::drivers {

class LineSource {
 public:
  /// Opens the source; throws std::runtime_error naming it and the reason.
  explicit LineSource(const std::string& spec);
  ~LineSource();
  LineSource(const LineSource&) = delete;
  LineSource& operator=(const LineSource&) = delete;

  /// The next line without its end of line, waiting at most `timeout_ms` (nullopt: none yet,
  /// or the end: see finished()). Lines longer than 4 kB are cut and counted as overlong.
  std::optional<std::string> next(int timeout_ms);
  bool finished() const { return finished_; }
  /// The host time [us] at which the current line's first byte arrived.
  int64_t arrivalUtime() const { return arrival_utime_; }
  int64_t overlong() const { return overlong_; }
  const std::string& describe() const { return spec_; }

 private:
  bool fill(int timeout_ms);
  std::string spec_;
  int fd_ = -1;
  bool own_fd_ = true, datagrams_ = false, finished_ = false;
  std::string buf_;
  int64_t arrival_utime_ = 0, pending_arrival_ = 0, overlong_ = 0;
};

}  // namespace gcslam::drivers
