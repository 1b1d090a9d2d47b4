#pragma once
// The OctoMap: every keyframe ray-cast into an octomap::OcTree at its newest map pose. The tree
// is cut into aligned blocks (2^block_bits voxels a side); for each block the map remembers at
// which pose each keyframe's rays were cast into it. When the optimiser moves a keyframe by more
// than a threshold, the blocks it touched (before and after) are rebuilt: every keyframe that
// reaches them is cast again, in id order, into a scratch tree, and the blocks are copied over.
// A block's leaves leave the scratch tree, packed, as soon as the last keyframe reaching it is
// cast, so a rebuild of the whole map holds its blocks at 12 bytes a leaf, not as a second tree.
// Casting in id order makes a rebuilt block equal to the same block of a map made from scratch
// with the same poses (OctoMap's clamped log-odds depend on the order). The casting of a rebuild
// is a job that touches only its own scratch tree; a Worker runs it (in the caller's thread, or on
// a thread of its own when the outputs may depend on timing), and the map applies the finished
// job in its owner's thread.
#include <octomap/OcTree.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

#include "gcslam/common/parallel.hpp"
#include "gcslam/mapping/keyframe_store.hpp"

namespace gcslam::mapping {

using PoseMap = std::map<int64_t, Eigen::Isometry3d>;  ///< keyframe id -> T_map_body

/// An OcTreeKey as one integer, x | y << 16 | z << 32.
inline uint64_t packKey(const octomap::OcTreeKey& k) { return uint64_t(k[0]) | uint64_t(k[1]) << 16 | uint64_t(k[2]) << 32; }
inline octomap::OcTreeKey unpackKey(uint64_t k) {
  return octomap::OcTreeKey(static_cast<octomap::key_type>(k & 0xFFFF), static_cast<octomap::key_type>(k >> 16 & 0xFFFF),
                            static_cast<octomap::key_type>(k >> 32 & 0xFFFF));
}

/// f(packKey(key)) for every voxel the segment origin -> end crosses, the voxel of `origin`
/// first, the one of `end` left out: the keys octomap::OcTree::computeRayKeys puts in its
/// KeyRay, in the same order, from the same arithmetic (Amanatides and Woo's traversal, in
/// double from the float ends). Without the ray's array, with the three distances and the key in
/// registers and the axis of each step chosen without a branch: a scan's casting crosses about
/// 1.2 M voxels on KITTI, each an unpredictable choice of axis. False (and no key) when an end
/// is outside the tree, as computeRayKeys.
template <class F>
bool forEachRayKey(const octomap::OcTree& tree, const octomap::point3d& origin, const octomap::point3d& end, F&& f) {
  octomap::OcTreeKey k0, k1;
  if (!tree.coordToKeyChecked(origin, k0) || !tree.coordToKeyChecked(end, k1)) return false;
  if (k0 == k1) return true;
  uint64_t key = packKey(k0);
  const uint64_t key_end = packKey(k1);
  f(key);
  octomap::point3d direction = end - origin;
  const float length = static_cast<float>(direction.norm());
  direction /= length;
  const double resolution = tree.getResolution();
  double t_max[3], t_delta[3];
  uint64_t up[3], down[3];  // what a step adds to the packed key along each axis: one of the two
  for (unsigned i = 0; i < 3; ++i) {
    const int step = direction(i) > 0.0f ? 1 : direction(i) < 0.0f ? -1 : 0;
    // A step down adds 2^64 - 2^(16 i): the packed fields stay apart as long as no key leaves
    // [0, 2^16), and a traversal ends before it steps out of the ends' box.
    up[i] = step > 0 ? uint64_t(1) << (16 * i) : 0;
    down[i] = step < 0 ? ~(uint64_t(1) << (16 * i)) + 1 : 0;
    if (step != 0) {
      double border = tree.keyToCoord(k0[i]);
      border += static_cast<float>(step * resolution * 0.5);
      t_max[i] = (border - origin(i)) / direction(i);
      t_delta[i] = resolution / std::fabs(direction(i));
    } else {
      t_max[i] = t_delta[i] = std::numeric_limits<double>::max();
    }
  }
  const uint64_t step_x = up[0] | down[0], step_y = up[1] | down[1], step_z = up[2] | down[2];
  double tx = t_max[0], ty = t_max[1], tz = t_max[2];
  const double dx = t_delta[0], dy = t_delta[1], dz = t_delta[2];
  for (;;) {
    // The axis of the smallest distance, ties to the later axis (computeRayKeys's comparisons).
    const bool xy = tx < ty, xz = tx < tz, yz = ty < tz;
    const bool on_x = xy && xz, on_y = !xy && yz, on_z = !on_x && !on_y;
    key += (on_x ? step_x : 0) + (on_y ? step_y : 0) + (on_z ? step_z : 0);
    tx += on_x ? dx : 0.0;
    ty += on_y ? dy : 0.0;
    tz += on_z ? dz : 0.0;
    if (key == key_end) return true;
    if (std::min(std::min(tx, ty), tz) > length) return true;
    f(key);
  }
}

struct OccupancyParams {
  double resolution_m = 0.2;     ///< leaf size
  double max_range_m = 20;       ///< returns up to this range mark their voxel occupied
  double free_range_m = 8;       ///< rays carve free space up to this range (cost ~ its square)
  double min_range_m = 0.5;      ///< returns closer to the sensor are ignored (the vehicle itself)
  double prob_hit = 0.7, prob_miss = 0.4;      ///< OctoMap's sensor model (its defaults)
  /// Clamping: OctoMap's upper default; the lower one at one miss (0.4), so that every voxel
  /// seen free is at the clamp and free space prunes (decision 54).
  double clamp_min = 0.4, clamp_max = 0.97;
  double occupied_threshold = 0.5;             ///< probability above which a voxel is occupied
  double rebuild_translation_m = 0.1;  ///< a keyframe moved farther than this is cast again
  double rebuild_rotation_deg = 0.5;   ///< or turned more than this
  /// [s] of message time (keyframe times) from the start of one rebuild to the start of the next;
  /// corrections that come sooner wait, and the next rebuild takes them all (0: every correction
  /// at once). A rebuild shows only in the next published map, so the default is the map's
  /// publish period: more rebuilds than publications is work no planner sees.
  double rebuild_period_s = 5.0;
  int block_bits = 6;                  ///< rebuild unit: 2^6 = 64 voxels (12.8 m at 0.2 m)
  /// A rebuild of at least kSplitBlocks blocks is cast as two halves side by side on this many
  /// threads (1 or 2); the blocks are the same either way.
  int rebuild_threads = 2;
  Eigen::Vector3d sensor_origin_body = Eigen::Vector3d::Zero();  ///< [m] ray origin in the body frame
  /// A rebuild's scratch tree is first pruned at this many nodes (about 100 MB: 16 bytes a node,
  /// 64 for each inner node's child array), then whenever it has doubled. Pruning smaller trees
  /// cost the urban's 400-block rebuild 10 % more time and saved nothing at its peak. Not a config
  /// key: the maps do not depend on it (tests set it low to prune small scenes).
  size_t scratch_prune_nodes = size_t(1) << 22;
};



struct RebuildReport {
  size_t blocks = 0;     ///< blocks replaced
  size_t keyframes = 0;  ///< keyframes cast again
  size_t moved = 0;      ///< keyframes that moved beyond the threshold (the cause)
  double ms = 0;         ///< wall time of the rebuild (worker) plus its application
  bool at_end = false;   ///< the one finalize() made (after the input), not one during the run
};

/// Calls f(key) for every finest-level voxel of a leaf at `depth` whose smallest key is `k0` (a
/// pruned leaf stands for 8^(16 - depth) voxels).
template <class F>
void forEachVoxel(const octomap::OcTreeKey& k0, unsigned depth, F&& f) {
  const unsigned n = 1u << (16 - depth);
  for (unsigned x = 0; x < n; ++x)
    for (unsigned y = 0; y < n; ++y)
      for (unsigned z = 0; z < n; ++z) f(octomap::OcTreeKey(k0[0] + x, k0[1] + y, k0[2] + z));
}

/// One leaf of a tree, packed (12 bytes): its smallest key, its depth (16: a voxel; less: a pruned
/// cube of 8^(16 - depth) voxels) and its log-odds.
struct PackedLeaf {
  octomap::OcTreeKey key;
  uint8_t depth = 16;
  float log_odds = 0;
};

/// An OcTree that can drop a whole aligned cube of itself. (OctoMap's deleteNode() at an inner
/// depth deletes nodes that still hold children, which its own assertions refuse; this removes
/// the cube and any ancestor it leaves empty through the library's collapse and leaf deletion.)
class MapTree : public octomap::OcTree {
 public:
  using octomap::OcTree::OcTree;
  /// Removes the cube of `depth` (0: root) containing `key`; ancestors' occupancy recomputed.
  void eraseCube(const octomap::OcTreeKey& key, unsigned depth);
  /// Makes the cube of `depth` containing `key` one leaf of `log_odds`, where the tree knows
  /// nothing yet (an erased cube), and prunes and updates its ancestors as OcTree::setNodeValue
  /// does: the tree is the one setting each of the cube's voxels would make, at a node's cost.
  void setLeaf(const octomap::OcTreeKey& key, unsigned depth, float log_odds);
  /// OcTree::updateNode(key, hit, lazy) for every code of [begin, end), distinct keys sorted by
  /// their Morton codes (code = morton << 1 | hit), in one walk of the tree: each node on the way
  /// is visited once, and pruned or updated once after its last child, not after every key
  /// below it. The tree is the one the updates one by one make (in any order, as each key is
  /// updated once; a test compares them byte for byte). The codes' order within [begin, end) is
  /// used as scratch.
  void updateSorted(uint64_t* begin, uint64_t* end, bool lazy);

