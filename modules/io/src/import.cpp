#include "gcslam/io/import.hpp"

#include "gcslam/io/rawlog.hpp"

namespace gcslam::io {

ImportSummary writeRawlog(EventSource& src, const std::filesystem::path& out,
                          const ProgressFn& progress) {
  ImportSummary s;
  s.rawlog = out;
  RawlogWriter w(out);
  while (true) {
    std::optional<SensorEvent> e;
    try {
      e = src.next();
    } catch (const DamagedInput& d) {
      // The rawlog keeps everything read before the damage.
      s.damage.push_back(d.damage);
      break;
    }
    if (!e) break;
    if (const auto* scan = std::get_if<LidarScan>(&*e)) {
      ++s.scans;
      s.points += static_cast<int64_t>(scan->points.size());
      if (progress) progress(s.scans, src.progress());
    } else if (std::holds_alternative<ImuSample>(*e)) {
      ++s.imu;
    } else if (std::holds_alternative<GpsFix>(*e)) {
      ++s.gps;
    } else {
      ++s.wheel;
    }
    w.write(*e);
  }
  w.close();
  const auto stepped_over = src.damage();
  s.damage.insert(s.damage.begin(), stepped_over.begin(), stepped_over.end());
  return s;
}

std::filesystem::path referencePathFor(const std::filesystem::path& rawlog) {
  std::filesystem::path p = rawlog;
  if (p.extension() == ".gz") p.replace_extension();
  if (p.extension() == ".rawlog") p.replace_extension();
  p += ".gt.tum";
  return p;
}

}  // namespace gcslam::io
