// Scan Context: the descriptor on real KITTI scans, the k-d tree search against brute force,
// verification of a simulated revisit and rejection of a copied block, the saved database.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include "data_dir.hpp"
#include "gcslam/common/so3.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/scancontext/database.hpp"
#include "gcslam/scancontext/detector.hpp"
#include "gcslam/simulator/sensors.hpp"
#include "gcslam/simulator/world.hpp"
#include "process.hpp"

using namespace gcslam;
using namespace gcslam::scancontext;
namespace fs = std::filesystem;

namespace {

constexpr double kDeg = M_PI / 180;

std::vector<Eigen::Vector3f> bodyCloud(const LidarScan& s) {
  std::vector<Eigen::Vector3f> out;
  const Eigen::Isometry3f T = s.T_body_lidar.cast<float>();
  for (const auto& p : s.points) out.push_back(T * Eigen::Vector3f(p.x, p.y, p.z));
  return out;
}

std::vector<Eigen::Vector3f> rotated(const std::vector<Eigen::Vector3f>& c, const Eigen::Matrix3d& R) {
  std::vector<Eigen::Vector3f> out;
  const Eigen::Matrix3f Rf = R.cast<float>();
  for (const auto& p : c) out.push_back(Rf * p);
  return out;
}

double yawError(double a, double b) { return std::abs(std::remainder(a - b, 2 * M_PI)); }

/// A world with a straight route along x, trees, bushes and terrain seeded, plus `extra`.
std::unique_ptr<sim::World> straightWorld(const std::vector<sim::World::Box>& extra, uint32_t seed) {
  sim::WorldParams wp;
  wp.size_x = 400;
  wp.size_y = 240;
  return std::make_unique<sim::World>(wp, std::vector<Eigen::Vector2d>{{-180, 0}, {180, 0}}, seed, extra);
}

/// One VLP-16 sweep of a body standing still at (x, y) on the terrain with the given yaw, in
/// the body frame; its true pose out.
std::vector<Eigen::Vector3f> standingScan(const sim::World& w, sim::LidarSim& lidar, double x, double y, double yaw,
                                          Eigen::Isometry3d* T_world_body) {
  std::vector<sim::PoseSample> samples;
  for (int i = 0; i < 8; ++i) samples.push_back({i * 0.05, {x, y, w.height(x, y) + 0.8}, {yaw, 0, 0}});
  const sim::SplineTrajectory traj(samples, 0.05);
  *T_world_body = traj.pose(0.1);
  return bodyCloud(lidar.scan(w, traj, 0.1, 0));
}

/// The buildings of one block around (cx, cy), standing on the terrain.
std::vector<sim::World::Box> block(double cx, double cy) {
  struct B {
    double x0, y0, x1, y1, h;
  };
  const B bs[] = {{6, 5, 22, 14, 9}, {-18, -16, -6, -7, 12}, {3, -19, 9, -8, 6}, {-14, 8, -9, 20, 7}};
  std::vector<sim::World::Box> out;
  for (const auto& b : bs)
    out.push_back({{cx + b.x0, cy + b.y0, -30}, {cx + b.x1, cy + b.y1, 5 + b.h}, sim::Material::Building});
  return out;
}

Params testParams() {
  Params p;
  p.search.exclude_recent_s = 10;
  return p;
}

}  // namespace

TEST(ScanContext, RealKittiScanRotatedByAKnownYawMatchesItselfAndGivesTheYaw) {
  const fs::path drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  const io::KittiDrive d(drive);
  const auto cloud = bodyCloud(d.readScan(10));
  const DescriptorParams p;
  const Descriptor original = makeDescriptor(cloud, Eigen::Matrix3d::Identity(), p);
  for (double yaw_deg : {36.0, 37.0, -100.0, 171.0}) {
    // The body yawed by +yaw sees every point rotated by -yaw.
    const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Descriptor q = makeDescriptor(rotated(cloud, R.transpose()), Eigen::Matrix3d::Identity(), p);
    const Alignment a = align(q, original);
    SCOPED_TRACE(yaw_deg);
    EXPECT_LT(yawError(a.yaw_rad, yaw_deg * kDeg), 360.0 / p.sectors * kDeg);
    // A whole number of sectors is the same grid shifted; otherwise points move between cells
    // (still far below the 0.4 threshold and the 0.4 to 0.6 of scans 50 m apart).
    EXPECT_LT(a.distance, std::fmod(yaw_deg, 6.0) == 0 ? 0.01 : 0.25);
    // The ring key does not change with yaw.
    EXPECT_LT((q.ringKey() - original.ringKey()).norm(), 0.1 * original.ringKey().norm());
  }
}

