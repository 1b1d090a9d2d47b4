// Mapping: the keyframe store's spill files, the OctoMap on a known box scene, keyframes moved by
// the optimiser in both maps, a rebuilt region against a map made from scratch, the map of the
// true poses against the true world, gcslam map's re-export and the parameter checks.
#include <gtest/gtest.h>

#include <tuple>

#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <thread>

#include "gcslam/common/checkpoint_writer.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/mapping/map_accuracy.hpp"
#include "gcslam/mapping/map_files.hpp"
#include "gcslam/mapping/mapper.hpp"
#include "gcslam/simulator/sensors.hpp"
#include "gcslam/simulator/simulator.hpp"
#include "gcslam/simulator/world.hpp"

using namespace gcslam;
using namespace gcslam::mapping;
namespace fs = std::filesystem;

namespace {

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("gcslam_mapping_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

Eigen::Isometry3d pose(double x, double y, double z, double yaw = 0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

/// One sweep of a body standing still at T_world_body, in the body frame (the LiDAR at the body).
StoredKeyframe standingScan(const sim::World& w, sim::LidarSim& lidar, const Eigen::Isometry3d& T_world_body,
                            int64_t id) {
  const Eigen::Vector3d ypr = T_world_body.linear().eulerAngles(2, 1, 0);
  std::vector<sim::PoseSample> samples;
  for (int i = 0; i < 8; ++i) samples.push_back({i * 0.05, T_world_body.translation(), ypr});
  const sim::SplineTrajectory traj(samples, 0.05);
  const LidarScan s = lidar.scan(w, traj, 0.1, 0);
  StoredKeyframe kf;
  kf.id = id;
  kf.utime = id * 100000;
  const Eigen::Isometry3f T = s.T_body_lidar.cast<float>();
  for (const auto& p : s.points) {
    const Eigen::Vector3f b = T * Eigen::Vector3f(p.x, p.y, p.z);
    kf.points.push_back({b.x(), b.y(), b.z(), p.intensity});
  }
  return kf;
}

/// A box scene: flat ground at z = 0 and a 2 m x 4 m x 3 m block 10 m ahead of the origin.
std::unique_ptr<sim::World> boxScene() {
  return sim::makeBoxWorld({{{10, -2, 0}, {12, 2, 3}, sim::Material::Building}}, 0.0);
}

OccupancyParams testOctomap() {
  OccupancyParams p;
  p.resolution_m = 0.2;
  p.max_range_m = 25;
  p.scratch_prune_nodes = 2000;  // rebuilds prune their scratch trees in these small scenes too
  return p;
}

/// The two trees write the same bytes (OctoMap's binary format: structure and occupancy).
bool sameBinary(const octomap::OcTree& a, const octomap::OcTree& b) {
  std::ostringstream x(std::ios::binary), y(std::ios::binary);
  a.writeBinaryConst(x);
  b.writeBinaryConst(y);
  return x.str() == y.str();
}

/// The keyframe the odometry would publish for a scan's cloud taken at `T_odom_body`.
Keyframe keyframeOf(const StoredKeyframe& kf, const Eigen::Isometry3d& T_odom_body) {
  Keyframe k;
  k.id = kf.id;
  k.utime = kf.utime;
  k.T_odom_body = T_odom_body;
  for (const Point& q : kf.points) {
    k.cloud.emplace_back(q.x, q.y, q.z);
    k.intensity.push_back(q.intensity);
  }
  return k;
}

SurfaceDistance worldDistance(const sim::World& w) {
  return [&w](const std::vector<Eigen::Vector3d>& pts) { return w.distanceToSurface(pts, 5.0); };
}

}  // namespace

TEST(KeyframeStore, SpilledKeyframesReadBackIdenticalAndCorruptFilesAreNamed) {
  const fs::path dir = tempDir("store");
  std::mt19937 rng(3);
  std::normal_distribution<float> n(0, 10);
  std::vector<StoredKeyframe> made;
  // Cap of about two keyframes: the rest goes to disk.
  KeyframeStore store(StoreParams{2 * (1000 * sizeof(Point) + sizeof(StoredKeyframe)) + 10, dir});
  for (int64_t id = 0; id < 8; ++id) {
    StoredKeyframe kf;
    kf.id = id;
    kf.utime = 1000 + id;
    for (int i = 0; i < 1000; ++i) kf.points.push_back({n(rng), n(rng), n(rng), static_cast<float>(i % 255)});
    made.push_back(kf);
    store.add(kf);
  }
  EXPECT_EQ(store.size(), 8u);
  EXPECT_GE(store.spilled(), 6u);
  EXPECT_LE(store.bytesInMemory(), 2 * (1000 * sizeof(Point) + sizeof(StoredKeyframe)) + 10);
  for (const auto& kf : made) {
    const auto back = store.get(kf.id);
    ASSERT_EQ(back->points.size(), kf.points.size());
    EXPECT_EQ(back->utime, kf.utime);
    EXPECT_EQ(std::memcmp(back->points.data(), kf.points.data(), kf.points.size() * sizeof(Point)), 0);
  }
  EXPECT_THROW(store.add(made[3]), std::invalid_argument);  // ids must increase
  store.persistAll();
  const auto reopened = KeyframeStore::open(dir);
  EXPECT_EQ(reopened->ids(), store.ids());
  EXPECT_EQ(reopened->get(7)->points.size(), 1000u);

  // A flipped byte in the points, and a truncated file: each error names the file.
  const fs::path f = KeyframeStore::fileOf(dir, 2);
  std::string bytes = readFile(f);
  bytes[100] ^= 0x5a;
  writeFileAtomic(f, bytes);
  try {
    KeyframeStore::readFile(f);
    FAIL() << "a corrupt keyframe file was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(f.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos) << e.what();
  }
  writeFileAtomic(f, bytes.substr(0, 50));
  try {
    KeyframeStore::readFile(f);
    FAIL() << "a truncated keyframe file was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(f.string() + ": byte"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(Occupancy, BoxSceneIsFreeInFrontOccupiedOnItsFaceAndUnknownBehind) {
  const auto w = boxScene();
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 1);
  KeyframeStore store(StoreParams{});
  OccupancyMap map(testOctomap(), store);
  for (int64_t i = 0; i < 3; ++i) {
    const Eigen::Isometry3d T = pose(0, -1.0 + i, 1.0);
    store.add(standingScan(*w, lidar, T, i));
    map.insert(i, T);
  }
  const octomap::OcTree& t = map.tree();
  const auto state = [&](double x, double y, double z) {
    const octomap::OcTreeNode* n = t.search(x, y, z);
    return n ? (t.isNodeOccupied(n) ? "occupied" : "free") : "unknown";
  };
  EXPECT_STREQ(state(5, 0, 1.0), "free");       // between the sensor and the block
  EXPECT_STREQ(state(10.05, 0, 1.0), "occupied");  // the block's front face
  int face = 0;  // the face at y = 1.5, every voxel from the ground to the roof
  for (double z = 0.1; z < 3; z += 0.2) face += std::string(state(10.05, 1.5, z)) == "occupied";
  EXPECT_GE(face, 5);
  EXPECT_STREQ(state(11.5, 0, 1.5), "unknown");  // inside the block
  EXPECT_STREQ(state(16, 0, 1.0), "unknown");    // in its shadow
  EXPECT_STREQ(state(6.3, 0, 0.1), "occupied");  // the ground where the -9 deg ring meets it
  EXPECT_STREQ(state(0, 0, 30), "unknown");      // beyond the rays
  // The bounds GCSLAM_OCTOMAP carries, in one pass: OctoMap's own two, bit for bit.
  Eigen::Vector3d lo, hi, lo_ref, hi_ref;
  map.metricBounds(&lo, &hi);
  t.getMetricMin(lo_ref.x(), lo_ref.y(), lo_ref.z());
  t.getMetricMax(hi_ref.x(), hi_ref.y(), hi_ref.z());
  EXPECT_EQ(lo, lo_ref);
  EXPECT_EQ(hi, hi_ref);
  EXPECT_LT(lo.x(), 0.0);
  EXPECT_GT(hi.x(), 10.0);
}

TEST(Occupancy, RayKeysAreOctoMapsOwnInTheirOrder) {
  // forEachRayKey replaces OcTree::computeRayKeys in every cast: the same keys in the same order,
  // on rays of every kind: random, along an axis, ending on a voxel border, inside one voxel,
  // along diagonals (ties), near the tree's lower and upper edges, with an end outside the tree.
  octomap::OcTree tree(0.2);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<std::pair<octomap::point3d, octomap::point3d>> rays;
  for (int i = 0; i < 3000; ++i) {
    const octomap::point3d o(40 * u(rng), 40 * u(rng), 5 * u(rng));
    const float len = 12 * std::fabs(u(rng));
    rays.emplace_back(o, o + octomap::point3d(u(rng), u(rng), 0.3f * u(rng)).normalized() * len);
  }
  for (int axis = 0; axis < 3; ++axis)
    for (const float sign : {-1.0f, 1.0f}) {
      octomap::point3d d(0, 0, 0);
      d(axis) = sign * 7.3f;
      rays.emplace_back(octomap::point3d(0.05f, -0.13f, 0.31f), octomap::point3d(0.05f, -0.13f, 0.31f) + d);
    }
  // From a voxel's centre along its diagonals: the distances to the next borders tie at every step.
  for (const auto& d : {octomap::point3d(1, 1, 0), octomap::point3d(1, 1, 1), octomap::point3d(-1, 1, 0),
                        octomap::point3d(0, -1, -1), octomap::point3d(-1, -1, 1)})
    rays.emplace_back(octomap::point3d(0.1f, 0.1f, 0.1f), octomap::point3d(0.1f, 0.1f, 0.1f) + d * 4.0f);
  rays.emplace_back(octomap::point3d(0, 0, 0), octomap::point3d(1.0f, 0.4f, 0.2f));  // ends on borders
  rays.emplace_back(octomap::point3d(0.01f, 0.01f, 0.01f), octomap::point3d(0.02f, 0.03f, 0.01f));
  const float edge = 0.2f * 32768;
  rays.emplace_back(octomap::point3d(-edge + 0.5f, 3, 1), octomap::point3d(-edge + 0.01f, 1, 0));
  rays.emplace_back(octomap::point3d(edge - 0.5f, 3, 1), octomap::point3d(edge - 0.01f, -1, 2));
  rays.emplace_back(octomap::point3d(0, 0, 0), octomap::point3d(edge + 5, 0, 0));  // outside
  size_t keys = 0;
  octomap::KeyRay ray;
  for (const auto& [o, e] : rays) {
    std::vector<uint64_t> ours;
    const bool ok = forEachRayKey(tree, o, e, [&](uint64_t k) { ours.push_back(k); });
    ASSERT_EQ(ok, tree.computeRayKeys(o, e, ray)) << o << " -> " << e;
    std::vector<uint64_t> theirs;
    for (const auto& k : ray) theirs.push_back(packKey(k));
    ASSERT_EQ(ours, theirs) << o << " -> " << e;
    keys += ours.size();
    for (uint64_t k : ours) ASSERT_EQ(packKey(unpackKey(k)), k);
  }
  EXPECT_GT(keys, 100000u);
}

/// A keyframe cast as OctoMap's own sets and rays would: the occupied, ray-end and free keys in
/// octomap::KeySet, every ray by computeRayKeys, the free ones updated before the occupied ones.
void castWithOctoMapsSets(octomap::OcTree& tree, const StoredKeyframe& kf, const Eigen::Isometry3d& T_map_body,
                          const OccupancyParams& p, bool lazy) {
  const Eigen::Isometry3f T = T_map_body.cast<float>();
  const Eigen::Vector3f o_body = p.sensor_origin_body.cast<float>(), o = T * o_body;
  const octomap::point3d origin(o.x(), o.y(), o.z());
  const float min_r = float(p.min_range_m), max_r = float(p.max_range_m);
  const float free_r = float(std::min(p.free_range_m, p.max_range_m));
  octomap::KeySet occupied, ends, free;
  octomap::KeyRay ray;
  const auto carve = [&](const octomap::point3d& end) {
    if (tree.computeRayKeys(origin, end, ray)) free.insert(ray.begin(), ray.end());
  };
  for (const Point& q : kf.points) {
    const float r = (Eigen::Vector3f(q.x, q.y, q.z) - o_body).norm();
    if (r < min_r) continue;
    const Eigen::Vector3f m = T * Eigen::Vector3f(q.x, q.y, q.z);
    octomap::OcTreeKey key;
    if (r <= max_r) {
      if (!tree.coordToKeyChecked(octomap::point3d(m.x(), m.y(), m.z()), key)) continue;
      occupied.insert(key);
      if (r <= free_r) {
        if (ends.insert(key).second) carve(tree.keyToCoord(key));
        continue;
      }
    }
    const Eigen::Vector3f e = o + (m - o) * (free_r / r);
    carve(octomap::point3d(e.x(), e.y(), e.z()));
  }
  for (const auto& k : free)
    if (!occupied.count(k)) tree.updateNode(k, false, lazy);
  for (const auto& k : occupied) tree.updateNode(k, true, lazy);
}

TEST(Occupancy, ACastIsTheCastOfOctoMapsOwnSetsAndRaysByteForByte) {
  // The cast keeps its voxels in a table and a grid about the origin and updates them in the
  // tree's order; none of that may change the tree. Six keyframes into one tree (voxels reach
  // both clamps, pruned leaves meet later casts), with the inner nodes updated and lazily, at the defaults, with
  // a free range too wide for the grid (every voxel in the table), and at a fine resolution.
  const auto w = boxScene();
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 2);
  std::vector<StoredKeyframe> kfs;
  std::vector<Eigen::Isometry3d> poses;
  for (int64_t i = 0; i < 6; ++i) {
    poses.push_back(pose(0.5 * i, -1.0 + 0.3 * i, 1.0, 0.1 * i));
    kfs.push_back(standingScan(*w, lidar, poses.back(), i));
  }
  OccupancyParams defaults = testOctomap();
  OccupancyParams wide = defaults;
  wide.free_range_m = wide.max_range_m = 40;  // 2 * 202 + 1 keys a side: beyond the grid
  OccupancyParams fine = defaults;
  fine.resolution_m = 0.05;
  fine.free_range_m = 3;
  for (const OccupancyParams& q : {defaults, wide, fine})
    for (const auto inner : {OccupancyMap::InnerNodes::Update, OccupancyMap::InnerNodes::Skip}) {
      const auto ours = OccupancyMap::makeTree(q), reference = OccupancyMap::makeTree(q);
      for (size_t i = 0; i < kfs.size(); ++i) {
        OccupancyMap::cast(*ours, kfs[i], poses[i], q, inner);
        castWithOctoMapsSets(*reference, kfs[i], poses[i], q, inner == OccupancyMap::InnerNodes::Skip);
        ASSERT_TRUE(sameBinary(*ours, *reference))
            << "keyframe " << i << ", resolution " << q.resolution_m << ", free range " << q.free_range_m
            << ", lazy " << (inner == OccupancyMap::InnerNodes::Skip);
        if (inner == OccupancyMap::InnerNodes::Skip) {
          // As a rebuild's scratch tree is: lazy casts meet the leaves an earlier prune made.
          ours->prune();
          reference->prune();
        }
      }
      EXPECT_GT(reference->getNumLeafNodes(), 1000u);
    }
}

TEST(Occupancy, AKeyframeMovedByTheGraphMovesItsPointsInBothMapsAndTheRebuildEqualsAMapFromScratch) {
  const auto w = boxScene();
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 2);
  const fs::path dir = tempDir("moved");
  KeyframeStore store(StoreParams{1 << 20, dir / "keyframes"});
  OccupancyParams q = testOctomap();
  OccupancyMap map(q, store, Execution::Background);  // the worker thread
  PoseMap truth;
  for (int64_t i = 0; i < 12; ++i) {
    truth[i] = pose(-20 + 2.0 * i, 0.5 * std::sin(i), 1.0, 0.05 * i);
    store.add(standingScan(*w, lidar, truth[i], i));
  }
  // The odometry's poses: keyframe 6 and later drifted by 0.8 m along y and 0.3 m up (the graph
  // will fix it).
  PoseMap drifted = truth;
  for (int64_t i = 6; i < 12; ++i) drifted[i].translation() += Eigen::Vector3d(0, 0.8, 0.3);
  for (const auto& [id, T] : drifted) map.insert(id, T);
  const octomap::OcTree& t = map.tree();
  const octomap::OcTreeNode* ghost = t.search(10.05, 2.5, 1.5);  // the face drawn 0.8 m too far left
  ASSERT_TRUE(ghost) << "no ghost wall to remove";
  ASSERT_TRUE(ghost && t.isNodeOccupied(ghost));

