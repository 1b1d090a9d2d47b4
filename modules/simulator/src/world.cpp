#include "gcslam/simulator/world.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <limits>
#include <unordered_map>

namespace gcslam::sim {

double Terrain::height(double x, double y) const {
  double h = base;
  for (const auto& w : waves)
    h += w.amplitude *
         std::sin(2 * M_PI * (x * std::cos(w.direction) + y * std::sin(w.direction)) / w.wavelength +
                  w.phase);
  return h;
}

Eigen::Vector2d Terrain::gradient(double x, double y) const {
  Eigen::Vector2d g = Eigen::Vector2d::Zero();
  for (const auto& w : waves) {
    const double k = 2 * M_PI / w.wavelength;
    const double c = w.amplitude * k *
                     std::cos(k * (x * std::cos(w.direction) + y * std::sin(w.direction)) + w.phase);
    g += c * Eigen::Vector2d(std::cos(w.direction), std::sin(w.direction));
  }
  return g;
}

Terrain Terrain::random(std::mt19937& rng, double hill_amplitude, double hill_wavelength, double bump_amplitude,
                        double bump_wavelength) {
  std::uniform_real_distribution<double> dir(0, M_PI), ph(0, 2 * M_PI), f(0.7, 1.3);
  Terrain t;
  // Three hill waves (the largest carries the amplitude, the others a half and a third) and
  // four bump waves.
  const double hill_share[3] = {1.0, 0.5, 0.33};
  for (double s : hill_share) t.waves.push_back({hill_amplitude * s, hill_wavelength * s * f(rng), dir(rng), ph(rng)});
  for (int i = 0; i < 4; ++i) t.waves.push_back({bump_amplitude * f(rng) * 0.5, bump_wavelength * f(rng), dir(rng), ph(rng)});
  return t;
}

double reflectance(Material m) {
  switch (m) {
    case Material::Ground: return 0.25;
    case Material::Road: return 0.12;
    case Material::Building: return 0.45;
    case Material::Trunk: return 0.3;
    case Material::Foliage: return 0.55;
    case Material::Pole: return 0.6;
    case Material::Metal: return 0.8;
    case Material::Fence: return 0.35;
    case Material::Plant: return 0.5;
  }
  return 0.3;
}

namespace {

/// Nearest distance to a polyline, through a grid of its points.
class RouteIndex {
 public:
  explicit RouteIndex(const std::vector<Eigen::Vector2d>& route, double cell = 10.0) : cell_(cell) {
    for (size_t i = 0; i + 1 < route.size(); ++i) {
      const double len = (route[i + 1] - route[i]).norm();
      const int steps = std::max(1, static_cast<int>(std::ceil(len / 0.5)));
      for (int k = 0; k < steps; ++k) add(route[i] + (route[i + 1] - route[i]) * (double(k) / steps));
    }
    if (!route.empty()) add(route.back());
  }
  double distance(const Eigen::Vector2d& q, double max_d = 50) const {
    double best = max_d;
    const int r = static_cast<int>(std::ceil(max_d / cell_));
    const auto [cx, cy] = key(q);
    for (int dx = -r; dx <= r; ++dx)
      for (int dy = -r; dy <= r; ++dy) {
        auto it = grid_.find(pack(cx + dx, cy + dy));
        if (it == grid_.end()) continue;
        for (const auto& p : it->second) best = std::min(best, (p - q).norm());
      }
    return best;
  }