 private:
  /// `node` becomes a leaf (value meaningless); `emptied`: it lost all its children.
  void collapse(octomap::OcTreeNode* node, bool emptied);
  /// True if a key below `node` was updated (not left alone by the early abort).
  bool updateSortedRecurs(octomap::OcTreeNode* node, bool just_created, unsigned depth, uint64_t* begin, uint64_t* end,
                          bool lazy);
};

/// A set of aligned blocks (2^bits voxels a side, ids as OccupancyMap packs them: x, y, z block
/// coordinates 16 bits apart) as a dense grid over their bounding box, for one question asked
/// per ray: does the box of keys [lo, hi] meet any of them?
class BlockMask {
 public:
  BlockMask(const std::set<uint64_t>& blocks, unsigned bits);
  bool meets(const octomap::OcTreeKey& lo, const octomap::OcTreeKey& hi) const;

 private:
  unsigned bits_;
  unsigned lo_[3] = {0, 0, 0}, n_[3] = {0, 0, 0};
  std::vector<uint8_t> cells_;
};

/// The leaves of `tree` inside the aligned cube of 2^bits voxels a side whose smallest key is
/// `lo`; a pruned leaf reaching past the cube is cut to it.
std::vector<PackedLeaf> blockLeaves(const octomap::OcTree& tree, const octomap::OcTreeKey& lo, unsigned bits);

class OccupancyMap {
 public:
  /// `rebuilds`: where a rebuild's casting runs: Inline in the call that starts it, so it is
  /// applied at once; Background on a worker thread, applied at the first poll() after it is done.
  OccupancyMap(const OccupancyParams& p, const KeyframeStore& store, Execution rebuilds = Execution::Inline);
  ~OccupancyMap();
  OccupancyMap(const OccupancyMap&) = delete;
  OccupancyMap& operator=(const OccupancyMap&) = delete;