TEST(ScanContext, ATiltedSensorGivesTheLevelDescriptor) {
  const fs::path drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  const io::KittiDrive d(drive);
  const auto cloud = bodyCloud(d.readScan(40));
  const DescriptorParams p;
  const Descriptor level = makeDescriptor(cloud, Eigen::Matrix3d::Identity(), p);
  // A handheld sensor rolled 8 deg and pitched -6 deg.
  const Eigen::Matrix3d R_world_body = rotationYpr(0, -6 * kDeg, 8 * kDeg);
  const auto tilted = rotated(cloud, R_world_body.transpose());
  const Descriptor fixed = makeDescriptor(tilted, levellingRotation(R_world_body), p);
  const Descriptor raw = makeDescriptor(tilted, Eigen::Matrix3d::Identity(), p);
  const double d_levelled = align(fixed, level).distance, d_raw = align(raw, level).distance;
  EXPECT_LT(d_levelled, 0.01);
  EXPECT_GT(d_raw, 5 * d_levelled + 0.05);  // without levelling the tilt changes the descriptor
}

TEST(ScanContext, RealKittiScansFiftyMetresApartAreNotTheSamePlace) {
  const fs::path drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  const io::KittiDrive d(drive);
  const auto ref = d.referenceTrajectory();
  const DescriptorParams p;
  const Params defaults;
  int pairs = 0;
  for (size_t i = 0; i + 1 < d.numScans(); i += 30) {
    size_t j = i + 1;
    while (j < d.numScans() && (ref[j].T.translation() - ref[i].T.translation()).norm() < 50) ++j;
    if (j >= d.numScans()) break;
    const Descriptor a = makeDescriptor(bodyCloud(d.readScan(i)), Eigen::Matrix3d::Identity(), p);
    const Descriptor b = makeDescriptor(bodyCloud(d.readScan(j)), Eigen::Matrix3d::Identity(), p);
    SCOPED_TRACE(std::to_string(i) + " vs " + std::to_string(j));
    EXPECT_GT(align(b, a).distance, defaults.distance_threshold);
    ++pairs;
  }
  EXPECT_GE(pairs, 3);
}

TEST(ScanContext, KdTreeSearchEqualsBruteForce) {
  DescriptorParams dp;
  SearchParams sp;
  sp.rebuild_every = 37;
  sp.exclude_recent_s = 5;
  Database db(dp, sp);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  auto random = [&] {
    Descriptor d;
    d.rings = dp.rings;
    d.sectors = dp.sectors;
    // Ring keys spread over a few clusters, so that neighbours are close and ties rare.
    const float base = static_cast<float>(rng() % 5);
    for (int i = 0; i < dp.rings * dp.sectors; ++i) d.cells.push_back(u(rng) < 0.3f ? 0.0f : base + 3 * u(rng));
    return d;
  };
  int compared = 0;
  for (int i = 0; i < 600; ++i) {
    const Descriptor q = random();
    const int64_t utime = i * 100'000;  // 10 per second
    if (i % 7 == 0) {
      const auto fast = db.search(q, utime), brute = db.searchBruteForce(q, utime);
      ASSERT_EQ(fast.size(), brute.size()) << "query " << i;
      for (size_t k = 0; k < fast.size(); ++k) {
        ASSERT_EQ(fast[k].index, brute[k].index) << "query " << i << " rank " << k;
        ASSERT_DOUBLE_EQ(fast[k].alignment.distance, brute[k].alignment.distance);
      }
      compared += fast.empty() ? 0 : 1;
    }
    Entry e;
    e.id = i;
    e.utime = utime;
    e.descriptor = q;
    db.add(e);
  }
  EXPECT_GT(compared, 70);
  EXPECT_GT(db.treeSize(), 400u);  // most of it was searched through the tree
}

