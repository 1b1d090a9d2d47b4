#include "gcslam/mapping/occupancy.hpp"

#include <cerrno>
#include <exception>
#include <algorithm>
#include <limits>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/key_flags.hpp"
#include "gcslam/common/timer.hpp"

namespace gcslam::mapping {

namespace {

constexpr unsigned kTreeDepth = 16;  ///< OctoMap's fixed depth

/// The smallest key of block `b` (block coordinates x, y, z packed 16 bits apart).
octomap::OcTreeKey blockKey(uint64_t b, unsigned bits) {
  return octomap::OcTreeKey(static_cast<octomap::key_type>((b >> 32) << bits),
                            static_cast<octomap::key_type>(((b >> 16) & 0xFFFF) << bits),
                            static_cast<octomap::key_type>((b & 0xFFFF) << bits));
}

/// Bits 0..15 of v spread to every third bit (bit i to bit 3i).
uint64_t spread3(uint64_t v) {
  v &= 0xFFFF;
  v = (v | v << 16) & 0x0000FF0000FFull;
  v = (v | v << 8) & 0x00F00F00F00Full;
  v = (v | v << 4) & 0x0C30C30C30C3ull;
  v = (v | v << 2) & 0x249249249249ull;
  return v;
}

/// spread3's inverse: every third bit (from bit 0) gathered into bits 0..15.
uint64_t gather3(uint64_t v) {
  v &= 0x249249249249ull;
  v = (v | v >> 2) & 0x0C30C30C30C3ull;
  v = (v | v >> 4) & 0x00F00F00F00Full;
  v = (v | v >> 8) & 0x0000FF0000FFull;
  v = (v | v >> 16) & 0xFFFF;
  return v;
}

/// The Morton code of a key packed as x | y << 16 | z << 32: at every bit, x then y then z, as
/// OctoMap numbers a node's children (computeChildIdx), so that ordered codes walk the tree depth first.
uint64_t mortonOf(uint64_t packed) {
  return spread3(packed) | spread3(packed >> 16) << 1 | spread3(packed >> 32) << 2;
}

octomap::OcTreeKey keyOfMorton(uint64_t m) {
  return octomap::OcTreeKey(static_cast<octomap::key_type>(gather3(m)), static_cast<octomap::key_type>(gather3(m >> 1)),
                            static_cast<octomap::key_type>(gather3(m >> 2)));
}

/// Sorts `v` (least significant digit first, 11 bits a pass, only over the bits where the values
/// differ: a scan's voxel codes share their upper bits). `scratch` is the pass's other buffer.
void radixSort(std::vector<uint64_t>& v, std::vector<uint64_t>& scratch) {
  if (v.size() < 2) return;
  uint64_t differ = 0;
  for (const uint64_t c : v) differ |= c ^ v[0];
  const int bits = differ == 0 ? 0 : 64 - __builtin_clzll(differ);
  scratch.resize(v.size());
  constexpr int kDigit = 11;
  for (int shift = 0; shift < bits; shift += kDigit) {
    size_t count[(1 << kDigit) + 1] = {};
    for (const uint64_t c : v) ++count[((c >> shift) & ((1 << kDigit) - 1)) + 1];
    for (int d = 1; d <= (1 << kDigit); ++d) count[d] += count[d - 1];
    for (const uint64_t c : v) scratch[count[(c >> shift) & ((1 << kDigit) - 1)]++] = c;
    v.swap(scratch);
  }
}

/// Flags of the voxels within a cube of keys about a centre, dense (x, then y, then z fastest).
/// A cube wider than kMaxSide holds nothing (every set() says no: the caller keeps the key).
class CrossedGrid {
 public:
  static constexpr unsigned kMaxSide = 160;  ///< 4 MB of flags; the defaults need 82 (8 m at 0.2 m)

  /// Empties the grid and centres it at `c`, `half` keys on each side.
  void reset(const octomap::OcTreeKey& c, unsigned half) {
    const unsigned side = 2 * half + 1;
    side_ = side <= kMaxSide ? side : 0;
    for (int i = 0; i < 3; ++i) lo_[i] = int(c[i]) - int(half);
    const size_t cells = size_t(side_) * side_ * side_;
    if (cells_.size() != cells || dirty_) cells_.assign(cells, 0);  // dirty: a cast that threw
    dirty_ = false;
  }
  /// Holds nothing until the next reset.
  void disable() { side_ = 0; }
  /// Sets `packed`'s flag; false if it lies outside the cube.
  bool set(uint64_t packed) {
    const unsigned x = unsigned(int(packed & 0xFFFF) - lo_[0]), y = unsigned(int(packed >> 16 & 0xFFFF) - lo_[1]),
                   z = unsigned(int(packed >> 32 & 0xFFFF) - lo_[2]);
    if (x >= side_ || y >= side_ || z >= side_) return false;
    cells_[(size_t(x) * side_ + y) * side_ + z] = 1;
    dirty_ = true;
    return true;
  }
  /// f(packed key) for every flag set; all are cleared.
  template <class F>
  void takeEach(F&& f) {
    if (!dirty_) return;
    dirty_ = false;
    const size_t n = cells_.size();
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
      uint64_t word;
      std::memcpy(&word, &cells_[i], 8);
      if (word == 0) continue;
      for (size_t j = i; j < i + 8; ++j) take(j, f);
    }
    for (; i < n; ++i) take(i, f);
  }