  /// Casts keyframe `id` (from the store) at T_map_body into the map. Returns the time [ms].
  double insert(int64_t id, const Eigen::Isometry3d& T_map_body);
  /// The optimiser's newest poses (of any subset of the inserted keyframes). Keyframes moved
  /// beyond the thresholds start a rebuild (at most one at a time: poses that change while one
  /// runs are checked again when it is applied).
  /// With a clock (advanceClock) and `rebuild_period_s`, the start waits until that much message
  /// time has passed since the last one began.
  void updatePoses(const PoseMap& poses);
  /// Message time [us] now (the newest keyframe's): a rebuild held back for the period starts
  /// once it has passed. Without a clock (never called) rebuilds are never held.
  void advanceClock(int64_t utime);
  /// Corrections held back by the period: how many times a rebuild waited, the keyframes whose
  /// poses changed and wait, and since when [us] (-1: nothing waits).
  int64_t rebuildsHeld() const { return held_; }
  size_t waitingKeyframes() const { return changed_.size(); }
  int64_t heldSinceUtime() const { return held_since_; }
  /// The message time [us] the last rebuild started at (-1: none), for a checkpoint.
  int64_t lastStartUtime() const { return last_start_; }
  void restoreLastStart(int64_t utime) { last_start_ = utime; }
  /// Applies a finished background rebuild (the owner's thread). Returns its report, if any.
  std::optional<RebuildReport> poll();
  /// Waits for the worker, then rebuilds every block where a keyframe's rays were cast at any
  /// pose other than `poses` (threshold zero): the map then equals one made from scratch. When
  /// that is most blocks, the whole map is cast again into a fresh tree instead.
  std::optional<RebuildReport> finalize(const PoseMap& poses);
  /// A rebuild has started and is not applied yet.
  bool rebuilding() const { return job_ != nullptr; }
  /// A finished rebuild is applied (on the owner's thread) once at most this many keyframes
  /// inserted meanwhile are left to cast into it; more go to the worker first, for at most
  /// kMaxLateRounds rounds (a long rebuild on a busy map would otherwise cast tens of keyframes
  /// on the owner's thread in one go: seconds the owner's messages wait).
  static constexpr size_t kLateOnApply = 4;
  /// The smallest rebuild split into two halves (rebuild_threads 2).
  static constexpr size_t kSplitBlocks = 16;
  static constexpr int kMaxLateRounds = 8;
  /// Keyframes inserted during rebuilds that the worker cast into them (the rest: on apply).
  size_t lateCastOnWorker() const { return late_on_worker_; }

