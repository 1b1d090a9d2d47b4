#include "gcslam/scancontext/verify.hpp"

#include <pcl/common/io.h>
#include <pcl/features/normal_3d.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>
#include <pcl/registration/gicp.h>
#include <pcl/registration/icp.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

#include "icp.hpp"

namespace gcslam::scancontext {

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;
using NCloud = pcl::PointCloud<pcl::PointNormal>;
using Points = std::vector<Eigen::Vector3f>;

constexpr double kTransformationEpsilon = 1e-10;  ///< PCL's convergence: squared step of the transform
constexpr double kMaxSigmaM = 1.0;               ///< [m] a loop vaguer than this is degenerate
constexpr double kMaxSigmaRad = 0.1;             ///< [rad]
constexpr int kMinStructurePoints = 50;          ///< on walls, trunks, poles: below, nothing to check
constexpr size_t kMinPoints = 100;
constexpr int kPclNormalNeighbours = 10;

Cloud::Ptr toPcl(const Points& pts) {
  Cloud::Ptr c(new Cloud);
  c->reserve(pts.size());
  for (const auto& p : pts)
    if (p.allFinite()) c->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  return c;
}

Points fromPcl(const Cloud& c) {
  Points out;
  out.reserve(c.size());
  for (const auto& p : c) out.emplace_back(p.x, p.y, p.z);
  return out;
}

Cloud::Ptr downsample(const Cloud::Ptr& in, double voxel_m) {
  Cloud::Ptr out(new Cloud);
  pcl::VoxelGrid<pcl::PointXYZ> grid;
  grid.setInputCloud(in);
  const auto leaf = static_cast<float>(voxel_m);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.filter(*out);
  return out;
}

/// Downsampled at `*voxel_m`, or coarser until at most `budget` points remain; `*voxel_m` is
/// the voxel used. A surface's points go as 1 / voxel^2: each retry scales the voxel by the
/// square root of the excess (and 5 % more), so one retry usually does.
Cloud::Ptr downsampleToBudget(const Cloud::Ptr& in, double* voxel_m, int budget) {
  constexpr int kMaxRetries = 5;
  Cloud::Ptr out = downsample(in, *voxel_m);
  for (int i = 0; i < kMaxRetries && out->size() > static_cast<size_t>(budget); ++i) {
    *voxel_m *= 1.05 * std::sqrt(static_cast<double>(out->size()) / budget);
    out = downsample(in, *voxel_m);
  }
  return out;
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}

/// PCL's generalized ICP (plane-to-plane, Segal et al. 2009) from T; false if it did not converge.
bool registerPclGicp(const Cloud::Ptr& from, const Cloud::Ptr& to, double max_distance, int iterations,
                     Eigen::Isometry3d* T) {
  pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> gicp;
  gicp.setInputSource(to);
  gicp.setInputTarget(from);
  gicp.setMaxCorrespondenceDistance(max_distance);
  gicp.setMaximumIterations(iterations);
  gicp.setTransformationEpsilon(kTransformationEpsilon);
  Cloud aligned;
  gicp.align(aligned, T->matrix().cast<float>());
  if (!gicp.hasConverged()) return false;
  T->matrix() = gicp.getFinalTransformation().cast<double>();
  return true;
}

NCloud::Ptr withPclNormals(const Cloud::Ptr& c) {
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  pcl::PointCloud<pcl::Normal> normals;
  ne.setInputCloud(c);
  ne.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  ne.setKSearch(kPclNormalNeighbours);
  ne.compute(normals);
  NCloud all;
  pcl::concatenateFields(*c, normals, all);
  NCloud::Ptr kept(new NCloud);  // a point whose neighbourhood gave no plane cannot take part
  for (const auto& p : all)
    if (std::isfinite(p.normal_x) && std::isfinite(p.normal_y) && std::isfinite(p.normal_z)) kept->push_back(p);
  return kept;
}

/// PCL's point-to-plane ICP (linear least squares on the older submap's normals) from T.
bool registerPclPointToPlane(const Cloud::Ptr& from, const Cloud::Ptr& to, double max_distance, int iterations,
                             Eigen::Isometry3d* T) {
  pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
  icp.setInputSource(withPclNormals(to));
  icp.setInputTarget(withPclNormals(from));
  icp.setMaxCorrespondenceDistance(max_distance);
  icp.setMaximumIterations(iterations);
  icp.setTransformationEpsilon(kTransformationEpsilon);
  NCloud aligned;
  icp.align(aligned, T->matrix().cast<float>());
  if (!icp.hasConverged()) return false;
  T->matrix() = icp.getFinalTransformation().cast<double>();
  return true;
}

/// One registration stage with the configured method; ours uses `from_surface` when given (the
/// fine stage's, made once for the checks too), else makes one of `from`.
bool registerStage(const VerifyParams& p, const Cloud::Ptr& from, const Cloud::Ptr& to, const icp::Surface* from_surface,
                   double max_distance, Eigen::Isometry3d* T) {
  if (p.method == "pcl_gicp") return registerPclGicp(from, to, max_distance, p.max_iterations, T);
  if (p.method == "pcl_point_to_plane") return registerPclPointToPlane(from, to, max_distance, p.max_iterations, T);
  std::optional<icp::Surface> own;
  if (!from_surface) from_surface = &own.emplace(fromPcl(*from));
  return icp::align(*from_surface, fromPcl(*to), max_distance, p.max_iterations, T).converged;
}

/// What the final alignment says, from one pass over the newer submap's points against the
/// older's nearest points and their normals. Point-to-plane: sparse rings seen from two places
/// do not sample the same points of a surface, so point-to-point distances measure the sampling
/// more than the alignment. "Structure" excludes the ground and roofs (normals within 45 deg of
/// the vertical): a flat ground overlaps anywhere, so only walls, trunks, poles, cars and
/// foliage say it is the same place. A structure point overlaps when it lies within
/// overlap_radius_m of the older submap's surface or within one fine voxel of one of its
/// points (a canopy is no plane: seen again, its points are near, not on a surface).
struct Score {
  double fitness_m2 = std::numeric_limits<double>::infinity();  ///< mean squared point-to-plane distance of the inliers
  int structure = 0, structure_overlapping = 0;
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();  ///< point-to-plane Hessian
  double sum_r2 = 0;
  int used = 0;  ///< correspondences in H
};

Score score(const icp::Surface& from, const icp::Surface& to, const Eigen::Isometry3d& T, double voxel_m,
            const VerifyParams& p) {
  constexpr float kHorizontalNz = 0.7071f;
  Score s;
  const Eigen::Matrix3d R = T.linear();
  double sum_inliers = 0;
  int inliers = 0;
  for (size_t k = 0; k < to.points().size(); ++k) {
    const Eigen::Vector3d pt = to.points()[k].cast<double>();
    const Eigen::Vector3d pw = T * pt;
    const Eigen::Vector3f& n_to = to.normals()[k];
    const bool structure = n_to.squaredNorm() > 0 && std::abs(n_to.z()) < kHorizontalNz;
    s.structure += structure ? 1 : 0;
    size_t i;
    float d2;
    if (!from.nearest(pw.cast<float>(), &i, &d2) || d2 > p.inlier_radius_m * p.inlier_radius_m) continue;
    const Eigen::Vector3d n = from.normals()[i].cast<double>();
    if (n.squaredNorm() == 0) {
      if (structure && d2 <= voxel_m * voxel_m) ++s.structure_overlapping;
      continue;
    }
    const double r = n.dot(pw - from.points()[i].cast<double>());
    sum_inliers += r * r;
    ++inliers;
    if (d2 > p.max_distance_m * p.max_distance_m) continue;
    // Near the older submap's surface, or (foliage has no plane) within a voxel of its points.
    if (structure && (std::abs(r) <= p.overlap_radius_m || d2 <= voxel_m * voxel_m)) ++s.structure_overlapping;
    Eigen::Matrix<double, 6, 1> J;  // as in icp::align
    J << n, pt.cross(R.transpose() * n);
    s.H += J * J.transpose();
    s.sum_r2 += r * r;
    ++s.used;
  }
  if (inliers > 0) s.fitness_m2 = sum_inliers / inliers;
  return s;
}

/// Covariance of T_from_to: the residuals' own variance times the inverse Hessian (Censi's
/// approximation), with the floors added.
bool covarianceOf(const Score& s, const VerifyParams& p, Eigen::Matrix<double, 6, 6>* cov) {
  if (s.used < 12) return false;
  const double sigma2 = s.sum_r2 / (s.used - 6);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(s.H);
  if (!(es.eigenvalues().minCoeff() > 0)) return false;
  *cov = sigma2 * es.eigenvectors() * es.eigenvalues().cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
  for (int i = 0; i < 3; ++i) (*cov)(i, i) += p.sigma_floor_m * p.sigma_floor_m;
  for (int i = 3; i < 6; ++i) (*cov)(i, i) += p.sigma_floor_rad * p.sigma_floor_rad;
  return cov->allFinite();
}

}  // namespace

