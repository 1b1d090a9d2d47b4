#pragma once
// Two finished sessions of one place made one map: `gcslam merge A B -o C`, and the end of a
// `--map-mode extend` run (its prior and itself into OUT/extended). No LCM: the modules' cores.
//
//   1. B is placed in A as a session localising in A would be, with no initial pose: each of
//      B's keyframes (its final pose, its cloud) is queried in A's place database, the
//      candidates verified against A's keyframe clouds, and B is placed once two verified
//      matches agree (scancontext.relocalise); every later keyframe is verified against A's
//      nearest. No agreement: nothing is written.
//   2. A, B and the matches are solved as one graph (graph/joint.hpp): each session's shape from
//      its final poses and loops, every keyframe held level, A's first keyframe held, so C is
//      in A's frame.
//   3. C is written as a run folder that can be the prior of the next session (--map C) or the
//      A of the next merge: keyframes/ (A's ids, then B's shifted past them) with poses.csv,
//      trajectory.tum (both, in time order), scancontext.bin (one database of both), map.pcd
//      and map.bt rebuilt from every keyframe, loop_attempts.csv (both sessions' loops and the
//      verifications between them, source session_*), gt.tum when both have one,
//      config_used.yaml (A's), status.json's "merge" (the sessions it holds, the placement,
//      the solve). C is built beside its place and renamed into it: a merge stopped half-way
//      leaves no folder that looks finished.
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>

namespace gcslam::runtime {

struct MergeOptions {
  bool progress = true;  ///< a line per stage and every 50 keyframes matched (stdout)
};

struct MergeReport {
  std::filesystem::path out;
  size_t a_keyframes = 0, b_keyframes = 0;
  int64_t id_offset = 0;            ///< B's keyframe k is C's k + id_offset
  int64_t placed_at_b_keyframe = -1;
  double placed_after_m = 0;        ///< [m] of B's path before it was placed
  size_t attempts = 0, matches = 0; ///< verifications onto A, and those accepted as matches
  Eigen::Isometry3d T_a_b = Eigen::Isometry3d::Identity();  ///< B's frame in A's, as placed
  Eigen::Isometry3d T_a_b_solved = Eigen::Isometry3d::Identity();  ///< and after the joint solve
  int iterations = 0;
  bool converged = false;
  double moved_a_max_m = 0, moved_b_max_m = 0;              ///< [m] by the joint solve
  double match_median_before_m = 0, match_median_after_m = 0;
  size_t sessions = 0;              ///< sessions in C (A's own count, plus one)
  double ms = 0;
  /// status.json's "merge" block.
  nlohmann::ordered_json toJson() const;
};

/// Merges finished run folders `a` and `b` into `out` (absent or empty). Throws
/// std::runtime_error naming the folder and what is wrong: not a finished run, another platform,
/// keyframe times that overlap (one clock cannot hold two sessions at once), B never placed in A.
MergeReport mergeRuns(const std::filesystem::path& a, const std::filesystem::path& b, const std::filesystem::path& out,
                      const MergeOptions& options = {});

}  // namespace gcslam::runtime