 private:
  std::pair<int, int> key(const Eigen::Vector2d& p) const {
    return {static_cast<int>(std::floor(p.x() / cell_)), static_cast<int>(std::floor(p.y() / cell_))};
  }
  static int64_t pack(int x, int y) { return (static_cast<int64_t>(x) << 32) ^ static_cast<uint32_t>(y); }
  void add(const Eigen::Vector2d& p) {
    const auto [x, y] = key(p);
    grid_[pack(x, y)].push_back(p);
  }
  double cell_;
  std::unordered_map<int64_t, std::vector<Eigen::Vector2d>> grid_;
};

struct Circle {
  double x, y, r;
};

double nearestCircle(const std::vector<Circle>& cs, double x, double y) {
  double best = 1e9;
  for (const auto& c : cs) best = std::min(best, std::hypot(c.x - x, c.y - y) - c.r);
  return best;
}

struct Mesh {
  std::vector<float> v;     ///< x y z
  std::vector<uint32_t> i;  ///< triangles
  void quad(uint32_t a, uint32_t b, uint32_t c, uint32_t d) {
    i.insert(i.end(), {a, b, c, a, c, d});
  }
  uint32_t vertex(const Eigen::Vector3d& p) {
    v.insert(v.end(), {float(p.x()), float(p.y()), float(p.z())});
    return static_cast<uint32_t>(v.size() / 3 - 1);
  }
  /// An oriented box: centre (x, y) on the ground at z0, size (length, width, height), yaw.
  void box(double x, double y, double z0, double l, double w, double h, double yaw) {
    const double c = std::cos(yaw), s = std::sin(yaw);
    uint32_t idx[8];
    for (int k = 0; k < 8; ++k) {
      const double lx = (k & 1 ? 0.5 : -0.5) * l, ly = (k & 2 ? 0.5 : -0.5) * w;
      idx[k] = vertex({x + c * lx - s * ly, y + s * lx + c * ly, z0 + (k & 4 ? h : 0)});
    }
    quad(idx[0], idx[1], idx[3], idx[2]);  // bottom
    quad(idx[4], idx[6], idx[7], idx[5]);  // top
    quad(idx[0], idx[4], idx[5], idx[1]);
    quad(idx[2], idx[3], idx[7], idx[6]);
    quad(idx[0], idx[2], idx[6], idx[4]);
    quad(idx[1], idx[5], idx[7], idx[3]);
  }
  void aabb(const Eigen::Vector3d& mn, const Eigen::Vector3d& mx) {
    box(0.5 * (mn.x() + mx.x()), 0.5 * (mn.y() + mx.y()), mn.z(), mx.x() - mn.x(), mx.y() - mn.y(),
        mx.z() - mn.z(), 0);
  }
};

/// A copy of one triangle mesh, for the surface distance (Embree's point queries visit
/// triangles; its spheres and curves they do not, so those are kept in a grid of their own).
struct Shapes {
  std::vector<float> v;     ///< x y z
  std::vector<uint32_t> i;  ///< triangle corners
};

/// A sphere (a == b) or a round cone between two end points, radius linear along the axis.
struct Round {
  Eigen::Vector3f a, b;
  float ra, rb;
  float distance(const Eigen::Vector3f& p) const {
    const Eigen::Vector3f ab = b - a;
    const float t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12f), 0.0f, 1.0f);
    return std::abs((p - (a + t * ab)).norm() - (ra + t * (rb - ra)));
  }
};

/// Round primitives binned by the 2 m x 2 m columns their bounds cross.
class RoundGrid {
 public:
  static constexpr float kCell = 2.0f;
  void add(const Round& r) {
    const float rmax = std::max(r.ra, r.rb);
    const int x0 = cell(std::min(r.a.x(), r.b.x()) - rmax), x1 = cell(std::max(r.a.x(), r.b.x()) + rmax);
    const int y0 = cell(std::min(r.a.y(), r.b.y()) - rmax), y1 = cell(std::max(r.a.y(), r.b.y()) + rmax);
    const auto id = static_cast<uint32_t>(prims_.size());
    prims_.push_back(r);
    for (int x = x0; x <= x1; ++x)
      for (int y = y0; y <= y1; ++y) cells_[key(x, y)].push_back(id);
  }
  /// Nearest distance below `best` (else `best`).
  float nearest(const Eigen::Vector3f& p, float best) const {
    if (prims_.empty()) return best;
    const int x0 = cell(p.x() - best), x1 = cell(p.x() + best), y0 = cell(p.y() - best), y1 = cell(p.y() + best);
    for (int x = x0; x <= x1; ++x)
      for (int y = y0; y <= y1; ++y) {
        const auto it = cells_.find(key(x, y));
        if (it == cells_.end()) continue;
        for (uint32_t id : it->second) best = std::min(best, prims_[id].distance(p));
      }
    return best;
  }

 private:
  static int cell(float v) { return static_cast<int>(std::floor(v / kCell)); }
  static int64_t key(int x, int y) { return (static_cast<int64_t>(x) << 32) ^ static_cast<uint32_t>(y); }
  std::vector<Round> prims_;
  std::unordered_map<int64_t, std::vector<uint32_t>> cells_;
};

}  // namespace

