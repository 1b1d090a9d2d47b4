#pragma once
// A procedural, seeded world: smooth terrain (rolling hills, bumps) and objects standing on it
// (buildings, trees with trunk and canopy, poles, bushes, fences, parked cars, crop plants),
// ray-cast with Embree. Coordinates: world = local ENU, z up, metres.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

namespace gcslam::sim {

/// Terrain height h(x, y) = sum of plane waves (hills and bumps), analytic and smooth.
struct Terrain {
  struct Wave {
    double amplitude, wavelength, direction, phase;  ///< [m], [m], [rad], [rad]
  };
  std::vector<Wave> waves;
  double base = 0;  ///< [m] constant offset
  double height(double x, double y) const;
  Eigen::Vector2d gradient(double x, double y) const;
  /// Waves of the given amplitude and wavelength in random directions (seeded).
  static Terrain random(std::mt19937& rng, double hill_amplitude, double hill_wavelength,
                        double bump_amplitude, double bump_wavelength);
};

enum class Material : uint8_t { Ground = 0, Road, Building, Trunk, Foliage, Pole, Metal, Fence, Plant };
/// Diffuse reflectance in [0, 1] of each material (LiDAR intensity and dropouts).
double reflectance(Material m);

struct WorldParams {
  double size_x = 1000, size_y = 500;    ///< [m] extent, centred on the origin
  double grid_m = 1.0;                   ///< [m] terrain mesh spacing
  double hill_amplitude = 6, hill_wavelength = 600;  ///< [m] (grade ~ 2 pi A / lambda)
  double bump_amplitude = 0.03, bump_wavelength = 6;
  double trees_per_ha = 20, bushes_per_ha = 15, buildings_per_ha = 0.2;
  double poles_per_km = 15, cars_per_km = 0;  ///< along the route
  bool fences = true;
  bool crop_rows = false;                ///< rows of plants (farm)
  bool streets = false;                  ///< buildings lining the route (urban)
  double clearance_m = 3.0;              ///< objects keep this far from the route centreline
};

/// Ray hit: range and what was hit.
struct Hit {
  float range = -1;  ///< [m] < 0: no hit
  Material material = Material::Ground;
  float cos_incidence = 1;  ///< |cos| of the angle between ray and surface normal
};

class World {
 public:
  struct Box {
    Eigen::Vector3d min, max;  ///< [m] axis-aligned
    Material material;
  };
  /// Builds the world around a route (2D polyline of the path's centreline), seeded, plus
  /// `extra` boxes.
  World(const WorldParams& p, const std::vector<Eigen::Vector2d>& route, uint32_t seed,
        const std::vector<Box>& extra = {}, const Terrain* terrain = nullptr);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  const Terrain& terrain() const { return terrain_; }
  double height(double x, double y) const { return terrain_.height(x, y); }

  /// Casts rays (origins, unit directions, world frame) up to max_range; one hit per ray.
  /// Not thread-safe (reuses one ray buffer); one World per thread.
  void cast(const std::vector<Eigen::Vector3f>& origins, const std::vector<Eigen::Vector3f>& dirs,
            float max_range, std::vector<Hit>& hits) const;
  /// Distance [m] from (x, y) to the nearest tree canopy edge (<= 0: under a canopy), and to
  /// the nearest building wall; used by the GPS model for outages and multipath.
  double distanceToCanopy(double x, double y) const;
  double distanceToBuilding(double x, double y) const;
  /// [m] distance from each point (world frame) to the nearest true surface: Embree point
  /// queries over the triangles, a 2 m grid over the spheres and round cones (which Embree's
  /// point queries do not visit); +infinity where no surface lies within `max_distance`.
  /// Inside overlapping spheres (tree canopies) it is the distance to the nearest sphere, which
  /// can be less than to the canopy's outer surface. Thread-safe (no shared buffer).
  std::vector<double> distanceToSurface(const std::vector<Eigen::Vector3d>& points,
                                        double max_distance = 5.0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Terrain terrain_;
};

/// A world holding only the given boxes and a flat ground at z = ground_z (for tests).
std::unique_ptr<World> makeBoxWorld(const std::vector<World::Box>& boxes, double ground_z);

}  // namespace gcslam::sim
