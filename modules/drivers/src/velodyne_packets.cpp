#include "gcslam/drivers/velodyne_packets.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <stdexcept>

#include "gcslam/common/fs.hpp"

namespace gcslam::drivers {
namespace {

constexpr int kBlocks = 12;
constexpr int kSlots = 2 * kBlocks;           ///< firing sequences per packet
constexpr double kDistanceUnitM = 0.002;       ///< VLP-16 distance resolution
constexpr double kMaxDistanceM = 65535 * kDistanceUnitM;

void put16(std::vector<uint8_t>& b, size_t at, uint16_t v) {
  b[at] = static_cast<uint8_t>(v & 0xff);
  b[at + 1] = static_cast<uint8_t>(v >> 8);
}
void put32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
}
void putBe16(std::vector<uint8_t>& b, size_t at, uint16_t v) {
  b[at] = static_cast<uint8_t>(v >> 8);
  b[at + 1] = static_cast<uint8_t>(v & 0xff);
}

uint32_t microsecondsPastHour(int64_t utime) {
  const int64_t hour = 3'600'000'000LL;
  return static_cast<uint32_t>(((utime % hour) + hour) % hour);
}

/// Velodyne azimuth of a point [deg, 0..360): clockwise from +x seen from above.
double azimuthDeg(const LidarPoint& p) {
  double a = std::atan2(-static_cast<double>(p.y), static_cast<double>(p.x)) * 180.0 / M_PI;
  return a < 0 ? a + 360.0 : a;
}

uint16_t azimuthField(double deg) {
  double a = std::fmod(deg, 360.0);
  if (a < 0) a += 360.0;
  return static_cast<uint16_t>(std::lround(a * 100.0) % 36000);
}

template <class T>
void writeRaw(std::ofstream& out, T v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof v);
}

}  // namespace

int vlp16LaserOfRing(int ring) {
  if (ring < 0 || ring >= kVlp16Lasers) throw std::out_of_range("VLP-16 ring " + std::to_string(ring));
  return ring < 8 ? 2 * ring : 2 * (ring - 8) + 1;
}

int vlp16RingOfLaser(int laser) {
  if (laser < 0 || laser >= kVlp16Lasers) throw std::out_of_range("VLP-16 laser " + std::to_string(laser));
  return laser % 2 == 0 ? laser / 2 : 8 + laser / 2;
}

std::string nmeaChecksum(const std::string& body) {
  uint8_t x = 0;
  for (char c : body) x ^= static_cast<uint8_t>(c);
  char buf[3];
  std::snprintf(buf, sizeof buf, "%02X", x);
  return buf;
}

// ---------------------------------------------------------------------------------------------

PcapWriter::PcapWriter(const std::filesystem::path& path) : path_(path), tmp_(path) {
  tmp_ += ".tmp";
  out_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!out_) throw std::runtime_error("cannot create pcap file " + tmp_.string());
  writeRaw<uint32_t>(out_, 0xa1b2c3d4);  // magic, microsecond timestamps
  writeRaw<uint16_t>(out_, 2);
  writeRaw<uint16_t>(out_, 4);
  writeRaw<int32_t>(out_, 0);
  writeRaw<uint32_t>(out_, 0);
  writeRaw<uint32_t>(out_, 65535);  // snap length
  writeRaw<uint32_t>(out_, 1);      // LINKTYPE_ETHERNET
}

PcapWriter::~PcapWriter() {
  if (!closed_) {
    out_.close();
    std::error_code ec;
    std::filesystem::remove(tmp_, ec);
  }
}

void PcapWriter::writeUdp(int64_t utime, uint16_t dst_port, const std::vector<uint8_t>& payload) {
  if (closed_) throw std::logic_error("PcapWriter::writeUdp after close");
  const size_t udp_len = 8 + payload.size(), ip_len = 20 + udp_len, frame = 14 + ip_len;
  std::vector<uint8_t> f(frame, 0);
  // Ethernet: broadcast destination, a Velodyne-style source MAC, IPv4.
  for (int i = 0; i < 6; ++i) f[i] = 0xff;
  const uint8_t src_mac[6] = {0x60, 0x76, 0x88, 0x00, 0x00, 0x01};
  std::copy(src_mac, src_mac + 6, f.begin() + 6);
  putBe16(f, 12, 0x0800);
  // IPv4 header, 192.168.1.201 -> 255.255.255.255, UDP, TTL 64, with its checksum.
  f[14] = 0x45;
  putBe16(f, 16, static_cast<uint16_t>(ip_len));
  putBe16(f, 18, ip_id_++);
  putBe16(f, 20, 0x4000);
  f[22] = 64;
  f[23] = 17;
  const uint8_t src_ip[4] = {192, 168, 1, 201};
  std::copy(src_ip, src_ip + 4, f.begin() + 26);
  for (int i = 0; i < 4; ++i) f[30 + i] = 0xff;
  uint32_t sum = 0;
  for (size_t i = 14; i < 34; i += 2) sum += (f[i] << 8) | f[i + 1];
  while (sum >> 16) sum = (sum & 0xffff) + (sum >> 16);
  putBe16(f, 24, static_cast<uint16_t>(~sum));
  // UDP header (checksum 0: not computed, allowed over IPv4).
  putBe16(f, 34, dst_port);
  putBe16(f, 36, dst_port);
  putBe16(f, 38, static_cast<uint16_t>(udp_len));
  std::copy(payload.begin(), payload.end(), f.begin() + 42);
  writeRaw<uint32_t>(out_, static_cast<uint32_t>(utime / 1'000'000));
  writeRaw<uint32_t>(out_, static_cast<uint32_t>(utime % 1'000'000));
  writeRaw<uint32_t>(out_, static_cast<uint32_t>(frame));
  writeRaw<uint32_t>(out_, static_cast<uint32_t>(frame));
  errno = 0;
  out_.write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
  if (!out_) throw std::runtime_error("cannot write pcap file " + tmp_.string() + ": " + writeError(errno));
  ++packets_;
}