 private:
  template <class F>
  void take(size_t i, F& f) {
    if (!cells_[i]) return;
    cells_[i] = 0;
    const size_t z = i % side_, y = i / side_ % side_, x = i / side_ / side_;
    f(uint64_t(unsigned(lo_[0] + int(x))) | uint64_t(unsigned(lo_[1] + int(y))) << 16 |
      uint64_t(unsigned(lo_[2] + int(z))) << 32);
  }

  std::vector<uint8_t> cells_;
  int lo_[3] = {0, 0, 0};
  unsigned side_ = 0;
  bool dirty_ = false;  ///< a flag is set (takeEach clears them all)
};

}  // namespace

void MapTree::collapse(octomap::OcTreeNode* node, bool emptied) {
  // A node whose children were all deleted keeps its (empty) child array: refill and prune it.
  if (!nodeHasChildren(node) && !emptied) return;
  for (unsigned i = 0; i < 8; ++i) {
    octomap::OcTreeNode* child = nodeChildExists(node, i) ? getNodeChild(node, i) : createNodeChild(node, i);
    collapse(child, /*emptied=*/false);
    child->setLogOdds(0);
  }
  pruneNode(node);
}

void MapTree::eraseCube(const octomap::OcTreeKey& key, unsigned depth) {
  if (!root) return;
  if (depth == 0) {
    clear();
    return;
  }
  std::vector<std::pair<octomap::OcTreeNode*, unsigned>> path;  // (parent, index of the child below)
  octomap::OcTreeNode* node = root;
  for (unsigned d = 0; d < depth; ++d) {
    const unsigned idx = octomap::computeChildIdx(key, static_cast<int>(tree_depth - 1 - d));
    if (!nodeChildExists(node, idx)) {
      if (nodeHasChildren(node)) return;  // nothing known there
      expandNode(node);  // a pruned leaf covering the cube: keep the rest of it
    }
    path.emplace_back(node, idx);
    node = getNodeChild(node, idx);
  }
  // Remove the cube, then every ancestor it leaves without children.
  bool emptied = false;
  for (auto it = path.rbegin(); it != path.rend(); ++it, emptied = true) {
    auto [parent, idx] = *it;
    collapse(getNodeChild(parent, idx), emptied);
    deleteNodeChild(parent, idx);
    if (nodeHasChildren(parent)) {
      parent->updateOccupancyChildren();
      for (++it; it != path.rend(); ++it) it->first->updateOccupancyChildren();
      return;
    }
  }
  clear();  // the root lost its last child
}

void MapTree::setLeaf(const octomap::OcTreeKey& key, unsigned depth, float log_odds) {
  // OccupancyOcTreeBase::setNodeValueRecurs stopped at `depth`: a missing child of a node that
  // has children (or was just made) is created, a pruned leaf on the way is expanded.
  bool created = false;
  if (!root) {
    root = new octomap::OcTreeNode();
    ++tree_size;
    created = true;
  }
  std::vector<octomap::OcTreeNode*> path;
  octomap::OcTreeNode* node = root;
  for (unsigned d = 0; d < depth; ++d) {
    const unsigned idx = octomap::computeChildIdx(key, static_cast<int>(tree_depth - 1 - d));
    bool made = false;
    if (!nodeChildExists(node, idx)) {
      if (!nodeHasChildren(node) && !created) {
        expandNode(node);
      } else {
        createNodeChild(node, idx);
        made = true;
      }
    }
    path.push_back(node);
    node = getNodeChild(node, idx);
    created = made;
  }
  if (nodeHasChildren(node)) throw std::logic_error("MapTree::setLeaf: the cube already holds finer nodes");
  node->setLogOdds(log_odds);
  for (auto it = path.rbegin(); it != path.rend(); ++it)
    if (!pruneNode(*it)) (*it)->updateOccupancyChildren();
}

void MapTree::updateSorted(uint64_t* begin, uint64_t* end, bool lazy) {
  if (begin == end) return;
  if (use_change_detection) {  // OcTree's own path keeps the changed keys
    for (const uint64_t* c = begin; c != end; ++c) updateNode(keyOfMorton(*c >> 1), (*c & 1) != 0, lazy);
    return;
  }
  bool created = false;
  if (!root) {
    root = new octomap::OcTreeNode();
    ++tree_size;
    created = true;
  }
  updateSortedRecurs(root, created, 0, begin, end, lazy);
}