  map.updatePoses(truth);
  EXPECT_TRUE(map.rebuilding());
  for (int i = 0; i < 600 && !map.poll(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(map.rebuilds().size(), 1u);
  EXPECT_EQ(map.rebuilds()[0].moved, 6u);
  // Enough blocks to be cast as two halves side by side (rebuild_threads 2, the default).
  ASSERT_EQ(q.rebuild_threads, 2);
  EXPECT_GE(map.rebuilds()[0].blocks, OccupancyMap::kSplitBlocks);
  const octomap::OcTreeNode* gone = t.search(10.05, 2.5, 1.5);
  EXPECT_TRUE(!gone || !t.isNodeOccupied(gone)) << "the old wall is still in the map";

  // The same as a map made from scratch at the corrected poses, voxel for voxel.
  const auto scratch = OccupancyMap::makeTree(q);
  for (const auto& [id, T] : truth) OccupancyMap::cast(*scratch, *store.get(id), T, q, OccupancyMap::InnerNodes::Update);
  const TreeDifference d = compareTrees(t, *scratch);
  EXPECT_GT(d.compared, 10000u);
  EXPECT_EQ(d.different, 0u);
  EXPECT_EQ(d.only_in_a, 0u);
  EXPECT_EQ(d.only_in_b, 0u);
  // Node for node, too: the rebuilt blocks went in pruned, as casting prunes them.
  EXPECT_EQ(t.size(), scratch->size());
  EXPECT_TRUE(sameBinary(t, *scratch));

  // The point map follows the poses too: keyframe 8's points move by the correction.
  PointMapParams cp;
  cp.voxel_m = 0.05;
  const auto at_drift = buildPointMap(store, {{8, drifted[8]}}, cp);
  const auto at_truth = buildPointMap(store, {{8, truth[8]}}, cp);
  ASSERT_EQ(at_drift.size(), at_truth.size());
  double dy = 0;
  for (size_t i = 0; i < at_truth.size(); ++i) dy += at_drift[i].y - at_truth[i].y;
  EXPECT_NEAR(dy / at_truth.size(), 0.8, 0.02);  // the same voxels shifted: the correction
  const auto on = cloudAccuracy(at_truth, worldDistance(*w)), off = cloudAccuracy(at_drift, worldDistance(*w));
  EXPECT_LT(on.distance.p95_m, 0.05);
  EXPECT_GT(off.distance.median_m, 0.25);
  fs::remove_all(dir);
}

TEST(Occupancy, ACastLimitedToSomeBlocksLeavesOutRaysAndIsTheWholeCastInsideThem) {
  // A rebuild casts only the rays that reach its blocks: inside them the tree must be the one the
  // whole keyframe makes, and the rays elsewhere must really be left out.
  const auto w = boxScene();
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 4);
  const Eigen::Isometry3d T = pose(0, -1.0, 1.0, 0.3);
  const StoredKeyframe kf = standingScan(*w, lidar, T, 0);
  const OccupancyParams q = testOctomap();
  const unsigned bits = static_cast<unsigned>(q.block_bits);
  const auto whole = OccupancyMap::makeTree(q), limited = OccupancyMap::makeTree(q);
  OccupancyMap::cast(*whole, kf, T, q, OccupancyMap::InnerNodes::Update);
  // Two blocks: the one holding the box's front face (x 10 m) and one on the ground behind the
  // sensor, 12.8 m blocks.
  std::set<uint64_t> blocks;
  for (const auto& [x, y, z] : {std::tuple{10.05, 0.0, 1.0}, std::tuple{-6.0, 2.0, 0.1}}) {
    const octomap::OcTreeKey k = whole->coordToKey(x, y, z);
    blocks.insert((uint64_t(k[0] >> bits) << 32) | (uint64_t(k[1] >> bits) << 16) | uint64_t(k[2] >> bits));
  }
  ASSERT_EQ(blocks.size(), 2u);
  const BlockMask mask(blocks, bits);
  OccupancyMap::cast(*limited, kf, T, q, OccupancyMap::InnerNodes::Update, &mask);
  for (uint64_t b : blocks) {
    const octomap::OcTreeKey lo(static_cast<octomap::key_type>((b >> 32) << bits),
                                static_cast<octomap::key_type>(((b >> 16) & 0xFFFF) << bits),
                                static_cast<octomap::key_type>((b & 0xFFFF) << bits));
    const auto a = blockLeaves(*whole, lo, bits), l = blockLeaves(*limited, lo, bits);
    ASSERT_GT(a.size(), 100u);
    ASSERT_EQ(a.size(), l.size());
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(a[i].key, l[i].key);
      EXPECT_EQ(a[i].depth, l[i].depth);
      EXPECT_EQ(a[i].log_odds, l[i].log_odds);
    }
  }
  EXPECT_LT(limited->getNumLeafNodes(), whole->getNumLeafNodes() / 2) << "the rays elsewhere were cast too";
  // The mask's own answers: a box inside a block, one between them, one spanning both.
  const auto key = [&](double x, double y, double z) { return whole->coordToKey(x, y, z); };
  EXPECT_TRUE(mask.meets(key(10.0, 0.0, 1.0), key(10.1, 0.1, 1.1)));
  EXPECT_FALSE(mask.meets(key(40.0, 40.0, 1.0), key(41.0, 41.0, 2.0)));
  EXPECT_TRUE(mask.meets(key(-7.0, -1.0, 0.0), key(11.0, 1.0, 1.0)));
}