std::vector<Eigen::Vector3f> voxelDownsample(const std::vector<Eigen::Vector3f>& cloud, double voxel_m) {
  return fromPcl(*downsample(toPcl(cloud), voxel_m));
}

Verification verify(const std::vector<Eigen::Vector3f>& from_cloud, const std::vector<Eigen::Vector3f>& to_cloud,
                    const Eigen::Isometry3d& T_from_to_guess, const VerifyParams& p) {
  const auto t0 = std::chrono::steady_clock::now();
  Verification v;
  auto done = [&](std::string reason) {
    v.reason = std::move(reason);
    v.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return v;
  };
  const Cloud::Ptr from = toPcl(from_cloud), to = toPcl(to_cloud);
  double from_voxel = p.voxel_m, to_voxel = p.voxel_m;
  const Cloud::Ptr from_fine = downsampleToBudget(from, &from_voxel, p.max_points);
  const Cloud::Ptr to_fine = downsampleToBudget(to, &to_voxel, p.max_points);
  v.points_from = static_cast<int>(from_fine->size());
  v.points_to = static_cast<int>(to_fine->size());
  if (from_fine->size() < kMinPoints || to_fine->size() < kMinPoints) return done("too few points");
  // Normals and trees of the fine submaps serve the registration and the checks after it.
  const icp::Surface from_surface(fromPcl(*from_fine)), to_surface(fromPcl(*to_fine));

  // Coarse: large correspondences absorb the guess's error (a descriptor's yaw is only good to
  // a sector, a drifted pose to metres); fine: the final alignment. The coarse submaps come
  // from the fine ones, at least twice their voxel.
  const double coarse_voxel = std::max(p.coarse_voxel_m, 2 * std::max(from_voxel, to_voxel));
  Eigen::Isometry3d T = T_from_to_guess;
  if (!registerStage(p, downsample(from_fine, coarse_voxel), downsample(to_fine, coarse_voxel), nullptr,
                     p.coarse_max_distance_m, &T) ||
      !registerStage(p, from_fine, to_fine, &from_surface, p.max_distance_m, &T))
    return done("registration did not converge");
  v.converged = true;
  T.linear() = Eigen::Quaterniond(T.linear()).normalized().toRotationMatrix();
  v.T_from_to = T;

  const Score sc = score(from_surface, to_surface, T, std::max(from_voxel, to_voxel), p);
  v.fitness_m2 = sc.fitness_m2;
  v.structure_points = sc.structure;
  v.overlap = sc.structure > 0 ? static_cast<double>(sc.structure_overlapping) / sc.structure : 0.0;
  if (!(v.fitness_m2 <= p.max_fitness_m2))
    return done("inlier fitness " + fmt(v.fitness_m2) + " m^2 above " + fmt(p.max_fitness_m2));
  if (sc.structure < kMinStructurePoints)
    return done("too little structure to verify against (" + std::to_string(sc.structure) + " points)");
  if (!(v.overlap >= p.min_overlap)) return done("overlap " + fmt(v.overlap) + " below " + fmt(p.min_overlap));
  Eigen::Matrix<double, 6, 6> cov;
  if (!covarianceOf(sc, p, &cov)) return done("degenerate geometry (singular Hessian)");
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> et(cov.topLeftCorner<3, 3>()), er(cov.bottomRightCorner<3, 3>());
  if (std::sqrt(et.eigenvalues().maxCoeff()) > kMaxSigmaM || std::sqrt(er.eigenvalues().maxCoeff()) > kMaxSigmaRad)
    return done("degenerate geometry (sigma " + fmt(std::sqrt(et.eigenvalues().maxCoeff())) + " m, " +
                fmt(std::sqrt(er.eigenvalues().maxCoeff())) + " rad)");
  v.covariance = cov;
  v.accepted = true;
  return done("");
}

}  // namespace gcslam::scancontext
