#include "gcslam/odometry/node.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "gcslam/common/state_io.hpp"

namespace gcslam::odometry {
namespace fs = std::filesystem;

namespace {
constexpr uint32_t kFeatureFileVersion = 1;  ///< int64 id, then the edges and the planes (state_io points)
constexpr uint32_t kKeyframeFileVersion = 1;  ///< the keyframe_t message as published (LCM encoding)
constexpr lcm::Checkpointed kSeen{lcm::Checkpointed::Journal::No, /*drop_seen=*/true};
/// Keyframes held for modules that resume: about half a minute of driving, at most 48 MB.
constexpr size_t kRecentKeyframes = 32;
constexpr size_t kRecentBytes = size_t(48) << 20;
constexpr int kImuQueue = 1000;  ///< IMU and wheel messages LCM holds while a scan is handled
constexpr double kResumeMarginS = 2.0;  ///< [s] a resume this much before the odometry started is still served
}  // namespace

OdometryNode::OdometryNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o)
    : Node(lcm, "odometry", o), core_(p), ch_(ch) {
  if (checkpointing()) fs::create_directories(o.checkpoint.dir / "odometry_features");
  if (liveCheckpoint()) fs::create_directories(o.checkpoint.dir / "odometry_keyframes");
  subscribe<gcslam::lidar_scan_t>(
      ch.lidar, [this](LidarScan s) { process([&] { return core_.addScan(std::move(s)); }); }, kSeen);
  subscribe<gcslam::imu_t>(ch.imu, [this](const ImuSample& s) { process([&] { return core_.addImu(s); }); }, kSeen);
  subscribe<gcslam::wheel_odom_t>(ch.wheel, [this](const WheelOdom& w) { process([&] { return core_.addWheel(w); }); },
                                  kSeen);
  // Overload (a live process): late scans are skipped, never the IMU or wheel samples, which
  // cost microseconds and carry the motion across the skipped scans; their queue holds 10 s of
  // a 100 Hz IMU, so that a queue of late scans never loses one.
  setLateLimit(ch.lidar, p.skip_late_scans_s);
  setQueueCapacity(ch.imu, kImuQueue);
  setQueueCapacity(ch.wheel, kImuQueue);
  if (checkpointing())
    subscribe<gcslam::status2_t>(ch.status, [this](const ModuleStatus& s) { catchUp(s); },
                                 lcm::Checkpointed{lcm::Checkpointed::Journal::No, false, /*side_channel=*/true});
}

void OdometryNode::catchUp(const ModuleStatus& s) {
  if (s.module == module()) return;
  int64_t from = -1;
  double age_s = 0;
  for (const auto& [name, value] : s.values) {
    if (name == "resume_utime") from = static_cast<int64_t>(value);
    if (name == "resume_age_s") age_s = value;
  }
  // A resume from before this process started (with a margin for two started together) was
  // served by the odometry that ran then.
  const double uptime_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  if (from < 0 || age_s > uptime_s + kResumeMarginS || !caught_up_.emplace(s.module, from).second) return;
  int64_t n = 0;
  for (const auto& k : recent_)
    if (k.utime > from) {
      publish(ch_.keyframe, k);
      ++n;
    }
  republished_ += n;
  if (!recent_.empty() && recent_.front().utime > from) {
    // Older keyframes may have been missed too, and are no longer held.
    ++catch_up_short_;
    warn(s.module + " resumed from " + std::to_string(from) + " us, but the oldest keyframe still held is at " +
         std::to_string(recent_.front().utime) + " us: what it missed before that is not published again");
  }
  GCSLAM_INFO("odometry", s.module << " resumed: " << n << " keyframe(s) since its checkpoint published again");
}

template <class Call>
void OdometryNode::process(Call&& call) {
  if (!fatal().empty()) return;
  try {
    publishAll(call());
  } catch (const GapTooLong& e) {
    fail(e.what());
    return;
  }
  if (state_due_ && core_.pending() == 0) checkpointKeyframe();
}

void OdometryNode::finish() {
  if (!fatal().empty()) return;
  publishAll(core_.flush());
}