struct World::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::map<unsigned, Material> material_of;
  std::vector<Material> material_by_id;  ///< dense copy of material_of for the hot path
  std::vector<RTCRayHit> rays;           ///< reused between casts
  std::vector<Circle> canopies, buildings;
  std::vector<Shapes> shapes_by_id;  ///< triangle meshes by geometry id (surface distance)
  RoundGrid rounds;                  ///< spheres and round cones (surface distance)

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
  void addMesh(const Mesh& m, Material mat) {
    if (m.i.empty()) return;
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                          3 * sizeof(float), m.v.size() / 3));
    std::copy(m.v.begin(), m.v.end(), v);
    auto* i = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                             3 * sizeof(uint32_t), m.i.size() / 3));
    std::copy(m.i.begin(), m.i.end(), i);
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(scene, g);
    material_of[id] = mat;
    keep(id, {m.v, m.i});
    rtcReleaseGeometry(g);
  }
  void keep(unsigned id, Shapes s) {
    if (id >= shapes_by_id.size()) shapes_by_id.resize(id + 1);
    shapes_by_id[id] = std::move(s);
  }
  /// Spheres (x y z r each) or cylinders (pairs of x y z r end points).
  enum class Round { Spheres, Cylinders };
  void addRound(const std::vector<float>& xyzr, Material mat, Round shape) {
    if (xyzr.empty()) return;
    const bool curves = shape == Round::Cylinders;
    const size_t nv = xyzr.size() / 4;
    RTCGeometry g = rtcNewGeometry(device, curves ? RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE
                                                  : RTC_GEOMETRY_TYPE_SPHERE_POINT);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4,
                                                          4 * sizeof(float), nv));
    std::copy(xyzr.begin(), xyzr.end(), v);
    if (curves) {
      auto* i = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT,
                                                               sizeof(uint32_t), nv / 2));
      for (size_t k = 0; k < nv / 2; ++k) i[k] = static_cast<uint32_t>(2 * k);
    }
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(scene, g);
    material_of[id] = mat;
    for (size_t k = 0; k < (curves ? nv / 2 : nv); ++k) {
      const float* a = &xyzr[4 * (curves ? 2 * k : k)];
      const float* b = curves ? a + 4 : a;
      rounds.add({{a[0], a[1], a[2]}, {b[0], b[1], b[2]}, a[3], b[3]});
    }
    rtcReleaseGeometry(g);
  }
};

namespace {

/// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3f closestOnTriangle(const Eigen::Vector3f& p, const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                                  const Eigen::Vector3f& c) {
  const Eigen::Vector3f ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3f bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Eigen::Vector3f cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const float denom = 1.0f / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

struct SurfaceQuery {
  const std::vector<Shapes>* shapes;
  float best;
};

/// Embree's point-query callback: the distance to one primitive, shrinking the query radius.
bool surfaceDistanceCallback(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<SurfaceQuery*>(args->userPtr);
  if (args->geomID >= q->shapes->size()) return false;
  const auto& s = (*q->shapes)[args->geomID];
  if (s.i.empty()) return false;  // not a triangle mesh
  const Eigen::Vector3f p(args->query->x, args->query->y, args->query->z);
  const size_t k = args->primID;
  const auto corner = [&](int j) { return Eigen::Map<const Eigen::Vector3f>(&s.v[3 * size_t(s.i[3 * k + j])]); };
  const float d = (closestOnTriangle(p, corner(0), corner(1), corner(2)) - p).norm();
  if (!(d < q->best)) return false;
  q->best = d;
  args->query->radius = d;
  return true;
}

}  // namespace

namespace {

/// Builds a World's geometry in a fixed order of random draws (the same seed, the same world):
/// terrain mesh, scattered buildings, trees and bushes, objects along the route, crop rows.
class WorldBuilder {
 public:
  WorldBuilder(const WorldParams& p, const std::vector<Eigen::Vector2d>& route, std::mt19937& rng,
               const Terrain& terrain)
      : p_(p), route_(route), rng_(rng), terrain_(terrain), near_(route),
        ux_(-p.size_x / 2, p.size_x / 2), uy_(-p.size_y / 2, p.size_y / 2), u01_(0, 1),
        area_ha_(p.size_x * p.size_y / 1e4) {}

