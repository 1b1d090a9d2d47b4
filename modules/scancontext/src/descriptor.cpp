#include "gcslam/scancontext/descriptor.hpp"

#include <cmath>
#include <limits>

namespace gcslam::scancontext {

namespace {
int wrap(int i, int n) { return ((i % n) + n) % n; }

/// Columns (one per sector) of a descriptor as vectors over its rings, with their norms.
struct Columns {
  std::vector<double> norm;
  explicit Columns(const Descriptor& d) : norm(static_cast<size_t>(d.sectors), 0.0) {
    for (int s = 0; s < d.sectors; ++s) {
      double n2 = 0;
      for (int r = 0; r < d.rings; ++r) n2 += double(d.at(r, s)) * d.at(r, s);
      norm[static_cast<size_t>(s)] = std::sqrt(n2);
    }
  }
};

double distanceWith(const Descriptor& q, const Columns& cq, const Descriptor& c, const Columns& cc, int shift) {
  double sum = 0;
  int used = 0;
  for (int j = 0; j < q.sectors; ++j) {
    const int k = wrap(j + shift, c.sectors);
    const double nq = cq.norm[static_cast<size_t>(j)], nc = cc.norm[static_cast<size_t>(k)];
    if (nq == 0 || nc == 0) continue;
    double dot = 0;
    for (int r = 0; r < q.rings; ++r) dot += double(q.at(r, j)) * c.at(r, k);
    sum += 1.0 - dot / (nq * nc);
    ++used;
  }
  return used == 0 ? 1.0 : sum / used;
}
}  // namespace

Eigen::VectorXf Descriptor::ringKey() const {
  Eigen::VectorXf k = Eigen::VectorXf::Zero(rings);
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < sectors; ++s) k[r] += at(r, s);
    k[r] /= static_cast<float>(sectors);
  }
  return k;
}

Eigen::VectorXf Descriptor::sectorKey() const {
  Eigen::VectorXf k = Eigen::VectorXf::Zero(sectors);
  for (int s = 0; s < sectors; ++s) {
    for (int r = 0; r < rings; ++r) k[s] += at(r, s);
    k[s] /= static_cast<float>(rings);
  }
  return k;
}

Eigen::Matrix3d levellingRotation(const Eigen::Matrix3d& R_world_body) {
  // R_world_body = Rz(yaw) Ry(pitch) Rx(roll); the levelled frame keeps Ry Rx.
  const double yaw = std::atan2(R_world_body(1, 0), R_world_body(0, 0));
  return Eigen::AngleAxisd(-yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R_world_body;
}

Descriptor makeDescriptor(const std::vector<Eigen::Vector3f>& cloud_body, const Eigen::Matrix3d& R_level_body,
                          const DescriptorParams& p) {
  Descriptor d;
  d.rings = p.rings;
  d.sectors = p.sectors;
  d.cells.assign(static_cast<size_t>(p.rings * p.sectors), 0.0f);
  const Eigen::Matrix3f R = R_level_body.cast<float>();
  const double ring_width = p.max_range_m / p.rings, sector_width = 2 * M_PI / p.sectors;
  for (const auto& pb : cloud_body) {
    if (!pb.allFinite()) continue;
    const Eigen::Vector3f q = R * pb;
    const double range = std::hypot(double(q.x()), double(q.y()));
    if (range >= p.max_range_m || range <= 0) continue;
    double azimuth = std::atan2(double(q.y()), double(q.x()));
    if (azimuth < 0) azimuth += 2 * M_PI;
    const int ring = std::min(p.rings - 1, static_cast<int>(range / ring_width));
    const int sector = std::min(p.sectors - 1, static_cast<int>(azimuth / sector_width));
    float& cell = d.cells[static_cast<size_t>(ring * p.sectors + sector)];
    cell = std::max(cell, static_cast<float>(q.z() + p.sensor_height_m));
  }
  return d;
}

Alignment align(const Descriptor& query, const Descriptor& candidate, int search_radius) {
  const int n = query.sectors;
  const Columns cq(query), cc(candidate);
  int centre = 0, radius = n / 2;
  if (search_radius >= 0) {
    // The fast initial shift: the one that best aligns the sector keys (L2).
    const Eigen::VectorXf kq = query.sectorKey(), kc = candidate.sectorKey();
    double best = std::numeric_limits<double>::infinity();
    for (int s = 0; s < n; ++s) {
      double e = 0;
      for (int j = 0; j < n; ++j) e += double(kq[j] - kc[wrap(j + s, n)]) * (kq[j] - kc[wrap(j + s, n)]);
      if (e < best) best = e, centre = s;
    }
    radius = std::min(search_radius, n / 2);
  }
  Alignment a;
  a.distance = std::numeric_limits<double>::infinity();
  for (int o = -radius; o <= radius; ++o) {
    const int s = wrap(centre + o, n);
    if (search_radius < 0 && o == radius && n % 2 == 0 && radius > 0) continue;  // -n/2 == +n/2
    const double d = distanceWith(query, cq, candidate, cc, s);
    if (d < a.distance) a.distance = d, a.shift = s;
  }
  // Query column j (azimuth j w in its frame) sees what the candidate sees at (j + shift) w:
  // a direction at azimuth a in the query frame is at a + shift w in the candidate's, so the
  // query frame is yawed by +shift w in the candidate's.
  const int signed_shift = a.shift > n / 2 ? a.shift - n : a.shift;
  a.yaw_rad = signed_shift * 2 * M_PI / n;
  return a;
}

}  // namespace gcslam::scancontext