void PcapWriter::close() {
  if (closed_) return;
  errno = 0;
  out_.flush();
  if (!out_) throw std::runtime_error("cannot write pcap file " + tmp_.string() + ": " + writeError(errno));
  out_.close();
  std::filesystem::rename(tmp_, path_);
  closed_ = true;
}

// ---------------------------------------------------------------------------------------------

std::vector<Vlp16Encoder::Packet> Vlp16Encoder::encode(const LidarScan& s) {
  struct Return {
    double t_us;
    const LidarPoint* p;
  };
  std::vector<Return> pts;
  pts.reserve(s.points.size());
  for (const auto& p : s.points) {
    if (p.ring < 0 || p.ring >= kVlp16Lasers || !std::isfinite(p.t)) {
      ++dropped_;
      continue;
    }
    pts.push_back({static_cast<double>(p.t) * 1e6, &p});
  }
  std::stable_sort(pts.begin(), pts.end(), [](const Return& a, const Return& b) { return a.t_us < b.t_us; });
  const double rate_deg_per_us = 360.0 / (std::max(1e-3f, s.sweep_duration) * 1e6);

  std::vector<Packet> packets;
  size_t i = 0;
  while (i < pts.size()) {
    // A packet: 24 firing sequences from the time of its first point on.
    const double t0 = pts[i].t_us;
    std::vector<std::vector<const LidarPoint*>> slot(kSlots, std::vector<const LidarPoint*>(kVlp16Lasers, nullptr));
    std::vector<double> slot_az(kSlots, std::nan(""));
    for (; i < pts.size(); ++i) {
      const long j = std::lround((pts[i].t_us - t0) / kVlp16FiringCycleUs);
      if (j >= kSlots) break;
      const int laser = vlp16LaserOfRing(pts[i].p->ring);
      auto& cell = slot[static_cast<size_t>(j)][static_cast<size_t>(laser)];
      if (cell) {
        ++dropped_;
        continue;
      }
      cell = pts[i].p;
      if (std::isnan(slot_az[static_cast<size_t>(j)])) slot_az[static_cast<size_t>(j)] = azimuthDeg(*pts[i].p);
    }
    // Azimuth of every sequence: its own points', else carried from the nearest measured one
    // at the sweep's rotation rate.
    int ref = -1;
    for (int j = 0; j < kSlots; ++j)
      if (!std::isnan(slot_az[j])) {
        ref = j;
        break;
      }
    for (int j = 0; j < kSlots; ++j)
      if (std::isnan(slot_az[j])) slot_az[j] = slot_az[ref] + (j - ref) * kVlp16FiringCycleUs * rate_deg_per_us;
      else ref = j;

    Packet pk;
    pk.utime = s.utime + std::llround(t0);
    pk.bytes.assign(kVelodyneDataPacketBytes, 0);
    for (int b = 0; b < kBlocks; ++b) {
      const size_t base = static_cast<size_t>(b) * 100;
      pk.bytes[base] = 0xff;
      pk.bytes[base + 1] = 0xee;
      put16(pk.bytes, base + 2, azimuthField(slot_az[2 * b]));
      for (int seq = 0; seq < 2; ++seq)
        for (int laser = 0; laser < kVlp16Lasers; ++laser) {
          const LidarPoint* p = slot[2 * b + seq][laser];
          const size_t at = base + 4 + static_cast<size_t>(seq * kVlp16Lasers + laser) * 3;
          if (!p) continue;
          const double r = std::sqrt(double(p->x) * p->x + double(p->y) * p->y + double(p->z) * p->z);
          if (r >= kMaxDistanceM) {
            ++dropped_;
            continue;
          }
          put16(pk.bytes, at, static_cast<uint16_t>(std::lround(r / kDistanceUnitM)));
          pk.bytes[at + 2] = static_cast<uint8_t>(std::clamp(std::lround(p->intensity), 0L, 255L));
        }
    }
    put32(pk.bytes, 1200, microsecondsPastHour(pk.utime));
    pk.bytes[1204] = 0x37;  // strongest return
    pk.bytes[1205] = 0x22;  // VLP-16
    packets.push_back(std::move(pk));
  }
  return packets;
}

Vlp16Encoder::Packet Vlp16Encoder::positionPacket(int64_t utime) {
  Packet pk;
  pk.utime = utime;
  pk.bytes.assign(kVelodynePositionPacketBytes, 0);
  put32(pk.bytes, 198, microsecondsPastHour(utime));
  const std::time_t secs = static_cast<std::time_t>(utime / 1'000'000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  const double sec = tm.tm_sec + (utime % 1'000'000) * 1e-6;
  char body[128];
  std::snprintf(body, sizeof body, "GPRMC,%02d%02d%05.2f,A,0000.0000,N,00000.0000,E,0.0,0.0,%02d%02d%02d,,,A",
                tm.tm_hour, tm.tm_min, sec, tm.tm_mday, tm.tm_mon + 1, tm.tm_year % 100);
  const std::string sentence = std::string("$") + body + "*" + nmeaChecksum(body) + "\r\n";
  std::copy(sentence.begin(), sentence.end(), pk.bytes.begin() + 206);
  return pk;
}

}  // namespace gcslam::drivers