  /// Terrain mesh over the whole extent.
  Mesh ground() const {
    Mesh ground;
    const int nx = static_cast<int>(std::ceil(p_.size_x / p_.grid_m)) + 1;
    const int ny = static_cast<int>(std::ceil(p_.size_y / p_.grid_m)) + 1;
    ground.v.reserve(3 * size_t(nx) * ny);
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const double x = -p_.size_x / 2 + i * p_.grid_m, y = -p_.size_y / 2 + j * p_.grid_m;
        ground.vertex({x, y, terrain_.height(x, y)});
      }
    ground.i.reserve(6 * size_t(nx) * ny);
    for (int j = 0; j + 1 < ny; ++j)
      for (int i = 0; i + 1 < nx; ++i) {
        const uint32_t a = j * nx + i;
        ground.quad(a, a + 1, a + nx + 1, a + nx);
      }
    return ground;
  }

  /// Buildings scattered over the area.
  void scatterBuildings(std::vector<Circle>& footprints) {
    const int n_buildings = static_cast<int>(std::round(p_.buildings_per_ha * area_ha_));
    for (int k = 0; k < n_buildings; ++k) {
      const double x = ux_(rng_), y = uy_(rng_), l = uni(8, 25), w = uni(8, 20), h = uni(4, 15);
      const double yaw = uni(0, M_PI);
      if (!clear(x, y, 0.5 * std::hypot(l, w))) continue;
      buildings.box(x, y, terrain_.height(x, y) - 1, l, w, h + 1, yaw);
      footprints.push_back({x, y, 0.5 * std::hypot(l, w)});
    }
  }

  /// Trees: trunk (cylinder) and a canopy of a few spheres.
  void scatterTrees(std::vector<Circle>& canopies) {
    const int n_trees = static_cast<int>(std::round(p_.trees_per_ha * area_ha_));
    for (int k = 0; k < n_trees; ++k) {
      const double x = ux_(rng_), y = uy_(rng_), crown = uni(1.5, 3.0);
      if (!clear(x, y, crown)) continue;
      const double z0 = terrain_.height(x, y), trunk_h = uni(2.0, 5.0), r = uni(0.12, 0.3);
      trunks.insert(trunks.end(), {float(x), float(y), float(z0 - 0.5), float(r), float(x), float(y),
                                   float(z0 + trunk_h + crown * 0.5), float(r * 0.7)});
      const int blobs = 3 + static_cast<int>(u01_(rng_) * 4);
      for (int b = 0; b < blobs; ++b) {
        const double a = uni(0, 2 * M_PI), d = uni(0, crown * 0.6);
        foliage.insert(foliage.end(), {float(x + d * std::cos(a)), float(y + d * std::sin(a)),
                                       float(z0 + trunk_h + crown * uni(0.6, 1.2)), float(crown * uni(0.5, 0.8))});
      }
      canopies.push_back({x, y, crown});
    }
  }

  void scatterBushes() {
    const int n_bushes = static_cast<int>(std::round(p_.bushes_per_ha * area_ha_));
    for (int k = 0; k < n_bushes; ++k) {
      const double x = ux_(rng_), y = uy_(rng_), r = uni(0.4, 1.0);
      if (!clear(x, y, r)) continue;
      foliage.insert(foliage.end(), {float(x), float(y), float(terrain_.height(x, y) + 0.6 * r), float(r)});
    }
  }

  /// Objects along the route: poles, parked cars, fences, street buildings.
  void alongRoute(std::vector<Circle>& footprints) {
    double travelled = 0;
    Next next;
    for (size_t i = 0; i + 1 < route_.size(); ++i) {
      const Eigen::Vector2d a = route_[i], b = route_[i + 1];
      const double len = (b - a).norm();
      if (len <= 0) continue;
      travelled += len;
      segmentObjects(a, (b - a) / len, travelled, next, footprints);
    }
  }

  /// Crop rows: plants every 0.4 m on rows 0.75 m apart, kept off the walked path.
  void cropRows() {
    if (!p_.crop_rows) return;
    for (double y = -p_.size_y / 2 + 2; y < p_.size_y / 2 - 2; y += 0.75)
      for (double x = -p_.size_x / 2 + 2; x < p_.size_x / 2 - 2; x += 0.4) {
        if (near_.distance({x, y}, 1.5) < 1.0) continue;
        const double r = uni(0.15, 0.35);
        plants.insert(plants.end(), {float(x + uni(-0.05, 0.05)), float(y + uni(-0.05, 0.05)),
                                     float(terrain_.height(x, y) + r * uni(0.8, 1.6)), float(r)});
      }
  }

  Mesh buildings, cars, fences;
  std::vector<float> trunks, poles, foliage, plants;  ///< x y z r records (see World::Impl::addRound)

 private:
  /// [m] along the route where the next object of each kind goes.
  struct Next {
    double pole = 0, car = 0, fence = 0, house = 0;
  };