TEST(Occupancy, APackedBlockPutBackLeafByLeafIsTheTreeItCameFrom) {
  // A rebuilt block travels as packed leaves and goes back with one node per leaf: the tree must
  // be the one that setting each voxel makes, pruned alike, whatever the leaves' sizes.
  MapTree voxels(0.2), leaves(0.2);
  const unsigned bits = 4;
  const octomap::key_type base = 32768;
  const auto valueAt = [](unsigned x, unsigned y, unsigned z) -> float {
    if (x < 8 && y < 8 && z < 8) return -0.4f;       // a free octant: one pruned leaf
    if (x >= 8 && y < 8 && z < 4) return 2.0f;       // half an octant: pruned below it
    if ((x + 2 * y + 3 * z) % 5 == 0) return 0.85f;  // scattered voxels
    return std::numeric_limits<float>::quiet_NaN();  // unknown
  };
  for (unsigned x = 0; x < 16; ++x)
    for (unsigned y = 0; y < 16; ++y)
      for (unsigned z = 0; z < 16; ++z)
        if (const float v = valueAt(x, y, z); !std::isnan(v))
          voxels.setNodeValue(octomap::OcTreeKey(base + x, base + y, base + z), v);
  // One occupied voxel outside the block, which must survive.
  voxels.setNodeValue(octomap::OcTreeKey(base + 20, base, base), 1.5f);
  leaves.setNodeValue(octomap::OcTreeKey(base + 20, base, base), 1.5f);
  const auto packed = blockLeaves(voxels, octomap::OcTreeKey(base, base, base), bits);
  size_t coarse = 0;
  for (const PackedLeaf& l : packed) {
    coarse += l.depth < 16;
    leaves.setLeaf(l.key, l.depth, l.log_odds);
  }
  EXPECT_GE(coarse, 2u) << "the block had no pruned leaves to carry";
  EXPECT_LT(packed.size(), 16u * 16 * 16 / 4);
  EXPECT_EQ(leaves.size(), voxels.size());
  EXPECT_TRUE(sameBinary(leaves, voxels));
  const TreeDifference d = compareTrees(leaves, voxels);
  EXPECT_EQ(d.different + d.only_in_a + d.only_in_b, 0u);
  EXPECT_GT(d.compared, 1000u);

  // Erased and put back, the block is as it was; a cube the tree already resolves finer is refused.
  leaves.eraseCube(octomap::OcTreeKey(base, base, base), 16 - bits);
  EXPECT_LT(leaves.size(), voxels.size());
  for (const PackedLeaf& l : packed) leaves.setLeaf(l.key, l.depth, l.log_odds);
  EXPECT_TRUE(sameBinary(leaves, voxels));
  EXPECT_THROW(leaves.setLeaf(octomap::OcTreeKey(base, base, base), 16 - bits, 0.f), std::logic_error);
}