bool MapTree::updateSortedRecurs(octomap::OcTreeNode* node, bool just_created, unsigned depth, uint64_t* begin,
                                 uint64_t* end, bool lazy) {
  if (!nodeHasChildren(node) && !just_created) {
    // A leaf of the tree as it was: updateNode's early abort leaves alone every key whose update
    // this leaf's value is already clamped against (nothing is expanded for it, no ancestor
    // pruned or updated); those kept stay sorted at the front of the run.
    const float v = node->getLogOdds();
    const auto left_alone = [&](uint64_t c) {
      const float u = (c & 1) ? prob_hit_log : prob_miss_log;
      return (u >= 0 && v >= clamping_thres_max) || (u <= 0 && v <= clamping_thres_min);
    };
    uint64_t* kept = begin;
    for (uint64_t* c = begin; c != end; ++c)
      if (!left_alone(*c)) *kept++ = *c;
    end = kept;
    if (begin == end) return false;
    if (depth == tree_depth) {
      updateNodeLogOdds(node, (*begin & 1) ? prob_hit_log : prob_miss_log);
      return true;
    }
    expandNode(node);  // a pruned leaf: what updateNodeRecurs does on the way down
  } else if (depth == tree_depth) {  // a leaf just made for its key
    updateNodeLogOdds(node, (*begin & 1) ? prob_hit_log : prob_miss_log);
    return true;
  }
  // The keys below each child are one run of the sorted codes.
  const unsigned shift = 3 * (tree_depth - 1 - depth) + 1;
  bool changed = false;
  for (uint64_t* c = begin; c != end;) {
    const unsigned pos = static_cast<unsigned>(*c >> shift) & 7;
    uint64_t* run = c + 1;
    while (run != end && (static_cast<unsigned>(*run >> shift) & 7) == pos) ++run;
    bool created = false;
    if (!nodeChildExists(node, pos)) {
      createNodeChild(node, pos);
      created = true;
    }
    changed |= updateSortedRecurs(getNodeChild(node, pos), created, depth + 1, c, run, lazy);
    c = run;
  }
  if (changed && !lazy && !pruneNode(node)) node->updateOccupancyChildren();
  return changed;
}

BlockMask::BlockMask(const std::set<uint64_t>& blocks, unsigned bits) : bits_(bits) {
  if (blocks.empty()) return;
  const auto coord = [](uint64_t b, int i) { return static_cast<unsigned>((b >> (32 - 16 * i)) & 0xFFFF); };
  unsigned hi[3] = {0, 0, 0};
  for (int i = 0; i < 3; ++i) lo_[i] = 0xFFFF;
  for (uint64_t b : blocks)
    for (int i = 0; i < 3; ++i) lo_[i] = std::min(lo_[i], coord(b, i)), hi[i] = std::max(hi[i], coord(b, i));
  for (int i = 0; i < 3; ++i) n_[i] = hi[i] - lo_[i] + 1;
  cells_.assign(static_cast<size_t>(n_[0]) * n_[1] * n_[2], 0);
  for (uint64_t b : blocks)
    cells_[(static_cast<size_t>(coord(b, 0) - lo_[0]) * n_[1] + (coord(b, 1) - lo_[1])) * n_[2] + (coord(b, 2) - lo_[2])] = 1;
}

bool BlockMask::meets(const octomap::OcTreeKey& lo, const octomap::OcTreeKey& hi) const {
  if (cells_.empty()) return false;
  unsigned a[3], b[3];
  for (int i = 0; i < 3; ++i) {
    // The box's block range, cut to the mask's.
    const unsigned from = static_cast<unsigned>(lo[i]) >> bits_, to = static_cast<unsigned>(hi[i]) >> bits_;
    if (to < lo_[i] || from >= lo_[i] + n_[i]) return false;
    a[i] = std::max(from, lo_[i]) - lo_[i];
    b[i] = std::min(to, lo_[i] + n_[i] - 1) - lo_[i];
  }
  for (unsigned x = a[0]; x <= b[0]; ++x)
    for (unsigned y = a[1]; y <= b[1]; ++y)
      for (unsigned z = a[2]; z <= b[2]; ++z)
        if (cells_[(static_cast<size_t>(x) * n_[1] + y) * n_[2] + z]) return true;
  return false;
}

std::vector<PackedLeaf> blockLeaves(const octomap::OcTree& tree, const octomap::OcTreeKey& lo, unsigned bits) {
  std::vector<PackedLeaf> out;
  const unsigned span = 1u << bits;
  const octomap::OcTreeKey hi(lo[0] + span - 1, lo[1] + span - 1, lo[2] + span - 1);
  const unsigned block_depth = kTreeDepth - bits;
  for (auto it = tree.begin_leafs_bbx(lo, hi), end = tree.end_leafs_bbx(); it != end; ++it) {
    // OctoMap's box iterator also gives a pruned leaf that only touches the box from below (its
    // test is one key wide on that side): only leaves inside the block, or holding all of it.
    const octomap::OcTreeKey k = it.getIndexKey();
    const unsigned size = 1u << (kTreeDepth - it.getDepth());
    bool overlaps = true;
    for (int i = 0; i < 3; ++i)
      overlaps = overlaps && static_cast<unsigned>(k[i]) + size > lo[i] && static_cast<unsigned>(k[i]) <= hi[i];
    if (!overlaps) continue;
    PackedLeaf l;
    l.log_odds = it->getLogOdds();
    if (it.getDepth() < block_depth) {
      l.key = lo;  // a pruned leaf containing the whole block
      l.depth = static_cast<uint8_t>(block_depth);
    } else {
      l.key = it.getIndexKey();
      l.depth = static_cast<uint8_t>(it.getDepth());
    }
    out.push_back(l);
  }
  return out;
}