  double uni(double a, double b) { return a + (b - a) * u01_(rng_); }
  bool clear(double x, double y, double radius) const {
    return near_.distance({x, y}, p_.clearance_m + radius + 1) > p_.clearance_m + radius;
  }

  /// The objects of one route segment from `a` along the unit direction `t`.
  void segmentObjects(const Eigen::Vector2d& a, const Eigen::Vector2d& t, double travelled, Next& next,
                      std::vector<Circle>& footprints) {
    const double pole_step = p_.poles_per_km > 0 ? 1000 / p_.poles_per_km : 1e18;
    const double car_step = p_.cars_per_km > 0 ? 1000 / p_.cars_per_km : 1e18;
    const Eigen::Vector2d n(-t.y(), t.x());
    const double yaw = std::atan2(t.y(), t.x());
    const double side = u01_(rng_) < 0.5 ? -1 : 1;
    if (travelled >= next.pole) {
      next.pole = travelled + pole_step * uni(0.7, 1.3);
      const Eigen::Vector2d q = a + n * side * uni(4, 6);
      if (near_.distance(q, 4) >= 3.5) {
        const double z0 = terrain_.height(q.x(), q.y());
        poles.insert(poles.end(), {float(q.x()), float(q.y()), float(z0 - 0.5), 0.12f, float(q.x()),
                                   float(q.y()), float(z0 + 6), 0.08f});
      }
    }
    if (travelled >= next.car) {
      next.car = travelled + car_step * uni(0.5, 1.5);
      const Eigen::Vector2d q = a + n * side * uni(3.8, 4.5);
      if (near_.distance(q, 4) >= 3.3) cars.box(q.x(), q.y(), terrain_.height(q.x(), q.y()) + 0.25, 4.5, 1.8, 1.25, yaw);
    }
    if (p_.fences && travelled >= next.fence) {
      next.fence = travelled + uni(30, 80);
      const Eigen::Vector2d q = a + n * side * uni(6, 8) + t * 5;
      if (near_.distance(q, 6) >= 5.5)
        fences.box(q.x(), q.y(), terrain_.height(q.x(), q.y()) - 0.3, 10, 0.06, 1.5, yaw);
    }
    if (p_.streets && travelled >= next.house) {
      const double l = uni(12, 30), depth = uni(10, 18), h = uni(8, 25);
      next.house = travelled + l + uni(2, 10);
      for (double sd : {-1.0, 1.0}) {
        const Eigen::Vector2d q = a + t * (l / 2) + n * sd * (uni(10, 13) + depth / 2);
        if (near_.distance(q, depth / 2 + 12) < depth / 2 + 6) continue;
        if (!clear(q.x(), q.y(), 0.5 * std::hypot(l, depth))) continue;
        buildings.box(q.x(), q.y(), terrain_.height(q.x(), q.y()) - 1, l, depth, h + 1, yaw);
        footprints.push_back({q.x(), q.y(), 0.5 * std::hypot(l, depth)});
      }
    }
  }

  const WorldParams& p_;
  const std::vector<Eigen::Vector2d>& route_;
  std::mt19937& rng_;
  const Terrain& terrain_;
  const RouteIndex near_;
  std::uniform_real_distribution<double> ux_, uy_, u01_;
  double area_ha_;
};

}  // namespace

World::World(const WorldParams& p, const std::vector<Eigen::Vector2d>& route, uint32_t seed,
             const std::vector<Box>& extra, const Terrain* terrain)
    : impl_(std::make_unique<Impl>()) {
  std::mt19937 rng(seed);
  terrain_ = terrain ? *terrain
                     : Terrain::random(rng, p.hill_amplitude, p.hill_wavelength, p.bump_amplitude,
                                       p.bump_wavelength);
  impl_->device = rtcNewDevice("threads=1");
  if (!impl_->device) throw std::runtime_error("cannot create an Embree device");
  impl_->scene = rtcNewScene(impl_->device);
  WorldBuilder b(p, route, rng, terrain_);
  impl_->addMesh(b.ground(), Material::Ground);
  b.scatterBuildings(impl_->buildings);
  b.scatterTrees(impl_->canopies);
  b.scatterBushes();
  b.alongRoute(impl_->buildings);
  b.cropRows();
  for (const auto& box : extra) {
    Mesh m;
    m.aabb(box.min, box.max);
    impl_->addMesh(m, box.material);
  }
  impl_->addMesh(b.buildings, Material::Building);
  impl_->addMesh(b.cars, Material::Metal);
  impl_->addMesh(b.fences, Material::Fence);
  using Round = Impl::Round;
  impl_->addRound(b.trunks, Material::Trunk, Round::Cylinders);
  impl_->addRound(b.poles, Material::Pole, Round::Cylinders);
  impl_->addRound(b.foliage, Material::Foliage, Round::Spheres);
  impl_->addRound(b.plants, Material::Plant, Round::Spheres);
  rtcCommitScene(impl_->scene);
  for (const auto& [id, m] : impl_->material_of) {
    if (id >= impl_->material_by_id.size()) impl_->material_by_id.resize(id + 1, Material::Ground);
    impl_->material_by_id[id] = m;
  }
}