TEST(Occupancy, KeyframesInsertedWhileARebuildRunsAreCastIntoItOnTheWorkerAndTheMapEqualsOneFromScratch) {
  // Live, a rebuild on a large map runs for seconds while keyframes keep coming; those that
  // reach its blocks go into it after the others. Cast all at once when it is applied, they held
  // up the node's messages for seconds (the hour's soak); now the worker casts them in further
  // rounds and the map is still the one made from scratch.
  const auto w = boxScene();
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 3);
  const fs::path dir = tempDir("late");
  KeyframeStore store(StoreParams{1 << 20, dir / "keyframes"});
  OccupancyParams q = testOctomap();
  OccupancyMap map(q, store, Execution::Background);
  PoseMap truth, drifted;
  for (int64_t i = 0; i < 22; ++i) {
    truth[i] = i < 12 ? pose(-20 + 2.0 * i, 0.5 * std::sin(i), 1.0, 0.05 * i) : pose(-19 + 1.5 * (i - 12), 1.0, 1.0, 0.03 * i);
    drifted[i] = truth[i];
    if (i >= 6 && i < 12) drifted[i].translation() += Eigen::Vector3d(0, 0.8, 0.3);
    store.add(standingScan(*w, lidar, truth[i], i));
  }
  for (int64_t i = 0; i < 12; ++i) map.insert(i, drifted[i]);
  PoseMap first(truth.begin(), truth.find(12));
  map.updatePoses(first);
  ASSERT_TRUE(map.rebuilding());
  // Ten keyframes while the rebuild is not applied: more than it applies with, so the worker
  // casts them first.
  for (int64_t i = 12; i < 22; ++i) map.insert(i, truth[i]);
  ASSERT_GT(10u, OccupancyMap::kLateOnApply);
  for (int i = 0; i < 1000 && !map.poll(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(map.rebuilds().size(), 1u);
  EXPECT_FALSE(map.rebuilding());
  EXPECT_EQ(map.rebuilds()[0].moved, 6u);
  EXPECT_GT(map.lateCastOnWorker(), 0u) << "the keyframes that came meanwhile were cast on the owner's thread";
  const auto scratch = OccupancyMap::makeTree(q);
  for (const auto& [id, T] : truth) OccupancyMap::cast(*scratch, *store.get(id), T, q, OccupancyMap::InnerNodes::Update);
  const TreeDifference d = compareTrees(map.tree(), *scratch);
  EXPECT_GT(d.compared, 10000u);
  EXPECT_EQ(d.different, 0u);
  EXPECT_EQ(d.only_in_a, 0u);
  EXPECT_EQ(d.only_in_b, 0u);
  EXPECT_EQ(map.tree().size(), scratch->size());
  EXPECT_TRUE(sameBinary(map.tree(), *scratch));
  fs::remove_all(dir);
}

TEST(Occupancy, ACorrectionWithinTheRebuildPeriodWaitsForItAndTheNextRebuildTakesEveryCorrection) {
  // KITTI with GPS moved a few keyframes past the threshold at almost every keyframe: a rebuild
  // each time, 18 s of 14 s of data. With octomap.rebuild_period_s a correction that comes sooner
  // than the period after the last rebuild's start waits for it, on message time.
  const auto w = boxScene();
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 2);
  KeyframeStore store(StoreParams{});
  OccupancyParams q = testOctomap();
  q.rebuild_period_s = 5;
  OccupancyMap map(q, store);  // inline, as gcslam run
  PoseMap truth, drifted;
  for (int64_t i = 0; i < 12; ++i) {
    truth[i] = pose(-20 + 2.0 * i, 0.5 * std::sin(i), 1.0, 0.05 * i);
    drifted[i] = truth[i];
    if (i >= 4) drifted[i].translation() += Eigen::Vector3d(0, 0.4 * (i >= 8 ? 2 : 1), 0.2);
    store.add(standingScan(*w, lidar, truth[i], i));
  }
  const auto at = [](double s) { return static_cast<int64_t>(1e6 * (100 + s)); };  // message time [us]
  for (int64_t i = 0; i < 12; ++i) {
    map.advanceClock(at(0.1 * i));
    map.insert(i, drifted[i]);
  }
  // The first correction (keyframes 4-7), the clock at 1.1 s, starts a rebuild at once.
  PoseMap first = drifted;
  for (int64_t i = 4; i < 8; ++i) first[i] = truth[i];
  map.updatePoses(first);
  ASSERT_EQ(map.rebuilds().size(), 1u);
  EXPECT_EQ(map.rebuilds()[0].moved, 4u);
  EXPECT_EQ(map.rebuildsHeld(), 0);
  // The second (keyframes 8-11) 2 s later waits: nothing is cast, and the map says what waits.
  map.advanceClock(at(3.1));
  map.updatePoses(truth);
  EXPECT_EQ(map.rebuilds().size(), 1u);
  EXPECT_EQ(map.rebuildsHeld(), 1);
  EXPECT_EQ(map.waitingKeyframes(), 4u);
  EXPECT_EQ(map.heldSinceUtime(), at(3.1));
  EXPECT_EQ(map.lastStartUtime(), at(1.1));   // the clock at the first correction
  map.advanceClock(at(6.0));  // 4.9 s after the first start: still waiting
  EXPECT_EQ(map.rebuilds().size(), 1u);
  map.advanceClock(at(6.2));  // the period has passed: it starts without another correction
  ASSERT_EQ(map.rebuilds().size(), 2u);
  EXPECT_EQ(map.rebuilds()[1].moved, 4u);
  EXPECT_EQ(map.waitingKeyframes(), 0u);
  EXPECT_EQ(map.heldSinceUtime(), -1);
  EXPECT_EQ(map.lastStartUtime(), at(6.2));
  // The map is then the one made from scratch at the corrected poses.
  const auto scratch = OccupancyMap::makeTree(q);
  for (const auto& [id, T] : truth) OccupancyMap::cast(*scratch, *store.get(id), T, q, OccupancyMap::InnerNodes::Update);
  EXPECT_TRUE(sameBinary(map.tree(), *scratch));

  // A correction held back at the end of the input is in the final map all the same.
  OccupancyMap ended(q, store);
  for (int64_t i = 0; i < 12; ++i) {
    ended.advanceClock(at(0.1 * i));
    ended.insert(i, drifted[i]);
  }
  ended.updatePoses(first);
  ended.advanceClock(at(1.5));
  ended.updatePoses(truth);
  EXPECT_EQ(ended.rebuilds().size(), 1u);
  EXPECT_EQ(ended.waitingKeyframes(), 4u);
  ASSERT_TRUE(ended.finalize(truth));
  EXPECT_EQ(ended.waitingKeyframes(), 0u);
  ASSERT_EQ(ended.rebuilds().size(), 2u);  // octomap_rebuilds.csv's at_end tells them apart
  EXPECT_FALSE(ended.rebuilds()[0].at_end);
  EXPECT_TRUE(ended.rebuilds()[1].at_end);
  EXPECT_TRUE(sameBinary(ended.tree(), *scratch));
}