OccupancyMap::OccupancyMap(const OccupancyParams& p, const KeyframeStore& store, Execution rebuilds)
    : p_(p), store_(store), worker_(rebuilds) {
  tree_ = makeTree(p);
  if (!(p.resolution_m > 0)) throw std::invalid_argument("octomap resolution must be positive");
  if (p.block_bits < 1 || p.block_bits > 10) throw std::invalid_argument("octomap block_bits must be in [1, 10]");
}

OccupancyMap::~OccupancyMap() = default;

std::unique_ptr<MapTree> OccupancyMap::makeTree(const OccupancyParams& p) {
  auto t = std::make_unique<MapTree>(p.resolution_m);
  configure(*t, p);
  return t;
}

void OccupancyMap::configure(octomap::OcTree& tree, const OccupancyParams& p) {
  octomap::OcTree* t = &tree;
  t->setProbHit(p.prob_hit);
  t->setProbMiss(p.prob_miss);
  t->setClampingThresMin(p.clamp_min);
  t->setClampingThresMax(p.clamp_max);
  t->setOccupancyThres(p.occupied_threshold);
}

void OccupancyMap::cast(MapTree& tree, const StoredKeyframe& kf, const Eigen::Isometry3d& T_map_body,
                        const OccupancyParams& p, InnerNodes inner, const BlockMask* only) {
  // OctoMap's insertPointCloud(discretize = true), with two ranges: returns up to max_range_m
  // mark their voxel occupied; the ray to each is carved free only up to free_range_m (the
  // cost grows with the square of the carved range). Occupied wins over free within a scan.
  const Eigen::Isometry3f T = T_map_body.cast<float>();
  const Eigen::Vector3f o_body = p.sensor_origin_body.cast<float>();
  const Eigen::Vector3f o = T * o_body;
  const octomap::point3d origin(o.x(), o.y(), o.z());
  const float min_r = static_cast<float>(p.min_range_m), max_r = static_cast<float>(p.max_range_m);
  const float free_r = static_cast<float>(std::min(p.free_range_m, p.max_range_m));
  // The voxels this scan hits, with what it saw in each, in a table; those its rays cross, in a
  // grid of flags around the origin (they lie within free_range_m of it), where the rays' voxels
  // are neighbours in memory and the ones near the origin, which every ray crosses, stay in the
  // cache. Both kept on the thread.
  enum : uint8_t { kHit = 1, kRayEnd = 2, kCrossed = 4 };
  thread_local KeyFlags seen;
  thread_local CrossedGrid crossed;
  seen.clear();
  octomap::OcTreeKey origin_key;
  if (tree.coordToKeyChecked(origin, origin_key))
    crossed.reset(origin_key, static_cast<unsigned>(std::ceil(free_r / tree.getResolution())) + 2);
  else
    crossed.disable();  // no ray can be cast (forEachRayKey refuses it); the hits inside still count
  const auto carve = [&](const octomap::point3d& end) {
    forEachRayKey(tree, origin, end, [&](uint64_t k) {
      if (!crossed.set(k)) seen.set(k, kCrossed);
    });
  };
  // A ray's voxels lie in the box of its two ends (the carve's end is on the segment to the
  // return, or the centre of the return's voxel): padded by a voxel, the box holds all of them.
  const float pad = static_cast<float>(tree.getResolution());
  const auto outside = [&](const Eigen::Vector3f& end) {
    const Eigen::Vector3f lo = o.cwiseMin(end).array() - pad, hi = o.cwiseMax(end).array() + pad;
    octomap::OcTreeKey klo, khi;
    if (!tree.coordToKeyChecked(octomap::point3d(lo.x(), lo.y(), lo.z()), klo) ||
        !tree.coordToKeyChecked(octomap::point3d(hi.x(), hi.y(), hi.z()), khi))
      return false;  // at the tree's edge: cast as usual
    return !only->meets(klo, khi);
  };
  for (const Point& q : kf.points) {
    const Eigen::Vector3f d = Eigen::Vector3f(q.x, q.y, q.z) - o_body;
    const float r = d.norm();
    if (r < min_r) continue;
    const Eigen::Vector3f m = T * Eigen::Vector3f(q.x, q.y, q.z);
    if (only && outside(r <= max_r ? m : Eigen::Vector3f(o + (m - o) * (free_r / r)))) continue;
    octomap::OcTreeKey key;
    if (r <= max_r) {
      if (!tree.coordToKeyChecked(octomap::point3d(m.x(), m.y(), m.z()), key)) continue;
      if (r <= free_r) {
        // One ray per voxel hit.
        if (!(seen.set(packKey(key), kHit | kRayEnd) & kRayEnd)) carve(tree.keyToCoord(key));
        continue;
      }
      seen.set(packKey(key), kHit);
    }
    const Eigen::Vector3f e = o + (m - o) * (free_r / r);
    carve(octomap::point3d(e.x(), e.y(), e.z()));
  }
  // Each voxel is updated once, so the order of the updates does not change the tree; in the
  // tree's own order (depth first: Morton order of the keys) each update walks from the root
  // down the nodes the one before it just walked.
  const bool lazy = inner == InnerNodes::Skip;
  thread_local std::vector<uint64_t> order, scratch;
  order.clear();
  order.reserve(seen.size());
  seen.forEach([&](uint64_t k, uint8_t f) {
    order.push_back(mortonOf(k) << 1 | static_cast<uint64_t>(f & kHit));
  });
  crossed.takeEach([&](uint64_t k) {
    if (!(seen.get(k) & kHit)) order.push_back(mortonOf(k) << 1);
  });
  radixSort(order, scratch);
  tree.updateSorted(order.data(), order.data() + order.size(), lazy);
}