void OdometryNode::publishAll(const std::vector<Result>& results) {
  for (const auto& r : results) {
    if (r.health == OdometryHealth::Lost)
      warn("scan at " + std::to_string(r.utime) + ": too few correspondences, kept the prediction");
    if (r.bridged_gap_s > 0) {
      bridged_gap_s_ = r.bridged_gap_s;
      GCSLAM_INFO("odometry", "bridged the " << r.bridged_gap_s << " s since the checkpoint's last scan with the "
                                             << "motion model, matched against the restored local map ("
                                             << r.edges << " edges, " << r.planes << " planes; health "
                                             << static_cast<int>(r.health) << ")");
    }
    if (r.elevation_applied)
      GCSLAM_INFO("odometry", "elevation offset " << core_.elevation().estimate().delta_rad * 180 / M_PI << " +- "
                                                  << core_.elevation().estimate().sigma_rad * 180 / M_PI << " deg from "
                                                  << core_.elevation().estimate().pairs
                                                  << " keyframe pairs: applied from the scan at " << r.utime
                                                  << " us on (the local map corrected by "
                                                  << r.elevation_change_rad * 180 / M_PI << " deg)");
    publish(ch_.odometry, lcm::toLcm(r));
    if (r.keyframe) {
      gcslam::keyframe_t msg = lcm::toLcm(*r.keyframe);
      publish(ch_.keyframe, msg);
      if (checkpointing()) {
        if (liveCheckpoint()) {
          // Before the state that counts it: a downstream module killed with this process
          // (a power cut) may not have it yet, and a restarted odometry publishes it again.
          checkpointWriter()->write(keyframeFile(options().checkpoint.dir, msg.id),
                                    checkpoint::encodeSnapshot(checkpointIdentity(), kKeyframeFileVersion,
                                                               lcm::encodeMessage(msg)),
                                    checkpoint::Writer::Kind::Keep);
        }
        hold(std::move(msg));
        // The keyframe's features, which the local map keeps, go to their own file at once;
        // after an elevation correction every frame of the map has moved, so all of them again.
        const auto& frames = core_.localMap().frames();
        for (size_t k = 0; k < (r.elevation_applied ? frames.size() : std::min<size_t>(1, frames.size())); ++k)
          writeFrame(frames[k]);
        state_due_ = true;
      }
    }
  }
}

void OdometryNode::hold(gcslam::keyframe_t msg) {
  recent_bytes_ += static_cast<size_t>(msg.getEncodedSize());
  recent_.push_back(std::move(msg));
  while (recent_.size() > kRecentKeyframes || recent_bytes_ > kRecentBytes) {
    recent_bytes_ -= static_cast<size_t>(recent_.front().getEncodedSize());
    if (liveCheckpoint()) checkpointWriter()->remove(keyframeFile(options().checkpoint.dir, recent_.front().id));
    recent_.pop_front();
  }
}

void OdometryNode::writeFrame(const LocalMapFrame& f) {
  ByteWriter w;
  w.put(f.id);
  state::put(w, f.edges);
  state::put(w, f.planes);
  checkpointWriter()->write(featureFile(options().checkpoint.dir, f.id),
                            checkpoint::encodeSnapshot(checkpointIdentity(), kFeatureFileVersion, w.bytes()),
                            checkpoint::Writer::Kind::Keep);
}

fs::path OdometryNode::keyframeFile(const fs::path& dir, int64_t id) {
  char name[48];
  std::snprintf(name, sizeof name, "keyframe_%06lld.lcm", static_cast<long long>(id));
  return dir / "odometry_keyframes" / name;
}

fs::path OdometryNode::featureFile(const fs::path& dir, int64_t id) {
  char name[48];
  std::snprintf(name, sizeof name, "keyframe_%06lld.features", static_cast<long long>(id));
  return dir / "odometry_features" / name;
}

void OdometryNode::checkpointKeyframe() {
  state_due_ = false;
  if (options().checkpoint.trigger != lcm::CheckpointOptions::Trigger::Module) return;  // gcslam run cuts
  const auto& frames = core_.localMap().frames();
  const int64_t oldest = frames.empty() ? 0 : frames.back().id;
  checkpoint::Writer* writer = checkpointWriter();
  saveStateNow([this, oldest, writer] { removeFeaturesBefore(oldest, *writer); });
}

void OdometryNode::removeFeaturesBefore(int64_t oldest, checkpoint::Writer& writer) {
  // Runs on the writer's thread once a state needing nothing older is on disk; features_from_ is
  // touched only here and in cutCommitted (gcslam run: the node's own thread, the writer inline).
  for (; features_from_ < oldest; ++features_from_) writer.remove(featureFile(options().checkpoint.dir, features_from_));
}

void OdometryNode::cutCommitted() {
  const auto& frames = core_.localMap().frames();
  if (!frames.empty() && checkpointWriter()) removeFeaturesBefore(frames.back().id, *checkpointWriter());
}

std::string OdometryNode::saveState() const {
  ByteWriter w;
  core_.save(w);
  return w.bytes();
}

LocalMapFrame OdometryNode::readFrame(int64_t id) const {
  const fs::path file = featureFile(options().checkpoint.dir, id);
  const checkpoint::Snapshot s = checkpoint::readSnapshot(file, checkpointIdentity(), kFeatureFileVersion);
  ByteReader r(s.payload, file.string());
  LocalMapFrame f;
  f.id = r.get<int64_t>("the keyframe id");
  if (f.id != id) r.fail("holds keyframe " + std::to_string(f.id) + ", not " + std::to_string(id));
  f.edges = state::getPoints(r, "the edges");
  f.planes = state::getPoints(r, "the planes");
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the planes");
  return f;
}

void OdometryNode::loadState(const std::string& state, uint32_t, const std::string& file) {
  ByteReader r(state, file);
  core_.restore(r, [this](int64_t id) { return readFrame(id); });
  const auto& frames = core_.localMap().frames();
  features_from_ = frames.empty() ? core_.nextKeyframeId() : frames.back().id;
  if (liveCheckpoint()) restoreRecent();
}