  const octomap::OcTree& tree() const { return *tree_; }
  const OccupancyParams& params() const { return p_; }
  size_t inserted() const { return footprint_.size(); }
  /// The tree's metric bounds, as OcTree's const getMetricMin and getMetricMax give them, in one
  /// pass over its leaves instead of two (each is a walk of the whole tree; zeros when empty).
  void metricBounds(Eigen::Vector3d* min, Eigen::Vector3d* max) const;
  /// OcTree::writeBinary() bytes (the maximum-likelihood map, as GCSLAM_OCTOMAP carries it).
  std::string binary() const;
  /// DIR/map.bt, atomically.
  void writeBt(const std::filesystem::path& path) const;
  const std::vector<RebuildReport>& rebuilds() const { return reports_; }
  /// The rebuilds an earlier process of the run made (gcslam run --resume: octomap_rebuilds.csv
  /// lists the whole run's), before those of this one.
  void restoreRebuilds(std::vector<RebuildReport> earlier) {
    earlier.insert(earlier.end(), reports_.begin(), reports_.end());
    reports_ = std::move(earlier);
  }

  /// A tree with this map's resolution and sensor model (empty).
  static std::unique_ptr<MapTree> makeTree(const OccupancyParams& p);
  /// Sets the tree's sensor model and thresholds from `p`.
  static void configure(octomap::OcTree& tree, const OccupancyParams& p);
  /// How a cast updates the tree: every inner node on the way (a map others read), or only the
  /// leaves, OctoMap's lazy evaluation (a scratch tree whose leaves are copied out).
  enum class InnerNodes { Update, Skip };
  /// Casts one keyframe into `tree` (shared by insert, rebuilds and from-scratch maps). With
  /// `only`, the rays whose voxels all lie outside its blocks are left out: inside them the tree
  /// is the one the whole keyframe makes (a rebuild keeps nothing else).
  static void cast(MapTree& tree, const StoredKeyframe& kf, const Eigen::Isometry3d& T_map_body,
                   const OccupancyParams& p, InnerNodes inner, const BlockMask* only = nullptr);