TEST(Mapping, MapFromTheTruePosesLiesOnTheTrueSurfacesWithinTheSensorNoise) {
  sim::ScenarioParams sp = sim::ScenarioParams::preset("demo");
  sim::Simulator simulator(sp);
  sim::LidarParams lp;  // VLP-16 with its range noise (3 cm), no calibration error
  lp.elevation_error_deg = 0;
  lp.extrinsic_rot_error_deg = 0;
  lp.extrinsic_trans_error_m = 0;
  lp.T_body_lidar = {0, 0, 0, 0, 0, 0};
  sim::LidarSim lidar(lp, 5);
  const auto& traj = simulator.trajectory();
  const fs::path dir = tempDir("truth");
  Params p;
  p.plots = false;
  p.occupancy.max_range_m = 25;
  Mapper mapper(p, dir, Execution::Inline);
  std::vector<KeyframePose> path;
  int64_t id = 0;
  for (double t = traj.startTime() + 1; t < traj.endTime() - 1; t += 2.0, ++id) {
    const Eigen::Isometry3d T = traj.pose(t);
    StoredKeyframe kf = standingScan(simulator.world(), lidar, T, id);
    mapper.addKeyframe(keyframeOf(kf, T));
    path.push_back({id, 0, T});
  }
  ASSERT_GT(id, 20);
  mapper.setPath(path);
  writeMapFiles(dir, mapper.finish(), mapper);
  const auto cloud = readCloud(dir / "map.pcd");
  ASSERT_GT(cloud.size(), 20000u);
  const CloudAccuracy a = cloudAccuracy(cloud, worldDistance(simulator.world()));
  std::cout << "[ map      ] " << cloud.size() << " points: median " << a.distance.median_m << " m, p95 "
            << a.distance.p95_m << " m, max " << a.distance.max_m << " m\n";
  // Range noise 0.03 m (1 sigma), averaged in 0.1 m voxels (measured: median 0.004, p95 0.035).
  EXPECT_LT(a.distance.median_m, 0.015);
  EXPECT_LT(a.distance.p95_m, 0.06);
  octomap::OcTree bt((dir / "map.bt").string());
  const OctomapAccuracy o = octomapAccuracy(bt, worldDistance(simulator.world()));
  std::cout << "[ octomap  ] " << o.occupied << " occupied voxels, " << 100 * o.within_one_voxel
            << " % within one voxel of a surface\n";
  EXPECT_GT(o.within_one_voxel, 0.95);
  EXPECT_GT(o.occupied, 5000u);
  fs::remove_all(dir);
}

