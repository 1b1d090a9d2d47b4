#include "gcslam/eval/metrics.hpp"

#include <Eigen/SVD>

#include <algorithm>
#include <map>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "gcslam/common/se3.hpp"

namespace gcslam::eval {

Align parseAlign(const std::string& text) {
  if (text == "se3") return Align::SE3;
  if (text == "sim3") return Align::Sim3;
  if (text == "origin") return Align::Origin;
  if (text == "origin-yaw") return Align::OriginYaw;
  if (text == "none") return Align::None;
  throw std::invalid_argument("unknown alignment '" + text + "' (se3, sim3, origin, origin-yaw, none)");
}

const char* toString(Align a) {
  switch (a) {
    case Align::SE3: return "se3";
    case Align::Sim3: return "sim3";
    case Align::Origin: return "origin";
    case Align::OriginYaw: return "origin-yaw";
    case Align::None: return "none";
  }
  return "?";
}

Stats statsOf(std::vector<double> values) {
  Stats s;
  s.n = static_cast<int64_t>(values.size());
  if (values.empty()) return s;
  const double n = static_cast<double>(values.size());
  double sum = 0, sq = 0;
  for (double x : values) {
    sum += x;
    sq += x * x;
  }
  s.mean = sum / n;
  s.rmse = std::sqrt(sq / n);
  double var = 0;
  for (double x : values) var += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(var / n);
  std::sort(values.begin(), values.end());
  s.min = values.front();
  s.max = values.back();
  const size_t mid = values.size() / 2;
  s.median = values.size() % 2 ? values[mid] : 0.5 * (values[mid - 1] + values[mid]);
  return s;
}

Eigen::Isometry3d Sim3::apply(const Eigen::Isometry3d& T) const {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = R * T.linear();
  out.translation() = s * R * T.translation() + t;
  return out;
}

Sim3 umeyama(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to,
             bool with_scale) {
  if (from.size() != to.size()) throw std::invalid_argument("umeyama: sizes differ");
  if (from.size() < 3) throw std::invalid_argument("umeyama: need at least 3 matched poses");
  const double n = static_cast<double>(from.size());
  Eigen::Vector3d mx = Eigen::Vector3d::Zero(), my = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < from.size(); ++i) {
    mx += from[i];
    my += to[i];
  }
  mx /= n;
  my /= n;
  // Umeyama (1991), eqs. (36)-(42): sigma_x^2, Sigma_xy = 1/n sum (y - my)(x - mx)^T.
  double sigma_x = 0;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < from.size(); ++i) {
    const Eigen::Vector3d dx = from[i] - mx, dy = to[i] - my;
    sigma_x += dx.squaredNorm();
    cov += dy * dx.transpose();
  }
  sigma_x /= n;
  cov /= n;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  Sim3 a;
  a.R = svd.matrixU() * S * svd.matrixV().transpose();
  a.s = with_scale && sigma_x > 0 ? (svd.singularValues().asDiagonal() * S).trace() / sigma_x : 1.0;
  a.t = my - a.s * a.R * mx;
  return a;
}

Matched associateByTime(const std::vector<StampedPose>& gt, const std::vector<StampedPose>& est,
                        double max_dt_s) {
  // Both sorted by time: for each estimate the nearest ground truth, taken once.
  std::vector<StampedPose> g = gt, e = est;
  auto by_time = [](const StampedPose& a, const StampedPose& b) { return a.utime < b.utime; };
  std::sort(g.begin(), g.end(), by_time);
  std::sort(e.begin(), e.end(), by_time);
  const int64_t max_dt = static_cast<int64_t>(std::llround(max_dt_s * 1e6));
  Matched m;
  std::vector<bool> used(g.size(), false);
  size_t j = 0;
  for (const auto& pe : e) {
    while (j + 1 < g.size() && g[j + 1].utime <= pe.utime) ++j;
    size_t best = j;
    if (j + 1 < g.size() &&
        std::llabs(g[j + 1].utime - pe.utime) < std::llabs(g[j].utime - pe.utime))
      best = j + 1;
    if (g.empty() || used[best] || std::llabs(g[best].utime - pe.utime) > max_dt) continue;
    used[best] = true;
    m.gt.push_back(g[best]);
    m.est.push_back(pe);
  }
  return m;
}

Matched associateByIndex(const std::vector<StampedPose>& gt, const std::vector<StampedPose>& est) {
  const size_t n = std::min(gt.size(), est.size());
  return Matched{{gt.begin(), gt.begin() + n}, {est.begin(), est.begin() + n}};
}

