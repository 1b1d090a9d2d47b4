#pragma once
// The mapping core: keyframes in (body-frame clouds with their odometry poses), the optimiser's
// newest poses in; a keyframe store, an OctoMap kept on the corrected trajectory and, at the
// end, the point-cloud map, map.bt, the pictures and what `gcslam map` needs to re-export.
// A keyframe the optimiser has not placed yet sits at its odometry pose moved by the newest
// correction (T_map_odom of the newest placed keyframe).
#include <Eigen/Geometry>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/mapping/occupancy.hpp"
#include "gcslam/mapping/point_map.hpp"

namespace gcslam::mapping {

struct Params {
  double memory_cap_mb = 32;       ///< keyframe clouds kept in memory before spilling
  bool point_map = true;           ///< write map.pcd at the end
  bool octomap = true;             ///< keep the OctoMap (GCSLAM_OCTOMAP, map.bt)
  double publish_period_s = 5.0;   ///< [s] of message time between GCSLAM_OCTOMAP; 0: never
  bool plots = true;               ///< plots/map_top.png and map_side.png
  Eigen::Vector3d sensor_origin_m = Eigen::Vector3d::Zero();  ///< the LiDAR in the body frame
  std::string out_dir;             ///< standalone process: where outputs go (gcslam run: its folder)
  PointMapParams cloud;            ///< `point_map:` sub-section
  OccupancyParams occupancy;       ///< `octomap:` sub-section
  /// The config's `mapping` section (strict, every range checked).
  static Params fromYaml(const config::Section& s);
};

struct KeyframeIn {
  int64_t id = 0, utime = 0;
  Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
  std::vector<Point> points;  ///< body frame
};

struct MapOutputs {
  std::vector<std::filesystem::path> files;  ///< what finish() wrote
  PointMapStats cloud;
  std::optional<RebuildReport> final_rebuild;
  size_t octomap_leaves = 0;
};

class Mapper {
 public:
  /// `dir`: where the store spills and the outputs go (empty: nothing spilled or written).
  /// `deterministic`: rebuilds in the caller's thread (gcslam run).
  Mapper(const Params& p, std::filesystem::path dir, bool deterministic);

  /// Stores the keyframe and casts it into the OctoMap. Returns the insertion time [ms].
  double addKeyframe(KeyframeIn k);
  /// The optimiser's poses (T_map_body by keyframe id).
  void setPath(const std::vector<std::pair<int64_t, Eigen::Isometry3d>>& path);
  /// Applies a finished background rebuild, if any.
  std::optional<RebuildReport> poll();
  /// True when a GCSLAM_OCTOMAP is due at message time `utime` (and marks it sent).
  bool publishDue(int64_t utime);
  /// Every keyframe's newest map pose.
  PoseMap poses() const;
  /// Writes the store, keyframes/poses.csv, map.pcd, map.bt, mapping_timing.csv and the plots.
  MapOutputs finish();

  const KeyframeStore& store() const { return store_; }
  const OccupancyMap* occupancy() const { return occupancy_.get(); }
  const Params& params() const { return p_; }
  const std::filesystem::path& dir() const { return dir_; }
  const std::vector<double>& insertMs() const { return insert_ms_; }

 private:
  Eigen::Isometry3d mapPose(int64_t id) const;
  Params p_;
  std::filesystem::path dir_;
  KeyframeStore store_;
  std::unique_ptr<OccupancyMap> occupancy_;
  std::map<int64_t, Eigen::Isometry3d> odom_;   ///< T_odom_body by id
  std::map<int64_t, int64_t> utime_;
  std::map<int64_t, Eigen::Isometry3d> placed_;  ///< the optimiser's T_map_body by id
  Eigen::Isometry3d T_map_odom_ = Eigen::Isometry3d::Identity();
  int64_t last_publish_utime_ = -1;
  std::vector<double> insert_ms_;
};

/// keyframes/poses.csv: id, utime and T_map_body of every keyframe at full precision.
void writePoses(const std::filesystem::path& path, const PoseMap& poses, const std::map<int64_t, int64_t>& utimes);
/// Reads it back; errors name the file and the line.
PoseMap readPoses(const std::filesystem::path& path);

/// plots/map_top.png (height-coloured top view with the trajectory) and map_side.png (x against
/// height, where a bent map shows), from at most `max_points` of the map.
std::vector<std::filesystem::path> writeMapPlots(const std::vector<Point>& map, const PoseMap& trajectory,
                                                 const std::filesystem::path& dir, size_t max_points = 150000);

/// `gcslam map`: a finished run's map (its keyframes/ store and poses.csv) at another resolution
/// or format, without running the stack. `format` by the output's extension: .pcd, .ply, .bt.
struct ReexportReport {
  size_t keyframes = 0, points = 0, leaves = 0;
  double ms = 0;
};
ReexportReport reexport(const std::filesystem::path& run_dir, const std::filesystem::path& out, Params p);

}  // namespace gcslam::mapping