World::~World() = default;

void World::cast(const std::vector<Eigen::Vector3f>& origins, const std::vector<Eigen::Vector3f>& dirs,
                 float max_range, std::vector<Hit>& hits) const {
  const size_t n = dirs.size();
  hits.assign(n, Hit{});
  std::vector<RTCRayHit>& rays = impl_->rays;
  rays.resize(n);
  for (size_t k = 0; k < n; ++k) {
    RTCRayHit& r = rays[k];
    const Eigen::Vector3f& o = origins.size() == 1 ? origins[0] : origins[k];
    r.ray.org_x = o.x();
    r.ray.org_y = o.y();
    r.ray.org_z = o.z();
    r.ray.dir_x = dirs[k].x();
    r.ray.dir_y = dirs[k].y();
    r.ray.dir_z = dirs[k].z();
    r.ray.tnear = 0.0f;
    r.ray.tfar = max_range;
    r.ray.mask = 0xFFFFFFFF;
    r.ray.flags = 0;
    r.ray.time = 0;
    r.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    r.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  }
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  rtcIntersect1M(impl_->scene, &ctx, rays.data(), static_cast<unsigned>(n), sizeof(RTCRayHit));
  for (size_t k = 0; k < n; ++k) {
    const RTCRayHit& r = rays[k];
    if (r.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
    Hit& h = hits[k];
    h.range = r.ray.tfar;
    h.material = r.hit.geomID < impl_->material_by_id.size() ? impl_->material_by_id[r.hit.geomID]
                                                              : Material::Ground;
    const Eigen::Vector3f ng(r.hit.Ng_x, r.hit.Ng_y, r.hit.Ng_z);
    const float nn = ng.norm();
    h.cos_incidence = nn > 0 ? std::abs(ng.dot(dirs[k])) / nn : 1.0f;
  }
}

std::vector<double> World::distanceToSurface(const std::vector<Eigen::Vector3d>& points,
                                             double max_distance) const {
  std::vector<double> out(points.size(), std::numeric_limits<double>::infinity());
  for (size_t k = 0; k < points.size(); ++k) {
    RTCPointQuery query;
    query.x = static_cast<float>(points[k].x());
    query.y = static_cast<float>(points[k].y());
    query.z = static_cast<float>(points[k].z());
    query.time = 0;
    query.radius = static_cast<float>(max_distance);
    RTCPointQueryContext ctx;
    rtcInitPointQueryContext(&ctx);
    SurfaceQuery q{&impl_->shapes_by_id, std::numeric_limits<float>::infinity()};
    rtcPointQuery(impl_->scene, &query, &ctx, surfaceDistanceCallback, &q);
    const float best = impl_->rounds.nearest(Eigen::Vector3f(query.x, query.y, query.z),
                                             std::min(q.best, static_cast<float>(max_distance)));
    if (best < max_distance) out[k] = best;
  }
  return out;
}

double World::distanceToCanopy(double x, double y) const { return nearestCircle(impl_->canopies, x, y); }
double World::distanceToBuilding(double x, double y) const { return nearestCircle(impl_->buildings, x, y); }

std::unique_ptr<World> makeBoxWorld(const std::vector<World::Box>& boxes, double ground_z) {
  WorldParams p;
  p.size_x = p.size_y = 200;
  p.grid_m = 10;
  p.trees_per_ha = p.bushes_per_ha = p.buildings_per_ha = p.poles_per_km = p.cars_per_km = 0;
  p.fences = false;
  Terrain flat;
  flat.base = ground_z;
  return std::make_unique<World>(p, std::vector<Eigen::Vector2d>{}, 1, boxes, &flat);
}

}  // namespace gcslam::sim