void OdometryNode::restoreRecent() {
  // The keyframes published before the saved state, the newest kRecentKeyframes of them; one
  // written after it is made again from the scans replayed, so its file goes.
  const fs::path dir = options().checkpoint.dir / "odometry_keyframes";
  std::map<int64_t, fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    long long id = -1;
    char tail = 0;
    if (std::sscanf(e.path().filename().c_str(), "keyframe_%lld.lc%c", &id, &tail) == 2 && tail == 'm' && id >= 0)
      files.emplace(id, e.path());
  }
  const int64_t next = core_.nextKeyframeId();
  for (auto it = files.lower_bound(next); it != files.end(); it = files.erase(it)) fs::remove(it->second);
  const int64_t first = next - static_cast<int64_t>(kRecentKeyframes);
  for (const auto& [id, path] : files) {
    if (id < first) {
      fs::remove(path);
      continue;
    }
    const checkpoint::Snapshot s = checkpoint::readSnapshot(path, checkpointIdentity(), kKeyframeFileVersion);
    gcslam::keyframe_t msg;
    const auto check = lcm::wire::check<gcslam::keyframe_t>(s.payload.data(), static_cast<int64_t>(s.payload.size()));
    if (!check.ok || check.size != static_cast<int64_t>(s.payload.size()) ||
        msg.decode(s.payload.data(), 0, static_cast<int>(s.payload.size())) < 0)
      throw std::runtime_error(path.string() + ": not a keyframe message" + (check.ok ? "" : ": " + check.error));
    if (msg.id != id)
      throw std::runtime_error(path.string() + ": holds keyframe " + std::to_string(msg.id) + ", not " +
                               std::to_string(id));
    hold(std::move(msg));
  }
}

void OdometryNode::afterResume() {
  resumed_keyframes_ = core_.nextKeyframeId();
  GCSLAM_INFO("odometry", "continues in the same odometry frame: keyframe ids from " << resumed_keyframes_
                                                                                      << ", the local map of "
                                                                                      << core_.localMap().frames().size()
                                                                                      << " keyframes restored");
}

void OdometryNode::discardCheckpoint() {
  Node::discardCheckpoint();
  std::error_code ec;
  // Emptied, not gone: the node, made before the discard, writes into them.
  for (const char* sub : {"odometry_features", "odometry_keyframes"}) {
    const fs::path dir = options().checkpoint.dir / sub;
    if (!fs::exists(dir)) continue;
    fs::remove_all(dir, ec);
    fs::create_directories(dir, ec);
  }
}

std::vector<std::pair<std::string, double>> OdometryNode::statusValues() const {
  std::vector<std::pair<std::string, double>> v;
  if (resumed_keyframes_ >= 0 && reportsResume()) {
    v.emplace_back("resumed_at_keyframe", static_cast<double>(resumed_keyframes_));
    v.emplace_back("resume_gap_s", bridged_gap_s_);
  }
  if (!caught_up_.empty()) {
    v.emplace_back("keyframes_republished", static_cast<double>(republished_));
    v.emplace_back("catch_up_incomplete", static_cast<double>(catch_up_short_));
  }
  // The elevation self-calibration: the estimate (null before a pair), its sigma, the pairs it
  // rests on, the correction applied to the scans and from when (0: not applied yet).
  const ElevationEstimate& e = core_.elevation().estimate();
  if (core_.elevation().params().enabled) {
    constexpr double kDeg = 180 / M_PI;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    v.emplace_back("elevation_offset_deg", e.pairs > 0 ? e.delta_rad * kDeg : nan);
    v.emplace_back("elevation_offset_sigma_deg", e.pairs > 0 && std::isfinite(e.sigma_rad) ? e.sigma_rad * kDeg : nan);
    v.emplace_back("elevation_pairs", static_cast<double>(e.pairs));
    v.emplace_back("elevation_range_bias_m", e.pairs > 0 ? e.range_bias_m : nan);
    v.emplace_back("elevation_applied_deg", e.applied_rad * kDeg);
    v.emplace_back("elevation_applied_utime", static_cast<double>(e.applied_utime));
    // per_ring: the pairs' own mean beside it, the rings' scatter about it, every ring's offset
    // (null for rings that have seen no matched ground, or before a pair).
    if (core_.elevation().params().per_ring) {
      v.emplace_back("elevation_pair_mean_deg", e.pairs > 0 ? e.pair_mean_rad * kDeg : nan);
      v.emplace_back("elevation_ring_rms_deg", e.pairs > 0 ? e.ring_rms_rad * kDeg : nan);
      for (size_t k = 0; k < e.ring_rad.size(); ++k)
        v.emplace_back("elevation_ring_" + std::to_string(k) + "_deg", e.pairs > 0 ? e.ring_rad[k] * kDeg : nan);
    }
  } else if (e.applied_rad != 0) {
    v.emplace_back("elevation_applied_deg", e.applied_rad * 180 / M_PI);  // odometry.elevation.initial_deg
  }
  return v;
}

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  return std::make_unique<OdometryNode>(lcm, Params::fromYaml(sc.config.section("odometry")), sc.channels, o);
}

}  // namespace gcslam::odometry