Sim3 alignment(const Matched& m, Align mode) {
  if (m.gt.empty()) throw std::invalid_argument("no matched poses to align");
  switch (mode) {
    case Align::None: return {};
    case Align::Origin: {
      // T = T_gt(0) T_est(0)^-1, as evo's --align_origin.
      const Eigen::Isometry3d T = m.gt.front().T * m.est.front().T.inverse();
      Sim3 a;
      a.R = T.linear();
      a.t = T.translation();
      return a;
    }
    case Align::OriginYaw: {
      // Position and yaw of the first pose only: both frames are gravity-aligned (z up), so
      // only those are arbitrary, and the estimate's own tilt stays in the comparison (the
      // 4-DoF alignment of visual-inertial odometry; Zhang and Scaramuzza, IROS 2018).
      auto yaw = [](const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); };
      Sim3 a;
      a.R = Eigen::AngleAxisd(yaw(m.gt.front().T) - yaw(m.est.front().T), Eigen::Vector3d::UnitZ()).toRotationMatrix();
      a.t = m.gt.front().T.translation() - a.R * m.est.front().T.translation();
      return a;
    }
    case Align::SE3:
    case Align::Sim3: {
      std::vector<Eigen::Vector3d> from, to;
      for (size_t i = 0; i < m.gt.size(); ++i) {
        from.push_back(m.est[i].T.translation());
        to.push_back(m.gt[i].T.translation());
      }
      return umeyama(from, to, mode == Align::Sim3);
    }
  }
  return {};
}

Matched applyToEstimate(const Matched& m, const Sim3& a) {
  Matched out = m;
  for (auto& p : out.est) p.T = a.apply(p.T);
  return out;
}

AteResult ate(const Matched& aligned) {
  AteResult r;
  for (size_t i = 0; i < aligned.gt.size(); ++i)
    r.errors.push_back((aligned.est[i].T.translation() - aligned.gt[i].T.translation()).norm());
  r.stats = statsOf(r.errors);
  return r;
}

namespace {
constexpr double kMinRpeDistanceM = 0.05;  // [m] pairs that moved less carry no percentage
std::vector<double> cumulativeDistance(const std::vector<StampedPose>& p) {
  std::vector<double> d(p.size(), 0.0);
  for (size_t i = 1; i < p.size(); ++i)
    d[i] = d[i - 1] + (p[i].T.translation() - p[i - 1].T.translation()).norm();
  return d;
}
}  // namespace

RpeResult rpe(const Matched& aligned, const RpeOptions& o) {
  if (o.delta <= 0) throw std::invalid_argument("RPE delta must be positive");
  RpeResult r;
  r.delta = o.delta;
  r.unit = o.unit;
  std::vector<size_t> ids;
  if (o.unit == DeltaUnit::Frames) {
    const size_t step = static_cast<size_t>(std::max(1.0, std::round(o.delta)));
    for (size_t i = 0; i < aligned.gt.size(); i += step) ids.push_back(i);
  } else {
    // evo's filter_pairs_by_path: the next id once the ground-truth path has grown by delta.
    if (!aligned.gt.empty()) ids.push_back(0);
    double travelled = 0;
    for (size_t i = 1; i < aligned.gt.size(); ++i) {
      travelled += (aligned.gt[i].T.translation() - aligned.gt[i - 1].T.translation()).norm();
      if (travelled >= o.delta) {
        ids.push_back(i);
        travelled = 0;
      }
    }
  }
  std::vector<double> tm, tp, rd;
  for (size_t k = 0; k + 1 < ids.size(); ++k) {
    const size_t i = ids[k], j = ids[k + 1];
    const Eigen::Isometry3d d_gt = aligned.gt[i].T.inverse() * aligned.gt[j].T;
    const Eigen::Isometry3d d_est = aligned.est[i].T.inverse() * aligned.est[j].T;
    const Eigen::Isometry3d e = d_gt.inverse() * d_est;
    tm.push_back(e.translation().norm());
    // The percentage only where the pair moved: standing still, any error is "infinite %".
    const double dist = d_gt.translation().norm();
    if (dist >= kMinRpeDistanceM) tp.push_back(100.0 * e.translation().norm() / dist);
    rd.push_back(rotationAngle(e.linear()) * 180.0 / M_PI);
  }
  r.trans_m = statsOf(tm);
  r.trans_pct = statsOf(tp);
  r.rot_deg = statsOf(rd);
  return r;
}

std::vector<double> kittiDefaultLengths() { return {100, 200, 300, 400, 500, 600, 700, 800}; }

