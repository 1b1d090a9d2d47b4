#pragma once
// The Scan Context descriptor (Kim and Kim, IROS 2018; docs ../shared/ALGORITHMS.md): a polar
// grid of the cloud seen from above in a gravity-levelled frame, each cell the highest point in
// it; the ring key (rotation invariant) for the search, the sector key for a first yaw guess,
// and the column-shift cosine distance between two descriptors.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace gcslam::scancontext {

struct DescriptorParams {
  int rings = 20;               ///< radial bins
  int sectors = 60;             ///< angular bins (6 deg each)
  double max_range_m = 80.0;    ///< [m] horizontal range of the outermost ring
  /// [m] added to every point's height above the body origin: the body's height above the
  /// ground plus a margin (about 0.3 m), so that the ground is just positive (an empty cell is
  /// 0). Much more makes every column alike (all offset by the same constant) and the cosine
  /// distance less discriminative. 1.2: an IMU 0.9 m up in a car (KITTI: 0.93 m).
  double sensor_height_m = 1.2;
};

/// rings x sectors cells, row-major (ring r, sector s at r * sectors + s), ring 0 innermost,
/// sector s covering azimuths [s, s + 1) x 2 pi / sectors counter-clockwise from the levelled x.
struct Descriptor {
  int rings = 0, sectors = 0;
  std::vector<float> cells;  ///< [m] max(z + sensor_height) in the cell, 0 if empty

  float at(int ring, int sector) const { return cells[static_cast<size_t>(ring * sectors + sector)]; }
  /// Per-ring mean of the cells (invariant to yaw): the k-d tree's key.
  Eigen::VectorXf ringKey() const;
  /// Per-sector mean of the cells: shifts with yaw, for the first guess of the shift.
  Eigen::VectorXf sectorKey() const;
};

/// The rotation that levels the body: R_level_body = R(roll, pitch) of R_world_body with its
/// yaw removed (ZYX Euler angles), so that level z is the world's up and level x the body's
/// heading.
Eigen::Matrix3d levellingRotation(const Eigen::Matrix3d& R_world_body);

/// The descriptor of a body-frame cloud, its points rotated into the levelled frame first.
Descriptor makeDescriptor(const std::vector<Eigen::Vector3f>& cloud_body, const Eigen::Matrix3d& R_level_body,
                          const DescriptorParams& p);

struct Alignment {
  double distance = 1.0;  ///< column-shift cosine distance in [0, 1] (0 identical); 1 when nothing overlaps
  int shift = 0;          ///< columns: query column j matches candidate column (j + shift) mod sectors
  /// [rad] yaw of the query's levelled frame in the candidate's: R_cand_query ~ Rz(yaw), in (-pi, pi]
  double yaw_rad = 0;
};

/// `d = min_s 1/N' sum_j (1 - cos(q_j, c_(j+s)))` over the N' columns non-empty in both.
/// `search_radius` < 0 tries every shift; otherwise only those within it of the shift that best
/// aligns the sector keys (the fast initial shift).
Alignment align(const Descriptor& query, const Descriptor& candidate, int search_radius = 3);

}  // namespace gcslam::scancontext