TEST(Mapping, ReexportAtTheSameResolutionEqualsTheRunsOwnMaps) {
  const auto w = boxScene();
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 4);
  const fs::path dir = tempDir("reexport");
  Params p;
  p.plots = false;
  p.memory_cap_mb = 0.1;  // spill nearly everything
  p.occupancy.max_range_m = 20;
  {
    Mapper mapper(p, dir, Execution::Inline);
    std::vector<KeyframePose> path;
    for (int64_t i = 0; i < 8; ++i) {
      const Eigen::Isometry3d T = pose(-10 + 2.0 * i, 0.3 * i, 1.0, 0.1 * i);
      StoredKeyframe kf = standingScan(*w, lidar, T, i);
      // Odometry 0.3 m off in x; the graph puts each keyframe back in its place afterwards.
      mapper.addKeyframe(keyframeOf(kf, pose(-10 + 2.0 * i + 0.3, 0.3 * i, 1.0, 0.1 * i)));
      path.push_back({i, 0, T});
      if (i % 3 == 2) mapper.setPath(path);
    }
    mapper.setPath(path);
    writeMapFiles(dir, mapper.finish(), mapper);
    EXPECT_GT(mapper.store().spilled(), 0u);
  }
  const ReexportReport r = reexport(dir, dir / "again.pcd", p);
  EXPECT_EQ(r.keyframes, 8u);
  const auto a = readCloud(dir / "map.pcd"), b = readCloud(dir / "again.pcd");
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) ASSERT_TRUE(a[i].x == b[i].x && a[i].y == b[i].y && a[i].z == b[i].z) << i;
  reexport(dir, dir / "again.bt", p);
  octomap::OcTree ta((dir / "map.bt").string()), tb((dir / "again.bt").string());
  const TreeDifference d = compareTrees(ta, tb);
  EXPECT_GT(d.compared, 1000u);
  EXPECT_EQ(d.different + d.only_in_a + d.only_in_b, 0u);
  // Another resolution, and a format it does not know.
  Params coarse = p;
  coarse.cloud.voxel_m = 0.5;
  const ReexportReport c = reexport(dir, dir / "coarse.ply", coarse);
  EXPECT_LT(c.points, a.size() / 3);
  EXPECT_THROW(reexport(dir, dir / "map.xyz", p), std::runtime_error);
  EXPECT_THROW(reexport(dir / "nowhere", dir / "x.pcd", p), std::runtime_error);
  fs::remove_all(dir);
}