std::set<OccupancyMap::BlockId> OccupancyMap::blocksOf(int64_t id, const Eigen::Isometry3d& T_map_body) const {
  const Eigen::AlignedBox3f& box = footprint_.at(id).body_box;
  Eigen::AlignedBox3d world;
  for (int c = 0; c < 8; ++c) world.extend(T_map_body * box.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c)).cast<double>());
  const double pad = p_.resolution_m;
  octomap::OcTreeKey lo, hi;
  const auto toKey = [&](const Eigen::Vector3d& v, octomap::OcTreeKey& k) {
    // Outside the tree's addressable cube (+-6.5 km at 0.2 m) nothing can be cast anyway.
    for (unsigned i = 0; i < 3; ++i) {
      const double half = tree_->getResolution() * 32768.0;
      const double c = std::clamp(v[i], -half + pad, half - pad);
      k[i] = tree_->coordToKey(c);
    }
  };
  toKey(world.min() - Eigen::Vector3d::Constant(pad), lo);
  toKey(world.max() + Eigen::Vector3d::Constant(pad), hi);
  const unsigned s = static_cast<unsigned>(p_.block_bits);
  std::set<BlockId> out;
  const auto block = [s](octomap::key_type k) { return static_cast<unsigned>(k) >> s; };
  for (unsigned x = block(lo[0]); x <= block(hi[0]); ++x)
    for (unsigned y = block(lo[1]); y <= block(hi[1]); ++y)
      for (unsigned z = block(lo[2]); z <= block(hi[2]); ++z)
        out.insert((BlockId(x) << 32) | (BlockId(y) << 16) | BlockId(z));
  return out;
}

double OccupancyMap::insert(int64_t id, const Eigen::Isometry3d& T_map_body) {
  double ms = 0;
  ScopedTimer timer(&ms);
  const auto kf = store_.get(id);
  Footprint f;
  const Eigen::Vector3f o = p_.sensor_origin_body.cast<float>();
  const float r = static_cast<float>(p_.max_range_m);
  f.body_box.extend(o);
  for (const Point& q : kf->points) {
    const Eigen::Vector3f d = Eigen::Vector3f(q.x, q.y, q.z) - o;
    const float n = d.norm();
    f.body_box.extend(n > r ? Eigen::Vector3f(o + d * (r / n)) : Eigen::Vector3f(o + d));
  }
  footprint_[id] = f;
  current_[id] = T_map_body;
  cast(*tree_, *kf, T_map_body, p_, InnerNodes::Update);
  for (BlockId b : blocksOf(id, T_map_body)) setContribution(b, id, T_map_body);
  if (job_) late_.emplace_back(id, T_map_body);
  return timer.elapsedMs();
}

std::set<OccupancyMap::BlockId> OccupancyMap::affected(const PoseMap& poses, const std::vector<int64_t>& candidates,
                                                       double max_t, double max_rot_rad, size_t* moved) const {
  const bool exact = max_t <= 0 && max_rot_rad <= 0;
  // cos of the largest rotation that is not a move: angle > max <=> (trace - 1) / 2 < cos(max).
  const double cos_max = std::cos(max_rot_rad);
  std::vector<int64_t> movers;
  std::set<BlockId> out;
  for (int64_t id : candidates) {
    const auto pose = poses.find(id);
    const auto blocks = blocks_of_.find(id);
    if (pose == poses.end() || blocks == blocks_of_.end()) continue;
    const Eigen::Isometry3d& T = pose->second;
    bool mover = false;
    for (BlockId b : blocks->second) {
      const Eigen::Isometry3d& cast_at = contributions_.at(b).at(id);
      bool far;
      if (exact) {
        far = cast_at.matrix() != T.matrix();
      } else {
        far = (cast_at.translation() - T.translation()).norm() > max_t ||
              0.5 * ((cast_at.linear().transpose() * T.linear()).trace() - 1) < cos_max;
      }
      if (!far) continue;
      out.insert(b);
      mover = true;
    }
    if (mover) movers.push_back(id);
  }
  for (int64_t id : movers) {
    const auto b = blocksOf(id, poses.at(id));
    out.insert(b.begin(), b.end());
  }
  if (moved) *moved = movers.size();
  return out;
}