TEST(ScanContext, SavedDatabaseReadsBackIdenticalAndACorruptOneIsNamed) {
  const fs::path dir = testdata::freshDir("scancontext_db");
  DescriptorParams dp;
  SearchParams sp;
  Database db(dp, sp);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 5);
  for (int i = 0; i < 50; ++i) {
    Entry e;
    e.id = 1000 + i;
    e.utime = 1700000000000000 + i * 1000000;
    e.descriptor.rings = dp.rings;
    e.descriptor.sectors = dp.sectors;
    for (int c = 0; c < dp.rings * dp.sectors; ++c) e.descriptor.cells.push_back(u(rng));
    e.T_map_body.translation() = Eigen::Vector3d(i, -2.0 * i, 0.5);
    e.T_map_body.linear() = rotationYpr(0.1 * i, 0.01, -0.02);
    db.add(e);
  }
  db.save(dir / "scancontext.bin");
  Database back(dp, sp);
  back.load(dir / "scancontext.bin");
  ASSERT_EQ(back.size(), db.size());
  EXPECT_EQ(back.sessions(), 1);
  for (size_t i = 0; i < db.size(); ++i) {
    EXPECT_EQ(back.entry(i).id, db.entry(i).id);
    EXPECT_EQ(back.entry(i).utime, db.entry(i).utime);
    EXPECT_EQ(back.entry(i).session, 1);
    EXPECT_EQ(back.entry(i).descriptor.cells, db.entry(i).descriptor.cells);
    EXPECT_EQ(back.entry(i).ring_key, db.entry(i).ring_key);
    EXPECT_TRUE(back.entry(i).T_map_body.isApprox(db.entry(i).T_map_body, 1e-12));
  }
  // A place of the saved run is found from a later one (every earlier entry is searchable).
  const auto found = back.search(db.entry(17).descriptor, 0);
  ASSERT_FALSE(found.empty());
  EXPECT_EQ(back.entry(found.front().index).id, 1017);
  EXPECT_LT(found.front().alignment.distance, 1e-6);

  // Truncated, then with another grid: named with the file and the byte offset; nothing added.
  std::ifstream in(dir / "scancontext.bin", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(dir / "cut.bin", std::ios::binary) << bytes.substr(0, bytes.size() - 100);
  Database cut(dp, sp);
  try {
    cut.load(dir / "cut.bin");
    FAIL() << "a truncated database was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cut.bin: byte "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("holds 49"), std::string::npos) << e.what();
  }
  EXPECT_EQ(cut.size(), 0u);
  DescriptorParams other = dp;
  other.sectors = 30;
  Database wrong(other, sp);
  EXPECT_THROW(wrong.load(dir / "scancontext.bin"), std::runtime_error);
}