 private:
  using BlockId = uint64_t;
  struct Footprint {
    Eigen::AlignedBox3f body_box;  ///< extent of the clipped rays in the body frame
  };
  struct Job {
    std::set<BlockId> blocks;
    std::vector<std::pair<int64_t, Eigen::Isometry3d>> keyframes;  ///< id order
    /// done_after[i]: the blocks that keyframes[i] is the last to reach (complete once it is cast)
    std::vector<std::vector<BlockId>> done_after;
    /// outside[i]: the blocks keyframes[i] reaches that the job does not rebuild
    std::vector<std::vector<BlockId>> outside;
    size_t moved = 0;
    int64_t newest_id = -1;  ///< newest keyframe inserted when the job started
    /// The rebuilt blocks' leaves (a whole-map rebuild: about 12 bytes a leaf instead of a
    /// second tree of the map's size).
    std::unordered_map<BlockId, std::vector<PackedLeaf>> leaves;
    double worker_ms = 0;
    /// Keyframes inserted while it ran that reach its blocks, cast into `leaves` by the worker
    /// in further rounds (poll), in insertion order; `late_seen` of late_ have been looked at.
    std::vector<std::pair<int64_t, Eigen::Isometry3d>> late_cast;
    size_t late_seen = 0;
    int late_rounds = 0;
    /// Two halves of the blocks (lower and upper x), each planned as a job of its own and cast
    /// side by side; their leaves are this job's. Empty: cast as one.
    std::vector<Job> halves;
  };
  /// With rebuild_threads 2 and enough blocks, `job` gets its two halves.
  void split(Job& job) const;
  /// Casts into a scratch tree, pruning it once it has grown past `*prune_at` nodes.
  static void castPruning(MapTree& tree, size_t* prune_at, const StoredKeyframe& kf, const Eigen::Isometry3d& T,
                          const OccupancyParams& p, const BlockMask& only);
  /// Casts keyframes inserted during the job on top of its leaves in the blocks they reach.
  static void castLate(Job& job, const std::vector<std::pair<int64_t, Eigen::Isometry3d>>& late,
                       const std::set<BlockId>& reached, const KeyframeStore& store, const OccupancyParams& p);
  /// Of late_ from job.late_seen on, those that reach the job's blocks (added to `reached`).
  std::vector<std::pair<int64_t, Eigen::Isometry3d>> lateReaching(const Job& job, std::set<BlockId>* reached) const;

  std::set<BlockId> blocksOf(int64_t id, const Eigen::Isometry3d& T_map_body) const;
  /// Blocks to rebuild for `poses` with the given thresholds; `moved` counts the cause.
  /// Only `candidates` (keyframe ids) are checked.
  std::set<BlockId> affected(const PoseMap& poses, const std::vector<int64_t>& candidates, double max_t,
                             double max_rot_rad, size_t* moved) const;
  void setContribution(BlockId b, int64_t id, const Eigen::Isometry3d& T);
  Job plan(std::set<BlockId> blocks, const PoseMap& poses, size_t moved) const;
  static void runJob(Job& job, const KeyframeStore& store, const OccupancyParams& p);
  RebuildReport apply(Job& job);
  void start(Job job);
  std::optional<RebuildReport> waitAndApply();

  OccupancyParams p_;
  const KeyframeStore& store_;
  std::unique_ptr<MapTree> tree_;
  std::map<int64_t, Footprint> footprint_;
  std::map<int64_t, Eigen::Isometry3d> current_;  ///< newest known pose of every inserted keyframe
  /// block -> keyframe -> pose its rays were cast at into this block
  std::unordered_map<BlockId, std::map<int64_t, Eigen::Isometry3d>> contributions_;
  std::unordered_map<int64_t, std::set<BlockId>> blocks_of_;  ///< the reverse: keyframe -> blocks
  std::set<int64_t> changed_;  ///< keyframes whose pose changed while a rebuild ran or waited
  int64_t now_ = -1;           ///< [us] message time (advanceClock); -1: no clock
  int64_t last_start_ = -1;    ///< [us] when the last rebuild started
  int64_t held_since_ = -1;    ///< [us] when the waiting corrections were first held back
  int64_t held_ = 0;
  std::unique_ptr<Job> job_;
  Worker worker_;  ///< after job_: destroyed first, a running rebuild ends before job_ goes
  std::vector<std::pair<int64_t, Eigen::Isometry3d>> late_;  ///< inserted while job_ runs
  size_t late_on_worker_ = 0;
  std::vector<RebuildReport> reports_;
};

/// Leaves of `a` whose state (free / occupied at the threshold, or log-odds within `tol`) differs
/// from `b` at the same place, counted both ways (OctoMap's compare_octrees, in code).
struct TreeDifference {
  size_t compared = 0, different = 0, only_in_a = 0, only_in_b = 0;
  double max_logodds_diff = 0;
};
TreeDifference compareTrees(const octomap::OcTree& a, const octomap::OcTree& b, float tol = 1e-4f);

}  // namespace gcslam::mapping