KittiResult kittiMetric(const Matched& m, const std::vector<double>& lengths, int step) {
  return kittiMetric(m.gt, m, lengths, step);
}

KittiResult kittiMetric(const std::vector<StampedPose>& gt, const Matched& m,
                        const std::vector<double>& lengths, int step) {
  // The KITTI odometry devkit (evaluate_odometry.cpp): trajectoryDistances on the ground truth,
  // lastFrameFromSegmentLength, pose_error = inv(delta_result) * delta_gt, rotation error
  // acos(clamp((trace - 1) / 2)), translation error |t|, both divided by the segment length,
  // then averaged over all segments.
  KittiResult r;
  r.lengths = lengths;
  std::map<int64_t, const Eigen::Isometry3d*> est_at;  // ground-truth time -> estimate
  for (size_t i = 0; i < m.gt.size(); ++i) est_at[m.gt[i].utime] = &m.est[i].T;
  const std::vector<double> dist = cumulativeDistance(gt);
  double t_sum = 0, r_sum = 0;
  r.t_rel_pct_by_length.assign(lengths.size(), 0);
  r.r_rel_by_length.assign(lengths.size(), 0);
  r.segments_by_length.assign(lengths.size(), 0);
  std::vector<double> t_len(lengths.size(), 0), r_len(lengths.size(), 0);
  for (size_t first = 0; first < gt.size(); first += static_cast<size_t>(step)) {
    const auto e_first = est_at.find(gt[first].utime);
    for (size_t li = 0; li < lengths.size(); ++li) {
      size_t last = gt.size();
      for (size_t i = first; i < dist.size(); ++i)
        if (dist[i] > dist[first] + lengths[li]) {
          last = i;
          break;
        }
      if (last == gt.size() || e_first == est_at.end()) continue;
      const auto e_last = est_at.find(gt[last].utime);
      if (e_last == est_at.end()) continue;
      const Eigen::Isometry3d d_gt = gt[first].T.inverse() * gt[last].T;
      const Eigen::Isometry3d d_est = e_first->second->inverse() * *e_last->second;
      const Eigen::Isometry3d e = d_est.inverse() * d_gt;
      const Eigen::Matrix3d& R = e.linear();
      const double d = 0.5 * (R(0, 0) + R(1, 1) + R(2, 2) - 1.0);
      const double r_err = std::acos(std::max(std::min(d, 1.0), -1.0));
      const double t_err = e.translation().norm();
      t_sum += t_err / lengths[li];
      r_sum += r_err / lengths[li];
      t_len[li] += t_err / lengths[li];
      r_len[li] += r_err / lengths[li];
      ++r.segments;
      ++r.segments_by_length[li];
    }
  }
  if (r.segments > 0) {
    r.t_rel_pct = 100.0 * t_sum / r.segments;
    r.r_rel_deg_per_100m = 100.0 * (r_sum / r.segments) * 180.0 / M_PI;
  }
  for (size_t li = 0; li < lengths.size(); ++li)
    if (r.segments_by_length[li] > 0) {
      r.t_rel_pct_by_length[li] = 100.0 * t_len[li] / r.segments_by_length[li];
      r.r_rel_by_length[li] = 100.0 * r_len[li] / r.segments_by_length[li] * 180.0 / M_PI;
    }
  return r;
}

// A route whose ground truth ends within this of its start (horizontally) is closed, and a
// closed route whose estimate ends more than the paper's "unusable" height apart is warped.
constexpr double kClosedRouteWithinM = 5.0;
constexpr double kWarpedAboveM = 2.0;

VerticalResult vertical(const Matched& aligned) {
  VerticalResult v;
  std::vector<double> e;
  for (size_t i = 0; i < aligned.gt.size(); ++i)
    e.push_back(std::abs(aligned.est[i].T.translation().z() - aligned.gt[i].T.translation().z()));
  v.abs_err = statsOf(e);
  if (aligned.gt.empty()) return v;
  v.start_end_height_m = aligned.est.back().T.translation().z() - aligned.est.front().T.translation().z();
  v.gt_start_end_height_m = aligned.gt.back().T.translation().z() - aligned.gt.front().T.translation().z();
  const Eigen::Vector3d d = aligned.gt.back().T.translation() - aligned.gt.front().T.translation();
  v.closed_route = d.head<2>().norm() < kClosedRouteWithinM;
  v.warped = v.closed_route && std::abs(v.start_end_height_m) > kWarpedAboveM;
  return v;
}

double pathLength(const Matched& m) {
  const auto d = cumulativeDistance(m.gt);
  return d.empty() ? 0 : d.back();
}

}  // namespace gcslam::eval