TEST(ScanContext, SimulatedRevisitIsFoundAndVerifiedAgainstTheTruth) {
  // Out along a street of the simulated world and back 30 s later in the other direction and
  // 1.5 m to the side: every keyframe of the way back has a true revisit.
  const auto world = straightWorld(block(-40, 0), 11);
  sim::LidarParams lp;
  lp.extrinsic_rot_error_deg = 0;
  lp.extrinsic_trans_error_m = 0;
  sim::LidarSim lidar(lp, 5);
  for (bool proximity : {false, true}) {
    SCOPED_TRACE(proximity ? "descriptor and proximity" : "descriptor only");
    Params p = testParams();
    p.proximity = proximity;
    Detector det(p);
    std::map<int64_t, Eigen::Isometry3d> truth;
    int64_t id = 0;
    int loops = 0, back = 0;
    auto add = [&](double x, double y, double yaw, int64_t utime) {
      Keyframe k;
      k.id = id++;
      k.utime = utime;
      k.cloud = standingScan(*world, lidar, x, y, yaw, &k.T_odom_body);
      truth[k.id] = k.T_odom_body;
      return det.addKeyframe(k);
    };
    for (int i = 0; i < 30; ++i) add(-55 + i, 0, 0, i * 500'000);
    for (int i = 0; i < 12; ++i) {
      const Result r = add(-28.5 - 2 * i, 1.5, M_PI, 40'000'000 + i * 500'000);
      ++back;

      if (!r.loop) continue;
      ++loops;
      const Eigen::Isometry3d T_true = truth.at(r.loop->from_id).inverse() * truth.at(r.loop->to_id);
      const Eigen::Isometry3d E = T_true.inverse() * r.loop->T_from_to;
      EXPECT_LT(E.translation().norm(), 0.2) << "loop " << r.loop->from_id << " -> " << r.loop->to_id;
      EXPECT_LT(rotationAngle(E.linear()), 1 * kDeg) << "loop " << r.loop->from_id << " -> " << r.loop->to_id;
      EXPECT_LT(T_true.translation().norm(), 5.0);  // a revisit, not a far place
      // The covariance is a covariance and allows the error.
      EXPECT_GT(r.loop->covariance.determinant(), 0);
    }
    EXPECT_GE(loops, back * 8 / 10) << loops << " of " << back << " revisits closed";
  }
}

TEST(ScanContext, ACopiedBlockElsewhereIsRejectedByVerification) {
  // The same block of buildings 120 m apart, in different surroundings (trees, bushes,
  // terrain): the descriptor may take them for one place; the registration of the two submaps
  // must not.
  std::vector<sim::World::Box> boxes = block(-60, 0);
  for (const auto& b : block(60, 0)) boxes.push_back(b);
  const auto world = straightWorld(boxes, 23);
  sim::LidarSim lidar(sim::LidarParams{}, 9);
  Eigen::Isometry3d T_a, T_b;
  const auto a = standingScan(*world, lidar, -60, 0, 0.2, &T_a);
  const auto b = standingScan(*world, lidar, 60, 0, 0.2, &T_b);
  const DescriptorParams dp;
  const Alignment al = align(makeDescriptor(b, Eigen::Matrix3d::Identity(), dp),
                             makeDescriptor(a, Eigen::Matrix3d::Identity(), dp));
  Eigen::Isometry3d guess = Eigen::Isometry3d::Identity();
  guess.linear() = Eigen::AngleAxisd(al.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Verification v = verify(a, b, guess, VerifyParams{});
  std::printf("copied block: fitness %.3f m^2, overlap %.2f, descriptor %.3f: %s\n", v.fitness_m2, v.overlap, al.distance, v.reason.c_str());
  EXPECT_FALSE(v.accepted) << "fitness " << v.fitness_m2 << " overlap " << v.overlap << " (descriptor distance "
                           << al.distance << ")";
  // The same place seen again 2 m away and yawed is accepted (the check is not simply strict).
  Eigen::Isometry3d T_c;
  const auto c = standingScan(*world, lidar, -58, 1, 1.0, &T_c);
  const Alignment al_c = align(makeDescriptor(c, Eigen::Matrix3d::Identity(), dp),
                               makeDescriptor(a, Eigen::Matrix3d::Identity(), dp));
  Eigen::Isometry3d guess_c = Eigen::Isometry3d::Identity();
  guess_c.linear() = Eigen::AngleAxisd(al_c.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Verification same = verify(a, c, guess_c, VerifyParams{});
  std::printf("same place 2 m away: fitness %.3f m^2, overlap %.2f\n", same.fitness_m2, same.overlap);
  EXPECT_TRUE(same.accepted) << same.reason;
  const Eigen::Isometry3d E = (T_a.inverse() * T_c).inverse() * same.T_from_to;
  EXPECT_LT(E.translation().norm(), 0.2);
  EXPECT_LT(rotationAngle(E.linear()), 1 * kDeg);
}

TEST(ScanContext, PlacesWrittenForACheckpointReadBackIntoADetectorThatAnswersTheSame) {
  // A resumed detector gets its places back without querying again: the next query, its
  // candidates and its verification equal those of the detector that never stopped.
  const auto world = straightWorld(block(-40, 0), 11);
  sim::LidarParams lp;
  lp.extrinsic_rot_error_deg = 0;
  lp.extrinsic_trans_error_m = 0;
  sim::LidarSim lidar(lp, 5);
  const Params p = testParams();
  Detector original(p);
  std::vector<Keyframe> kfs;
  for (int i = 0; i < 34; ++i) {
    Keyframe k;
    k.id = i;
    k.utime = i < 30 ? i * 500'000 : 40'000'000 + (i - 30) * 500'000;
    const double x = i < 30 ? -55 + i : -28.5 - 2 * (i - 30);
    k.cloud = standingScan(*world, lidar, x, i < 30 ? 0 : 1.5, i < 30 ? 0 : M_PI, &k.T_odom_body);
    kfs.push_back(k);
  }
  for (int i = 0; i < 33; ++i) original.addKeyframe(kfs[i]);
  ByteWriter w;
  for (int i = 0; i < 33; ++i) original.writePlace(w, i);
  Detector resumed(p);
  const std::string bytes = w.bytes();
  ByteReader r(bytes, "the test's places");
  for (int i = 0; i < 33; ++i) EXPECT_EQ(resumed.readPlace(r), kfs[i].utime);
  EXPECT_EQ(r.remaining(), 0u);
  ASSERT_EQ(resumed.database().size(), original.database().size());
  EXPECT_EQ(resumed.newestId(), 32);
  const Result a = original.addKeyframe(kfs[33]), b = resumed.addKeyframe(kfs[33]);
  EXPECT_EQ(a.best_id, b.best_id);
  ASSERT_TRUE(a.best && b.best);
  EXPECT_EQ(a.best->alignment.distance, b.best->alignment.distance);
  ASSERT_EQ(a.attempts.size(), b.attempts.size());
  for (size_t i = 0; i < a.attempts.size(); ++i) {
    EXPECT_EQ(a.attempts[i].candidate_id, b.attempts[i].candidate_id);
    EXPECT_EQ(a.attempts[i].verification.accepted, b.attempts[i].verification.accepted);
    EXPECT_EQ(a.attempts[i].verification.fitness_m2, b.attempts[i].verification.fitness_m2);
  }
  EXPECT_EQ(a.loop.has_value(), b.loop.has_value());
  // Another descriptor size is refused naming the record and the field.
  Params other = p;
  other.descriptor.rings = p.descriptor.rings + 1;
  Detector wrong(other);
  ByteReader r2(bytes, "the test's places");
  try {
    wrong.readPlace(r2);
    FAIL() << "a place of another descriptor size was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("the test's places"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("descriptor"), std::string::npos) << e.what();
  }
}