TEST(Mapping, ParametersOutOfRangeAreRefusedWithTheirKey) {
  const auto parse = [](const std::string& yaml) {
    return Params::fromYaml(config::Config::fromText(yaml, "test.yaml").section("mapping"));
  };
  EXPECT_NO_THROW(parse("mapping: {octomap: {resolution_m: 0.1}, point_map: {voxel_m: 0.2}}"));
  for (const std::string bad : {"mapping: {octomap: {resolution_m: 0}}", "mapping: {octomap: {prob_hit: 0.4}}",
                                "mapping: {point_map: {voxel_m: -1}}", "mapping: {sensor_origin_m: [0, 1]}",
                                "mapping: {octomap: {block_bits: 12}}", "mapping: {no_such_key: 1}"}) {
    try {
      parse(bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const config::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("mapping"), std::string::npos) << e.what();
    }
  }
}

TEST(KeyframeStore, WrittenThroughEveryCloudIsOnDiskAndAResumedStoreAdoptsOnlyWholeFiles) {
  const fs::path dir = tempDir("store_through");
  checkpoint::Writer writer(Execution::Background);
  std::vector<StoredKeyframe> made;
  {
    // A cap far above the clouds: without write-through nothing would reach the disk.
    KeyframeStore store(StoreParams{size_t(1) << 30, dir});
    store.writeThrough(&writer);
    for (int64_t id = 0; id < 5; ++id) {
      StoredKeyframe kf;
      kf.id = id;
      kf.utime = 2000 + id;
      for (int i = 0; i < 500; ++i) kf.points.push_back({float(i), float(id), 1.0f, 7.0f});
      made.push_back(kf);
      store.add(kf);
    }
    writer.drain();
    EXPECT_EQ(store.spilled(), 0u);  // still in memory, and also on disk
    for (const auto& kf : made) EXPECT_TRUE(fs::exists(KeyframeStore::fileOf(dir, kf.id))) << kf.id;
  }
  // A resumed store adopts the files and keeps their clouds in memory as the store before it
  // did (within its cap); each reads back identical.
  size_t in_memory = 0;
  for (const auto& kf : made) in_memory += kf.bytes();
  KeyframeStore resumed(StoreParams{size_t(1) << 30, dir});
  for (const auto& kf : made) resumed.adopt(kf.id);
  EXPECT_EQ(resumed.bytesInMemory(), in_memory);
  EXPECT_EQ(resumed.spilled(), 0u);
  {
    // Beyond a cap of two clouds, the oldest stay on disk only.
    KeyframeStore capped(StoreParams{2 * made.front().bytes(), dir});
    for (const auto& kf : made) capped.adopt(kf.id);
    EXPECT_EQ(capped.bytesInMemory(), 2 * made.front().bytes());
    EXPECT_EQ(capped.spilled(), made.size() - 2);
    EXPECT_EQ(capped.get(0)->points.size(), made.front().points.size());
  }
  for (const auto& kf : made) {
    const auto back = resumed.get(kf.id);
    ASSERT_EQ(back->points.size(), kf.points.size());
    EXPECT_EQ(std::memcmp(back->points.data(), kf.points.data(), kf.points.size() * sizeof(Point)), 0);
  }
  // A missing file, a truncated one: refused naming the file; ids must still increase.
  const fs::path missing = KeyframeStore::fileOf(dir, 9);
  try {
    resumed.adopt(9);
    FAIL() << "a missing keyframe file was adopted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
  }
  StoredKeyframe late = made.back();
  late.id = 10;
  KeyframeStore::writeFile(KeyframeStore::fileOf(dir, 10), late);
  const fs::path cut = KeyframeStore::fileOf(dir, 10);
  std::string bytes = readFile(cut);
  bytes.resize(bytes.size() / 2);
  writeFileAtomic(cut, bytes);
  EXPECT_THROW(resumed.adopt(10), std::runtime_error);
  EXPECT_THROW(resumed.adopt(2), std::invalid_argument);
}
