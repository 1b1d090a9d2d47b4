#include "gcslam/runtime/recorder.hpp"

#include <nlohmann/json.hpp>

#include <cmath>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/state_io.hpp"

namespace gcslam::runtime {

Recorder::Recorder(::lcm::LCM& lcm, const lcm::Channels& ch, const std::string& self)
    : Node(lcm, self, lcm::NodeOptions{ch.status, 0}), self_(self) {
  // A restarted module may publish again what it had published before its crash: a pose is
  // kept only when it is newer than the last one.
  subscribe<gcslam::odometry_t>(ch.odometry, [this](const OdometryEstimate& e) {
    if (!odometry_.empty() && e.utime <= odometry_.back().utime) return;
    odometry_.push_back({e.utime, e.T_odom_body});
    ++received_;
  });
  subscribe<gcslam::pose_t>(ch.pose, [this](const CorrectedPose& p) {
    if (!poses_.empty() && p.utime <= poses_.back().utime) return;
    poses_.push_back({p.utime, p.T_map_body});
    ++received_;
  });
  subscribe<gcslam::path_t>(ch.path, [this](const KeyframePath& path) {
    path_.clear();
    for (const auto& k : path.poses) path_.push_back({k.utime, k.T_map_body});
    ++received_;
  });
  subscribe<gcslam::status2_t>(ch.status, [this](ModuleStatus s) {
    if (s.module == self_) return;
    status_[s.module] = std::move(s);
    ++received_;
  });
  subscribe<gcslam::gps_fix_t>(ch.gps, [this](const GpsFix& f) {
    gps_.push_back(f);
    ++received_;
  });
}

void Recorder::preload(std::vector<StampedPose> odometry, std::vector<StampedPose> poses) {
  odometry_ = std::move(odometry);
  poses_ = std::move(poses);
}

namespace {

void putPoses(ByteWriter& w, const std::vector<StampedPose>& poses) {
  state::putAll(w, poses, [](ByteWriter& o, const StampedPose& p) {
    o.put(p.utime);
    state::put(o, p.T);
  });
}

std::vector<StampedPose> getPoses(ByteReader& r, const char* what) {
  std::vector<StampedPose> out;
  state::getAll(r, sizeof(int64_t) + 12 * sizeof(double), what, out, [&](ByteReader& i) {
    StampedPose p;
    p.utime = i.get<int64_t>("a pose's time");
    p.T = state::getIsometry(i, "a pose");
    return p;
  });
  return out;
}

/// An LCM message of the recorder's, back from its bytes (checked as a subscription checks it).
template <class Msg>
auto decodeMessage(ByteReader& r, const char* what) {
  const std::string bytes = state::getString(r, what);
  Msg m;
  if (m.decode(bytes.data(), 0, static_cast<int>(bytes.size())) != static_cast<int>(bytes.size()))
    r.fail(std::string("does not decode as ") + what);
  try {
    return lcm::fromLcm(m);
  } catch (const std::exception& e) {
    r.fail(std::string(what) + ": " + e.what());
  }
}

}  // namespace

std::string Recorder::save() const {
  ByteWriter w;
  putPoses(w, odometry_);
  putPoses(w, poses_);
  putPoses(w, path_);
  state::putAll(w, gps_, [](ByteWriter& o, const GpsFix& f) { state::put(o, lcm::encodeMessage(lcm::toLcm(f))); });
  state::putAll(w, status_, [](ByteWriter& o, const auto& entry) {
    state::put(o, lcm::encodeMessage(lcm::toLcm(entry.second)));
  });
  w.put(received_);
  return w.bytes();
}

void Recorder::restore(const std::string& bytes, const std::string& name) {
  ByteReader r(bytes, name);
  odometry_ = getPoses(r, "the odometry poses");
  poses_ = getPoses(r, "the corrected poses");
  path_ = getPoses(r, "the keyframe path");
  state::getAll(r, sizeof(uint64_t), "the GPS fixes", gps_,
                [](ByteReader& i) { return decodeMessage<gcslam::gps_fix_t>(i, "a GPS fix"); });
  std::vector<ModuleStatus> statuses;
  state::getAll(r, sizeof(uint64_t), "the module statuses", statuses,
                [](ByteReader& i) { return decodeMessage<gcslam::status2_t>(i, "a module status"); });
  status_.clear();
  for (auto& st : statuses) status_[st.module] = std::move(st);
  received_ = r.get<int64_t>("the messages received");
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the recorder's state");
}

std::pair<std::string, const std::vector<StampedPose>*> Recorder::trajectory() const {
  if (!path_.empty()) return {"path", &path_};
  if (!poses_.empty()) return {"pose", &poses_};
  if (!odometry_.empty()) return {"odometry", &odometry_};
  return {"", nullptr};
}

nlohmann::ordered_json modulesJson(const std::vector<std::string>& modules, const Recorder& recorder) {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  for (const auto& name : modules) {
    auto it = recorder.statuses().find(name);
    if (it == recorder.statuses().end()) continue;
    const auto& s = it->second;
    out[name] = {{"messages_in", s.messages_in},
                 {"messages_out", s.messages_out},
                 {"drops", s.drops},
                 {"errors", s.errors},
                 {"health", static_cast<int>(s.health)},
                 {"last_message", s.message}};
    // The module's own figures (JSON has no NaN: a figure not known yet is null).
    for (const auto& [figure, value] : s.values) {
      if (std::isfinite(value)) out[name]["values"][figure] = value;
      else out[name]["values"][figure] = nullptr;
    }
  }
  return out;
}

}  // namespace gcslam::runtime
