#pragma once
// The mapping core: keyframes in (body-frame clouds with their odometry poses), the optimiser's
// newest poses in; a keyframe store and an OctoMap kept on the corrected trajectory and, at the
// end, the final poses and the point-cloud map, which map_files.hpp writes out. A keyframe the
// optimiser has not placed yet sits at its odometry pose moved by the newest correction
// (T_map_odom of the newest placed keyframe).
#include <Eigen/Geometry>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/messages.hpp"
#include "gcslam/common/parallel.hpp"
#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/mapping/occupancy.hpp"
#include "gcslam/mapping/point_map.hpp"

namespace gcslam::checkpoint {
class Writer;
}

namespace gcslam::mapping {

struct Params {
  double memory_cap_mb = 32;       ///< keyframe clouds kept in memory before spilling
  bool point_map = true;           ///< write map.pcd at the end
  bool octomap = true;             ///< keep the OctoMap (GCSLAM_OCTOMAP, map.bt)
  double publish_period_s = 5.0;   ///< [s] of message time between GCSLAM_OCTOMAP; 0: never
  /// Live: messages LCM holds while the node is busy (a rebuild applied, a map published), per
  /// channel; beyond them LCM drops what arrives. Memory: at most this many messages (a VLP-16
  /// keyframe about 60 kB, an HDL-64E one about 0.4 MB; a path 64 bytes per keyframe).
  int queue_keyframes = 256;
  int queue_paths = 64;
  bool plots = true;               ///< plots/map_top.png and map_side.png
  Eigen::Vector3d sensor_origin_m = Eigen::Vector3d::Zero();  ///< the LiDAR in the body frame
  std::string out_dir;             ///< standalone process: where outputs go (gcslam run: its folder)
  PointMapParams cloud;            ///< `point_map:` sub-section
  OccupancyParams occupancy;       ///< `octomap:` sub-section
  /// `octomap.background`: a live process rebuilds on a worker thread (gcslam run never does).
  bool octomap_background = true;
  /// The config's `mapping` section (strict, every range checked).
  static Params fromYaml(const config::Section& s);
};

/// What a finished map holds beyond the store and the OctoMap (Mapper::finish).
struct FinishedMap {
  PoseMap poses;                        ///< every keyframe's final T_map_body
  std::map<int64_t, int64_t> utimes;    ///< [us] by keyframe id
  std::vector<Point> cloud;             ///< the point map (map frame); empty without one
  PointMapStats cloud_stats;
  std::optional<RebuildReport> final_rebuild;
  std::vector<std::pair<int64_t, double>> insert_ms;  ///< [ms] each keyframe's OctoMap insertion
};

class Mapper {
 public:
  /// `dir`: where the store spills and persists (empty: nothing spilled, nothing on disk).
  /// `rebuilds`: where the OctoMap's rebuilds run (Background only if `octomap_background`).
  Mapper(const Params& p, std::filesystem::path dir, Execution rebuilds);

  /// Stores the keyframe's cloud and casts it into the OctoMap. Returns the insertion time [ms].
  double addKeyframe(const Keyframe& k);
  /// The optimiser's poses (T_map_body by keyframe id).
  void setPath(const std::vector<KeyframePose>& path);
  /// Applies a finished background rebuild, if any.
  std::optional<RebuildReport> poll();
  /// True when a GCSLAM_OCTOMAP is due at message time `utime` (and marks it sent).
  bool publishDue(int64_t utime);
  /// Every keyframe's newest map pose.
  PoseMap poses() const;
  /// Where a new keyframe goes into the map: its optimised pose if the path has it already,
  /// else its odometry pose moved by the newest correction.
  Eigen::Isometry3d placeNew(int64_t id, const Eigen::Isometry3d& T_odom_body) const;
  const Eigen::Isometry3d& mapFromOdom() const { return T_map_odom_; }

  // A resumed module (docs/DECISIONS.md 78): its journal replayed. The clouds are in the store's
  // folder (written through); each keyframe is cast again at the pose it was cast at before, so
  // the OctoMap is the one the crash interrupted, and the next path moves what moved since.
  /// Every cloud added from now on is written to disk at once, by `writer`.
  void writeThrough(checkpoint::Writer* writer) { store_.writeThrough(writer); }
  /// Keyframe `id` again, its cloud from its file; throws naming the file if it is not there.
  double restoreKeyframe(int64_t id, int64_t utime, const Eigen::Isometry3d& T_odom_body,
                         const Eigen::Isometry3d& T_map_body_cast);
  void restoreMapFromOdom(const Eigen::Isometry3d& T_map_odom) { T_map_odom_ = T_map_odom; }
  /// End of input: the OctoMap rebuilt wherever a keyframe was cast at another pose than its
  /// final one, every cloud persisted in the store (with a `dir`), the point map built.
  FinishedMap finish();

  const KeyframeStore& store() const { return store_; }
  const OccupancyMap* occupancy() const { return occupancy_.get(); }
  OccupancyMap* occupancy() { return occupancy_.get(); }
  const Params& params() const { return p_; }
  const std::filesystem::path& dir() const { return dir_; }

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

}  // namespace gcslam::mapping