void OccupancyMap::setContribution(BlockId b, int64_t id, const Eigen::Isometry3d& T) {
  contributions_[b][id] = T;
  blocks_of_[id].insert(b);
}

OccupancyMap::Job OccupancyMap::plan(std::set<BlockId> blocks, const PoseMap& poses, size_t moved) const {
  Job job;
  job.moved = moved;
  std::unordered_map<BlockId, size_t> last;  // block -> the last keyframe (index in job.keyframes) reaching it
  for (const auto& [id, f] : footprint_) {
    const auto it = poses.find(id);
    const Eigen::Isometry3d& T = it != poses.end() ? it->second : current_.at(id);
    std::vector<BlockId> outside;
    bool touches = false;
    for (BlockId b : blocksOf(id, T)) {
      if (!blocks.count(b)) {
        outside.push_back(b);
        continue;
      }
      touches = true;
      last[b] = job.keyframes.size();
    }
    if (!touches) continue;
    job.keyframes.emplace_back(id, T);
    job.outside.push_back(std::move(outside));
  }
  job.done_after.resize(job.keyframes.size());
  for (const auto& [b, i] : last) job.done_after[i].push_back(b);
  job.blocks = std::move(blocks);
  job.newest_id = footprint_.empty() ? -1 : footprint_.rbegin()->first;
  return job;
}

void OccupancyMap::castPruning(MapTree& tree, size_t* prune_at, const StoredKeyframe& kf, const Eigen::Isometry3d& T,
                               const OccupancyParams& p, const BlockMask& only) {
  cast(tree, kf, T, p, InnerNodes::Skip, &only);
  // Lazy casting prunes nothing: a rebuild of the whole park map grew its scratch tree to over a
  // gigabyte of finest-level voxels, most of them free space at the clamp. Pruning merges eight
  // equal siblings into their parent and a later cast expands them again with the same value, so
  // the leaves' values are those of the unpruned tree. Pruning when the tree has doubled since
  // the last time keeps its cost a constant share of the casting.
  if (tree.size() < *prune_at) return;
  tree.prune();
  *prune_at = std::max(p.scratch_prune_nodes, 2 * tree.size());
}

void OccupancyMap::split(Job& job) const {
  if (p_.rebuild_threads < 2 || job.blocks.size() < kSplitBlocks) return;
  // Block ids order by x first: the first half of them is a slab of lower x. A keyframe whose
  // rays reach both halves is cast in each, every ray into the half it reaches (BlockMask).
  std::set<BlockId> low, high;
  for (BlockId b : job.blocks) (low.size() < job.blocks.size() / 2 ? low : high).insert(b);
  job.halves.push_back(plan(std::move(low), current_, job.moved));
  job.halves.push_back(plan(std::move(high), current_, job.moved));
}

void OccupancyMap::runJob(Job& job, const KeyframeStore& store, const OccupancyParams& p) {
  ScopedTimer timer(&job.worker_ms);
  if (!job.halves.empty()) {
    std::exception_ptr error;
    runSideBySide(
        2, [&] { runJob(job.halves[0], store, p); },
        [&] {
          try {
            runJob(job.halves[1], store, p);
          } catch (...) {
            error = std::current_exception();
          }
        });
    if (error) std::rethrow_exception(error);
    for (Job& half : job.halves)
      for (auto& [b, leaves] : half.leaves) job.leaves[b] = std::move(leaves);
    job.halves.clear();
    return;
  }
  // A block is complete once the last keyframe reaching it is cast: its leaves are taken out of
  // the scratch tree then, so that the tree holds only the blocks still being cast into.
  auto scratch = makeTree(p);
  size_t prune_at = p.scratch_prune_nodes;
  const unsigned s = static_cast<unsigned>(p.block_bits);
  const BlockMask only(job.blocks, s);  // rays that reach no block of the job are not cast
  for (size_t i = 0; i < job.keyframes.size(); ++i) {
    const auto& [id, T] = job.keyframes[i];
    castPruning(*scratch, &prune_at, *store.get(id), T, p, only);
    for (BlockId b : job.done_after[i]) {
      job.leaves[b] = blockLeaves(*scratch, blockKey(b, s), s);
      scratch->eraseCube(blockKey(b, s), kTreeDepth - s);
    }
    // Its rays reach blocks the job does not rebuild too: nothing there is copied, so it goes
    // at once (the park's final rebuild held 230 MiB of it).
    for (BlockId b : job.outside[i]) scratch->eraseCube(blockKey(b, s), kTreeDepth - s);
  }
}

void OccupancyMap::castLate(Job& job, const std::vector<std::pair<int64_t, Eigen::Isometry3d>>& late,
                            const std::set<BlockId>& reached, const KeyframeStore& store, const OccupancyParams& p) {
  // The rebuilt leaves of the blocks they reach, back into a tree, and the late keyframes cast on
  // top in the order they came (their updates elsewhere are not copied: the map has them).
  auto scratch = makeTree(p);
  for (BlockId b : reached)
    for (const PackedLeaf& l : job.leaves[b]) scratch->setLeaf(l.key, l.depth, l.log_odds);
  size_t prune_at = p.scratch_prune_nodes;
  const unsigned s = static_cast<unsigned>(p.block_bits);
  const BlockMask only(reached, s);
  for (const auto& [id, T] : late) castPruning(*scratch, &prune_at, *store.get(id), T, p, only);
  for (BlockId b : reached) job.leaves[b] = blockLeaves(*scratch, blockKey(b, s), s);
}

