#include "gcslam/simulator/route.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace gcslam::sim {

namespace {

enum class Polyline { Open, Closed };

Route fromPolyline(std::vector<Eigen::Vector2d> pts, Polyline shape) {
  if (shape == Polyline::Closed) pts.push_back(pts.front());
  Route r;
  r.closed = shape == Polyline::Closed;
  // Resample every 0.25 m.
  double acc = 0;
  r.points.push_back(pts.front());
  r.s.push_back(0);
  double carry = 0;
  for (size_t i = 0; i + 1 < pts.size(); ++i) {
    const Eigen::Vector2d a = pts[i], b = pts[i + 1];
    const double len = (b - a).norm();
    double d = 0.25 - carry;
    while (d <= len) {
      r.points.push_back(a + (b - a) * (d / len));
      acc += 0.25;
      r.s.push_back(acc);
      d += 0.25;
    }
    carry = len - (d - 0.25);
  }
  if ((r.points.back() - pts.back()).norm() > 1e-9) {
    acc += (pts.back() - r.points.back()).norm();
    r.points.push_back(pts.back());
    r.s.push_back(acc);
  }
  return r;
}

double polylineLength(const std::vector<Eigen::Vector2d>& p, Polyline shape) {
  double l = 0;
  for (size_t i = 0; i + 1 < p.size(); ++i) l += (p[i + 1] - p[i]).norm();
  if (shape == Polyline::Closed) l += (p.front() - p.back()).norm();
  return l;
}

// Star-shaped closed curve x = A R(th) cos th, y = B R(th) sin th, R = 1 + w sin(k th): simple
// (never self-intersecting) while R > 0; w is chosen to reach the target length.
std::vector<Eigen::Vector2d> starLoop(double A, double B, int k, double w) {
  std::vector<Eigen::Vector2d> p;
  const int n = 8000;
  for (int i = 0; i < n; ++i) {
    // Start at th = -pi/2 (the middle of the lower side), heading east.
    const double th = -M_PI / 2 + 2 * M_PI * i / n;
    const double R = 1 + w * std::sin(k * (th + M_PI / 2));
    p.emplace_back(A * R * std::cos(th), B * R * std::sin(th));
  }
  return p;
}

std::vector<Eigen::Vector2d> meander(double X, double amp, double periods) {
  std::vector<Eigen::Vector2d> p;
  const int n = 8000;
  for (int i = 0; i <= n; ++i) {
    const double u = double(i) / n;
    p.emplace_back(-X / 2 + X * u, amp * std::sin(2 * M_PI * periods * u));
  }
  return p;
}

// The parameter in [lo, hi] whose shape is `target` long (infinite: the longest, hi). A target
// beyond the longest shape the range allows is refused rather than silently shortened (a soak or
// a benchmark would otherwise drive a shorter route than it asked for).
template <class Make>
double solveForLength(Make make, Polyline shape, double target, double lo, double hi) {
  const double longest = polylineLength(make(hi), shape);
  if (std::isfinite(target) && longest < target * 0.999)
    throw std::invalid_argument("route length " + std::to_string(static_cast<int>(target)) +
                                " m does not fit in the route's extent (at most " +
                                std::to_string(static_cast<int>(longest)) +
                                " m there): enlarge route.extent_x_m / extent_y_m (and world.size_x_m / size_y_m)");
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (polylineLength(make(mid), shape) < target) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

// Rounds the corners of a polyline with a moving average over `window_m`.
std::vector<Eigen::Vector2d> smooth(const std::vector<Eigen::Vector2d>& pts, double window_m) {
  const Route dense = fromPolyline(pts, Polyline::Open);
  const int half = static_cast<int>(window_m / 0.25 / 2);
  std::vector<Eigen::Vector2d> out;
  const int n = static_cast<int>(dense.points.size());
  for (int i = 0; i < n; ++i) {
    Eigen::Vector2d acc = Eigen::Vector2d::Zero();
    int c = 0;
    for (int j = std::max(0, i - half); j <= std::min(n - 1, i + half); ++j, ++c) acc += dense.points[j];
    out.push_back(acc / c);
  }
  return out;
}

double smoothstep5(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * x * (10 - 15 * x + 6 * x * x);
}

double wrapAngle(double a) {
  while (a > M_PI) a -= 2 * M_PI;
  while (a < -M_PI) a += 2 * M_PI;
  return a;
}

}  // namespace

Eigen::Vector2d Route::at(double q) const {
  if (points.empty()) return Eigen::Vector2d::Zero();
  if (closed) q = std::fmod(std::fmod(q, length()) + length(), length());
  q = std::clamp(q, 0.0, length());
  const auto it = std::upper_bound(s.begin(), s.end(), q);
  const size_t i = std::min<size_t>(std::max<size_t>(it - s.begin(), 1), s.size() - 1);
  const double f = (q - s[i - 1]) / std::max(1e-12, s[i] - s[i - 1]);
  return points[i - 1] + f * (points[i] - points[i - 1]);
}

double Route::heading(double q) const {
  const Eigen::Vector2d d = at(q + 1.0) - at(q - 1.0);
  return std::atan2(d.y(), d.x());
}

double Route::curvature(double q) const {
  return std::abs(wrapAngle(heading(q + 2.0) - heading(q - 2.0))) / 4.0;
}

Route makeRoute(const RouteParams& p) {
  if (!(p.length_m >= 0)) throw std::invalid_argument("route length must be positive (or 0: the longest loop that fits)");
  const bool longest = p.length_m == 0;
  if (longest && p.shape != "loop" && p.shape != "demo")
    throw std::invalid_argument("route length 0 (the longest loop that fits its extent) is for the loop and demo shapes, not '" +
                                p.shape + "'");
  if (p.shape == "loop" || p.shape == "demo") {
    const double target = longest ? std::numeric_limits<double>::infinity() : p.length_m;
    const double A = p.extent_x / 2, B = p.extent_y / 2;
    const int k = p.shape == "loop" ? 9 : 3;
    const double base = polylineLength(starLoop(A, B, k, 0), Polyline::Closed);
    if (base > target)
      throw std::invalid_argument("route extent too large for the length: an ellipse of " +
                                  std::to_string(static_cast<int>(base)) + " m");
    // Wiggles shrink the star radius to 1 - w at worst: it stays inside the extent.
    const double w = solveForLength([&](double x) { return starLoop(A / (1 + x), B / (1 + x), k, x); },
                                    Polyline::Closed, target, 0.0, 0.6);
    return fromPolyline(starLoop(A / (1 + w), B / (1 + w), k, w), Polyline::Closed);
  }
  if (p.shape == "meander") {
    const double amp = solveForLength([&](double a) { return meander(p.extent_x, a, 4.0); }, Polyline::Open,
                                      p.length_m, 0.0, p.extent_y / 2);
    return fromPolyline(meander(p.extent_x, amp, 4.0), Polyline::Open);
  }
  if (p.shape == "streets") {
    // A KITTI-like drive: around a block and back along the first street (a revisit and a
    // loop), scaled to the target length.
    const std::vector<Eigen::Vector2d> unit = {{-1.0, 0.0}, {1.0, 0.0}, {1.0, 1.0}, {0.0, 1.0},
                                               {0.0, -0.05}, {1.0, -0.05}, {1.0, -0.6}, {1.5, -0.6}};
    const double scale = solveForLength(
        [&](double sc) {
          std::vector<Eigen::Vector2d> v;
          for (const auto& u : unit) v.push_back(u * sc);
          return smooth(v, 12.0);
        },
        Polyline::Open, p.length_m, 1.0, 1000.0);
    std::vector<Eigen::Vector2d> v;
    for (const auto& u : unit) v.push_back(u * scale);
    return fromPolyline(smooth(v, 12.0), Polyline::Open);
  }
  throw std::invalid_argument("unknown route shape '" + p.shape + "' (loop, meander, streets, demo)");
}

SplineTrajectory makeTrajectory(const Route& r, const RouteParams& p, const Terrain& terrain,
                                uint32_t seed, double dt) {
  std::mt19937 rng(seed ^ 0x5eedu);
  std::uniform_real_distribution<double> ph(0, 2 * M_PI);
  const double phase = ph(rng), walk_phase = ph(rng);
  // Speed profile along the route: a slow variation between the limits, capped by the lateral
  // acceleration in turns, then by the acceleration limit forwards and backwards in distance.
  const double ds = 0.5;
  const int n = static_cast<int>(std::ceil(r.length() / ds)) + 1;
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) {
    const double s = std::min(r.length(), i * ds);
    const double var = 0.5 + 0.5 * std::sin(2 * M_PI * s / 400.0 + phase);
    double vi = p.speed_min + (p.speed_max - p.speed_min) * var;
    const double kappa = r.curvature(s);
    if (kappa > 1e-6) vi = std::min(vi, std::sqrt(p.lateral_accel_max / kappa));
    v[i] = std::max(0.3, vi);
  }
  v.front() = v.back() = 0;
  for (int i = 1; i < n; ++i) v[i] = std::min(v[i], std::sqrt(v[i - 1] * v[i - 1] + 2 * p.accel_max * ds));
  for (int i = n - 2; i >= 0; --i) v[i] = std::min(v[i], std::sqrt(v[i + 1] * v[i + 1] + 2 * p.accel_max * ds));
  // Integrate s(t) at dt.
  std::vector<double> s_of_t;
  for (double t = 0; t < p.static_start_s; t += dt) s_of_t.push_back(0);
  double s = 0;
  while (s < r.length() - 1e-3) {
    s_of_t.push_back(s);
    const int i = std::min(n - 1, static_cast<int>(s / ds));
    const double f = s / ds - i;
    const double vi = i + 1 < n ? (1 - f) * v[i] + f * v[i + 1] : v[i];
    s += std::max(vi, 0.05) * dt;
    if (s_of_t.size() > 10'000'000) throw std::runtime_error("route too long to sample");
  }
  for (double t = 0; t < p.static_end_s + 4 * dt; t += dt) s_of_t.push_back(r.length());

