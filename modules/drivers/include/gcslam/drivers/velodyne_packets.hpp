#pragma once
// The VLP-16's UDP protocol written from sweeps (Velodyne VLP-16 User Manual, rev. E, ch. 9):
// 1206-byte data packets of 12 blocks, each block one azimuth and two firing sequences of the
// 16 lasers (distance in 2 mm units, reflectivity), then the time of the first firing in
// microseconds past the hour and the return mode / product bytes; 512-byte position packets
// carrying a $GPRMC sentence. Written into a pcap file (Ethernet, IPv4, UDP to ports 2368 and
// 8308) so that the Velodyne driver reads our simulated sweeps through MRPT exactly as it reads
// a sensor's recording (the driver round-trip tests).
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam::drivers {

constexpr int kVlp16Lasers = 16;
constexpr size_t kVelodyneDataPacketBytes = 1206;
constexpr size_t kVelodynePositionPacketBytes = 512;
constexpr uint16_t kVelodyneDataPort = 2368;
constexpr uint16_t kVelodynePositionPort = 8308;
constexpr double kVlp16FiringCycleUs = 55.296;  ///< one firing sequence of the 16 lasers
constexpr double kVlp16LaserSpacingUs = 2.304;  ///< between two lasers of a sequence

/// Laser id (firing order) of the VLP-16 laser at elevation rank `ring` (0 = lowest, -15 deg):
/// ids 0, 2, ..., 14 point at -15, -13, ..., -1 deg and ids 1, 3, ..., 15 at +1, ..., +15 deg.
int vlp16LaserOfRing(int ring);
int vlp16RingOfLaser(int laser);

/// Writes a classic (microsecond) pcap file of Ethernet frames; the file appears on close().
class PcapWriter {
 public:
  explicit PcapWriter(const std::filesystem::path& path);
  ~PcapWriter();
  /// One UDP datagram from 192.168.1.201 to the broadcast address, port `dst_port`.
  void writeUdp(int64_t utime, uint16_t dst_port, const std::vector<uint8_t>& payload);
  void close();
  int64_t packets() const { return packets_; }

 private:
  std::filesystem::path path_, tmp_;
  std::ofstream out_;
  int64_t packets_ = 0;
  uint16_t ip_id_ = 0;
  bool closed_ = false;
};

/// Turns sweeps into VLP-16 data packets. A sweep's points are binned into firing sequences by
/// their time; each sequence's azimuth is the sweep's own (`azimuth_deg` of the point, Velodyne
/// convention: clockwise from the sensor's +y seen from above, i.e. x = r cos(e) cos(a),
/// y = -r cos(e) sin(a)). A laser without a point in a sequence reports no return (0).
class Vlp16Encoder {
 public:
  struct Packet {
    int64_t utime = 0;  ///< time of the packet's first firing
    std::vector<uint8_t> bytes;
  };
  /// Packets of one sweep (`s.points` with per-point `t` and `ring`, rings 0..15 by elevation).
  std::vector<Packet> encode(const LidarScan& s);
  /// A position packet whose $GPRMC carries `utime` (UTC), as the VLP-16 sends with a GPS.
  static Packet positionPacket(int64_t utime);
  int64_t pointsDropped() const { return dropped_; }  ///< beyond 131 m, or two in one slot

 private:
  int64_t dropped_ = 0;
};

/// The NMEA checksum (XOR of the characters between '$' and '*'), as two upper-case hex digits.
std::string nmeaChecksum(const std::string& body);

}  // namespace gcslam::drivers