std::vector<std::pair<int64_t, Eigen::Isometry3d>> OccupancyMap::lateReaching(const Job& job,
                                                                              std::set<BlockId>* reached) const {
  std::vector<std::pair<int64_t, Eigen::Isometry3d>> out;
  for (size_t i = job.late_seen; i < late_.size(); ++i) {
    const auto& [id, T] = late_[i];
    bool reaches = false;
    for (BlockId b : blocksOf(id, T)) {
      if (!job.blocks.count(b)) continue;
      reaches = true;
      reached->insert(b);
    }
    if (reaches) out.emplace_back(id, T);
  }
  return out;
}

RebuildReport OccupancyMap::apply(Job& job) {
  double ms = 0;
  {
    ScopedTimer timer(&ms);
    // Keyframes inserted while the worker ran reach the blocks too: cast after the others (the
    // worker cast the first of them in its late rounds), in the order they were inserted.
    std::vector<std::pair<int64_t, Eigen::Isometry3d>> late = std::move(job.late_cast);
    std::set<BlockId> reached;
    const auto rest = lateReaching(job, &reached);
    if (!rest.empty()) castLate(job, rest, reached, store_, p_);
    late.insert(late.end(), rest.begin(), rest.end());
    const unsigned s = static_cast<unsigned>(p_.block_bits);
    for (BlockId b : job.blocks) {
      tree_->eraseCube(blockKey(b, s), kTreeDepth - s);
      for (const PackedLeaf& l : job.leaves[b]) tree_->setLeaf(l.key, l.depth, l.log_odds);
      if (const auto old = contributions_.find(b); old != contributions_.end()) {
        for (const auto& [id, T] : old->second) blocks_of_[id].erase(b);
        contributions_.erase(old);
      }
    }
    for (const auto* list : {&job.keyframes, &late})
      for (const auto& [id, T] : *list)
        for (BlockId b : blocksOf(id, T))
          if (job.blocks.count(b)) setContribution(b, id, T);
  }
  RebuildReport r;
  r.blocks = job.blocks.size();
  r.keyframes = job.keyframes.size();
  r.moved = job.moved;
  r.ms = job.worker_ms + ms;
  reports_.push_back(r);
  return r;
}

void OccupancyMap::start(Job job) {
  split(job);
  job_ = std::make_unique<Job>(std::move(job));
  late_.clear();
  worker_.start([this] { runJob(*job_, store_, p_); });
}

std::optional<RebuildReport> OccupancyMap::waitAndApply() {
  if (!job_) return std::nullopt;
  worker_.wait();
  const RebuildReport r = apply(*job_);
  job_.reset();
  late_.clear();
  // Poses that changed meanwhile: the blocks just rebuilt may need it again.
  if (!changed_.empty()) updatePoses({});
  return r;
}

void OccupancyMap::updatePoses(const PoseMap& poses) {
  for (const auto& [id, T] : poses) {
    auto it = current_.find(id);
    if (it == current_.end() || it->second.matrix() == T.matrix()) continue;
    it->second = T;
    changed_.insert(id);
  }
  if (job_ || changed_.empty()) return;
  const auto period = static_cast<int64_t>(p_.rebuild_period_s * 1e6);
  if (now_ >= 0 && last_start_ >= 0 && now_ - last_start_ < period) {
    if (held_since_ < 0) {
      held_since_ = now_;
      ++held_;
    }
    return;
  }
  held_since_ = -1;
  const std::vector<int64_t> candidates(changed_.begin(), changed_.end());
  changed_.clear();
  size_t moved = 0;
  auto blocks = affected(current_, candidates, p_.rebuild_translation_m, p_.rebuild_rotation_deg * M_PI / 180, &moved);
  if (blocks.empty()) return;
  last_start_ = now_;
  start(plan(std::move(blocks), current_, moved));
  if (worker_.done()) waitAndApply();  // it ran inline (or was quicker than this line)
}

void OccupancyMap::advanceClock(int64_t utime) {
  now_ = std::max(now_, utime);
  if (held_since_ >= 0) updatePoses({});
}

std::optional<RebuildReport> OccupancyMap::poll() {
  if (!job_ || !worker_.done()) return std::nullopt;
  if (late_.size() - job_->late_seen > kLateOnApply && job_->late_rounds < kMaxLateRounds) {
    // Many keyframes came while it ran: the worker casts those that reach its blocks, then
    // the next poll looks again.
    worker_.wait();
    std::set<BlockId> reached;
    auto todo = lateReaching(*job_, &reached);
    job_->late_seen = late_.size();
    ++job_->late_rounds;
    job_->late_cast.insert(job_->late_cast.end(), todo.begin(), todo.end());
    late_on_worker_ += todo.size();
    Job* job = job_.get();
    worker_.start([this, job, todo = std::move(todo), reached = std::move(reached)] {
      double ms = 0;
      {
        ScopedTimer timer(&ms);
        if (!todo.empty()) castLate(*job, todo, reached, store_, p_);
      }
      job->worker_ms += ms;
    });
    return std::nullopt;
  }
  return waitAndApply();
}