  std::vector<PoseSample> samples;
  double yaw_prev = r.heading(0), yaw_unwrapped = yaw_prev;
  const double deg = M_PI / 180;
  for (size_t k = 0; k < s_of_t.size(); ++k) {
    const double t = k * dt, q = s_of_t[k];
    const Eigen::Vector2d xy = r.at(q);
    const double yaw = r.heading(r.closed ? q : std::clamp(q, 1.0, r.length() - 1.0));
    yaw_unwrapped += wrapAngle(yaw - yaw_prev);
    yaw_prev = yaw;
    const Eigen::Vector2d fwd(std::cos(yaw), std::sin(yaw)), left(-fwd.y(), fwd.x());
    const Eigen::Vector2d g = terrain.gradient(xy.x(), xy.y());
    PoseSample smp;
    smp.t = t;
    // The platform sits on the terrain: climbing is nose up (negative pitch about y), a slope
    // rising to the left lifts the left side (positive roll).
    smp.ypr = Eigen::Vector3d(yaw_unwrapped, -std::atan(g.dot(fwd)), std::atan(g.dot(left)));
    Eigen::Vector3d pos(xy.x(), xy.y(), terrain.height(xy.x(), xy.y()) + p.body_height);
    if (p.walking) {
      // Walking motion fades in and out with the speed so that both ends are still.
      const double moving = smoothstep5(std::min(1.0, (t - p.static_start_s) / 2.0)) *
                            smoothstep5(std::min(1.0, (r.length() - q) / 2.0));
      const double w = 2 * M_PI * p.step_frequency_hz * t + walk_phase;
      pos.z() += moving * p.bob_m * std::sin(w);
      pos.head<2>() += moving * p.sway_m * std::sin(w / 2) * left;
      smp.ypr[1] += moving * p.bob_pitch_deg * deg * std::sin(w + 0.5);
      smp.ypr[2] += moving * p.sway_roll_deg * deg * std::sin(w / 2 + 0.3);
      smp.ypr[0] += moving * 1.0 * deg * std::sin(w / 2);
    }
    smp.p = pos;
    samples.push_back(smp);
  }
  return SplineTrajectory(samples, dt);
}

}  // namespace gcslam::sim
