#include "gcslam/common/trajectory.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/time.hpp"

namespace gcslam {
namespace {

template <class LineFn>
void forEachDataLine(const std::filesystem::path& path, LineFn fn) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open trajectory file " + path.string());
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ss(line);
    std::vector<double> v;
    double d;
    while (ss >> d) v.push_back(d);
    if (!ss.eof()) {
      throw std::runtime_error(path.string() + ":" + std::to_string(line_no) +
                               ": not a number in '" + line + "'");
    }
    for (double x : v)
      if (!std::isfinite(x))
        throw std::runtime_error(path.string() + ":" + std::to_string(line_no) +
                                 ": non-finite value");
    fn(v, line_no);
  }
}

}  // namespace

std::vector<StampedPose> readTum(const std::filesystem::path& path) {
  std::vector<StampedPose> out;
  forEachDataLine(path, [&](const std::vector<double>& v, int line_no) {
    if (v.size() != 8)
      throw std::runtime_error(path.string() + ":" + std::to_string(line_no) + ": expected 8 " +
                               "numbers (t x y z qx qy qz qw), found " + std::to_string(v.size()));
    for (double x : v)
      if (!std::isfinite(x))
        throw std::runtime_error(path.string() + ":" + std::to_string(line_no) + ": a number is not finite");
    // Times up to about the year 5000, so that microseconds fit in 64 bits.
    if (std::abs(v[0]) > 1e11)
      throw std::runtime_error(path.string() + ":" + std::to_string(line_no) + ": time " + std::to_string(v[0]) +
                               " s is out of range");
    StampedPose p;
    p.utime = secondsToUtime(v[0]);
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (q.norm() < 1e-9)
      throw std::runtime_error(path.string() + ":" + std::to_string(line_no) +
                               ": zero quaternion");
    p.T.linear() = q.normalized().toRotationMatrix();
    p.T.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    out.push_back(p);
  });
  return out;
}

std::vector<StampedPose> readKitti(const std::filesystem::path& path) {
  std::vector<StampedPose> out;
  forEachDataLine(path, [&](const std::vector<double>& v, int line_no) {
    if (v.size() != 12 && v.size() != 13)
      throw std::runtime_error(path.string() + ":" + std::to_string(line_no) +
                               ": expected 12 numbers (3x4 row-major) or a frame index and 12, "
                               "found " + std::to_string(v.size()));
    // With 13 numbers the first is the frame index (frames may be skipped).
    const size_t o = v.size() - 12;
    for (double x : v)
      if (!std::isfinite(x))
        throw std::runtime_error(path.string() + ":" + std::to_string(line_no) + ": a number is not finite");
    if (o && v[0] > 1e12)
      throw std::runtime_error(path.string() + ":" + std::to_string(line_no) + ": frame index above 1e12");
    const int64_t frame = o ? static_cast<int64_t>(std::llround(v[0]))
                            : static_cast<int64_t>(out.size());
    if (o && (v[0] < 0 || std::abs(v[0] - std::round(v[0])) > 1e-9))
      throw std::runtime_error(path.string() + ":" + std::to_string(line_no) +
                               ": frame index must be a non-negative integer");
    StampedPose p;
    p.utime = frame * 100000;
    Eigen::Matrix3d R;
    R << v[o + 0], v[o + 1], v[o + 2], v[o + 4], v[o + 5], v[o + 6], v[o + 8], v[o + 9], v[o + 10];
    // Re-orthonormalise: KITTI files carry 6-9 significant digits.
    p.T.linear() = Eigen::Quaterniond(R).normalized().toRotationMatrix();
    p.T.translation() = Eigen::Vector3d(v[o + 3], v[o + 7], v[o + 11]);
    out.push_back(p);
  });
  return out;
}

void writeTum(const std::filesystem::path& path, const std::vector<StampedPose>& poses) {
  AtomicFile f(path);
  auto& os = f.stream();
  std::vector<char> buf(256);
  for (const auto& p : poses) {
    const Eigen::Quaterniond q(p.T.linear());
    const auto& t = p.T.translation();
    // Seconds with microsecond resolution, printed from the integer so it is exact.
    const bool negative = p.utime < 0;
    const int64_t a = negative ? -p.utime : p.utime;
    const auto print = [&] {
      return std::snprintf(buf.data(), buf.size(),
                           "%s%" PRId64 ".%06" PRId64 " %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n",
                           negative ? "-" : "", a / kUsPerSecond, a % kUsPerSecond, t.x(), t.y(),
                           t.z(), q.x(), q.y(), q.z(), q.w());
    };
    // %f of a coordinate near 1e300 is 300 digits: grow the buffer instead of cutting the line.
    const int n = print();
    if (n >= static_cast<int>(buf.size())) {
      buf.resize(static_cast<size_t>(n) + 1);
      print();
    }
    os << buf.data();
  }
  f.commit();
}

void writeKitti(const std::filesystem::path& path, const std::vector<StampedPose>& poses) {
  AtomicFile f(path);
  auto& os = f.stream();
  char buf[512];
  for (const auto& p : poses) {
    const Eigen::Matrix<double, 3, 4> M = p.T.matrix().topRows<3>();
    std::snprintf(buf, sizeof buf, "%.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e\n",
                  M(0, 0), M(0, 1), M(0, 2), M(0, 3), M(1, 0), M(1, 1), M(1, 2), M(1, 3),
                  M(2, 0), M(2, 1), M(2, 2), M(2, 3));
    os << buf;
  }
  f.commit();
}

double pathLength(const std::vector<StampedPose>& poses) {
  double len = 0;
  for (size_t i = 1; i < poses.size(); ++i)
    len += (poses[i].T.translation() - poses[i - 1].T.translation()).norm();
  return len;
}

}  // namespace gcslam
