#pragma once
// A finished run opened as a map to come back to (`gcslam run --map DIR`): its places
// (DIR/scancontext.bin: every keyframe's descriptor at its final pose in that run's map) and
// its keyframe clouds (DIR/keyframes/), read when a verification needs them and kept,
// downsampled to the verification voxel, in a small cache. Read-only: the prior is never
// written. No LCM.
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <list>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam::mapping {
class KeyframeStore;
}

namespace gcslam::scancontext {

class Database;

class PriorMap {
 public:
  /// One place of the prior: its time and final pose in the prior's map frame.
  struct Place {
    int64_t utime = 0;
    Eigen::Isometry3d T_map_body = Eigen::Isometry3d::Identity();
  };

  /// Throws std::runtime_error unless `dir` is a finished run folder: scancontext.bin,
  /// trajectory.tum and keyframes/ in it, and no checkpoint left (a run stopped or killed).
  /// Errors begin with `what` and the folder (the option or command that named it).
  static void checkFolder(const std::filesystem::path& dir, const std::string& what = "--map");
  /// Opens run folder `dir` (checkFolder first) whose place database `db` has loaded as its
  /// session `session`. Throws std::runtime_error naming the file and what is wrong: a
  /// trajectory or keyframe store not of the places' run (ids or times disagree). Keyframe files
  /// that are missing or damaged are left out and listed in leftOut(); `cache_keyframes`
  /// downsampled clouds are kept in memory.
  PriorMap(const std::filesystem::path& dir, const Database& db, int32_t session, double voxel_m, int cache_keyframes);
  ~PriorMap();
  PriorMap(const PriorMap&) = delete;
  PriorMap& operator=(const PriorMap&) = delete;

  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path databasePath() const { return dir_ / "scancontext.bin"; }
  size_t size() const { return places_.size(); }
  bool contains(int64_t id) const { return places_.count(id) > 0; }
  const Place& place(int64_t id) const { return places_.at(id); }
  /// The prior's keyframe nearest to `position` (map frame) within `radius_m`.
  std::optional<int64_t> nearest(const Eigen::Vector3d& position, double radius_m) const;
  /// [m] horizontal distance from `position` to the nearest place (infinity: none).
  double distanceToNearest(const Eigen::Vector3d& position) const;
  /// Keyframe `centre` and `neighbours` places on each side of it, in `centre`'s body frame,
  /// from the prior's final poses. A keyframe file found damaged now is left out from then on
  /// (leftOut() says which and why); empty if the centre's own is.
  std::vector<Eigen::Vector3f> submap(int64_t centre, int neighbours);
  /// The keyframes left out, each with the reason (missing or damaged file).
  const std::vector<std::string>& leftOut() const { return left_out_; }
  /// The map's place whose own GPS fix (DIR/gps.csv, the fix within 0.25 s of the keyframe) is
  /// nearest horizontally to `fix`, within `radius_m`; nullopt without fixes in the map.
  std::optional<int64_t> nearestToFix(const GpsFix& fix, double radius_m) const;
  size_t placesWithFix() const { return place_enu_.size(); }

 private:
  /// The downsampled cloud of keyframe `id`, from the cache or read; null if its file is bad.
  std::shared_ptr<const std::vector<Eigen::Vector3f>> cloud(int64_t id);
  void leaveOut(int64_t id, const std::string& why);

  std::filesystem::path dir_;
  double voxel_m_;
  size_t cache_keyframes_;
  std::map<int64_t, Place> places_;
  std::unique_ptr<mapping::KeyframeStore> store_;
  std::list<std::pair<int64_t, std::shared_ptr<const std::vector<Eigen::Vector3f>>>> cache_;  ///< most recent first
  std::vector<std::string> left_out_;
  /// Each place's fix in the local ENU frame about the map's first fix (geodetic origin).
  std::vector<std::pair<int64_t, Eigen::Vector3d>> place_enu_;
  Eigen::Vector3d enu_origin_ = Eigen::Vector3d::Zero();  ///< latitude [deg], longitude [deg], altitude [m]
  void readFixes(const std::filesystem::path& gps_csv);
};

}  // namespace gcslam::scancontext