std::optional<RebuildReport> OccupancyMap::finalize(const PoseMap& poses) {
  if (job_) {
    worker_.wait();
    apply(*job_);
    job_.reset();
    late_.clear();
  }
  changed_.clear();
  held_since_ = -1;
  for (const auto& [id, T] : poses)
    if (footprint_.count(id)) current_[id] = T;
  std::vector<int64_t> all;
  for (const auto& [id, f] : footprint_) all.push_back(id);
  size_t moved = 0;
  auto blocks = affected(current_, all, 0, 0, &moved);
  if (blocks.empty()) return std::nullopt;
  if (2 * blocks.size() >= contributions_.size()) {
    // Most of the map moved (the last global solve moves every keyframe a little): cast it all
    // again into a fresh tree, the old one gone first, so no second tree is in memory.
    double ms = 0;
    {
      ScopedTimer timer(&ms);
      tree_ = makeTree(p_);
      contributions_.clear();
      blocks_of_.clear();
      if (p_.rebuild_threads >= 2) {
        // Every block at the final poses as one job, in two halves side by side (nothing else
        // runs now); its packed leaves make the fresh tree.
        std::set<BlockId> every;
        for (const auto& [id, T] : current_) {
          const auto b = blocksOf(id, T);
          every.insert(b.begin(), b.end());
        }
        Job job = plan(std::move(every), current_, moved);
        split(job);
        runJob(job, store_, p_);
        for (auto& [b, leaves] : job.leaves) {
          for (const PackedLeaf& l : leaves) tree_->setLeaf(l.key, l.depth, l.log_odds);
          std::vector<PackedLeaf>().swap(leaves);
        }
      } else {
        for (const auto& [id, T] : current_) cast(*tree_, *store_.get(id), T, p_, InnerNodes::Update);
      }
      for (const auto& [id, T] : current_)
        for (BlockId b : blocksOf(id, T)) setContribution(b, id, T);
    }
    RebuildReport r{contributions_.size(), current_.size(), moved, ms, /*at_end=*/true};
    reports_.push_back(r);
    return r;
  }
  Job job = plan(std::move(blocks), current_, moved);
  split(job);
  job_ = std::make_unique<Job>(std::move(job));
  late_.clear();
  runJob(*job_, store_, p_);
  RebuildReport r = apply(*job_);
  job_.reset();
  r.at_end = reports_.back().at_end = true;
  return r;
}

void OccupancyMap::metricBounds(Eigen::Vector3d* min, Eigen::Vector3d* max) const {
  if (tree_->size() == 0) {
    min->setZero();
    max->setZero();
    return;
  }
  min->setConstant(std::numeric_limits<double>::max());
  max->setConstant(-std::numeric_limits<double>::max());
  // The same arithmetic as OcTreeBaseImpl's const getMetricMin / getMetricMax (centre -/+ half
  // the leaf's size), so the bounds are theirs bit for bit.
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    const double half = it.getSize() / 2.0;
    const Eigen::Vector3d c(it.getX(), it.getY(), it.getZ());
    for (int i = 0; i < 3; ++i) {
      (*min)[i] = std::min((*min)[i], c[i] - half);
      (*max)[i] = std::max((*max)[i], c[i] + half);
    }
  }
}

std::string OccupancyMap::binary() const {
  std::ostringstream os(std::ios::binary);
  tree_->writeBinaryConst(os);
  return os.str();
}

void OccupancyMap::writeBt(const std::filesystem::path& path) const {
  AtomicFile f(path);
  errno = 0;
  if (!tree_->writeBinaryConst(f.tempPath().string()))
    throw std::runtime_error(path.string() + ": OctoMap could not write its temporary file: " + writeError(errno));
  f.commit();
}

TreeDifference compareTrees(const octomap::OcTree& a, const octomap::OcTree& b, float tol) {
  TreeDifference d;
  const auto oneWay = [&](const octomap::OcTree& x, const octomap::OcTree& y, size_t& only) {
    for (auto it = x.begin_leafs(), end = x.end_leafs(); it != end; ++it)
      forEachVoxel(it.getIndexKey(), it.getDepth(), [&](const octomap::OcTreeKey& key) {
        ++d.compared;
        const octomap::OcTreeNode* other = y.search(key);
        if (!other) {
          ++only;
          return;
        }
        const double diff = std::abs(other->getLogOdds() - it->getLogOdds());
        d.max_logodds_diff = std::max(d.max_logodds_diff, diff);
        if (diff > tol) ++d.different;
      });
  };
  oneWay(a, b, d.only_in_a);
  oneWay(b, a, d.only_in_b);
  return d;
}

}  // namespace gcslam::mapping
