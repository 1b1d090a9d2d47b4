#include "gcslam/scancontext/node.hpp"

#include <cmath>
#include <sstream>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/state_io.hpp"

namespace gcslam::scancontext {

ScanContextNode::ScanContextNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o)
    : Node(lcm, "scancontext", o), core_(p), ch_(ch) {
  if (!p.save_path.empty()) save_path_ = p.save_path;
  else if (!o.out_dir.empty()) save_path_ = o.out_dir / "scancontext.bin";
  if (const PriorMap* m = core_.prior()) {
    GCSLAM_INFO("scancontext", "localising in the map of " << m->dir().string() << ": " << m->size() << " places");
    for (const auto& why : m->leftOut()) warn("the map is used without " + why);
  }
  if (!p.load_path.empty())
    GCSLAM_INFO("scancontext", "loaded " << core_.database().size() << " places of " << core_.database().sessions()
                                         << " earlier session(s) from " << p.load_path);
  queries_csv_ = "keyframe_id,utime,best_id,best_distance,best_yaw_rad\n";
  attempts_csv_ = kAttemptsCsvHeader;
  timing_csv_ = "keyframe_id,step,candidate_id,ms\n";
  subscribe<gcslam::keyframe_t>(ch.keyframe, [this](const Keyframe& k) {
    if (!checkpointing()) return handle(core_.addKeyframe(k));
    // Live: keyframes the odometry publishes again for a module that resumed come in id order.
    for (const Keyframe& next : catch_up_.offer(k)) addKeyframe(next);
  });
  // Localising with GPS: the fixes propose the map's place to verify before the session is
  // placed. Journalled as received, so a resumed module has the newest one.
  if (core_.prior() && p.relocalise.gps)
    subscribe<gcslam::gps_fix_t>(ch.gps, [this](const GpsFix& f) { core_.addGps(f); },
                                 lcm::Checkpointed{lcm::Checkpointed::Journal::Raw, /*drop_seen=*/true});
  subscribe<gcslam::path_t>(ch.path, [this](const KeyframePath& path) {
    for (const Keyframe& next : catch_up_.expire()) addKeyframe(next);
    const Eigen::Isometry3d before = core_.mapFromOdom();
    core_.setPath(path.poses, path.frame_id == "session");
    if (checkpointing() && !core_.mapFromOdom().isApprox(before, 0.0)) {
      ByteWriter w;
      state::put(w, core_.mapFromOdom());
      journalRecord(kMapFromOdom, w.bytes());
    }
  });
}

void ScanContextNode::addKeyframe(const Keyframe& k) {
  const size_t q = queries_csv_.size(), a = attempts_csv_.size(), t = timing_csv_.size();
  handle(core_.addKeyframe(k));
  journalPlace(k.id, q, a, t);
  if (core_.prior()) {
    // After the place: the session's state it left (a resumed detector confirms, or not, as
    // this one would).
    ByteWriter w;
    core_.writeSession(w);
    journalRecord(kSession, w.bytes());
  }
}

void ScanContextNode::afterResume() {
  catch_up_.open(core_.newestId());
  resumed_from_utime_ = core_.newestUtime();
}

void ScanContextNode::writeCounters(ByteWriter& w) const {
  for (const int64_t c : {keyframes_, descriptor_candidates_, proximity_candidates_, loops_, loops_descriptor_,
                          loops_proximity_, places_})
    w.put(c);
}

void ScanContextNode::readCounters(ByteReader& r) {
  for (int64_t* c : {&keyframes_, &descriptor_candidates_, &proximity_candidates_, &loops_, &loops_descriptor_,
                     &loops_proximity_, &places_})
    *c = r.get<int64_t>("a counter");
}

void ScanContextNode::journalPlace(int64_t id, size_t queries_from, size_t attempts_from, size_t timing_from) {
  ByteWriter w;
  core_.writePlace(w, id);
  state::put(w, queries_csv_.substr(queries_from));
  state::put(w, attempts_csv_.substr(attempts_from));
  state::put(w, timing_csv_.substr(timing_from));
  writeCounters(w);
  journalRecord(kPlace, w.bytes());
}

void ScanContextNode::replayRecord(const checkpoint::Record& r) {
  ByteReader in(r.payload, "scancontext journal record at byte " + std::to_string(r.offset));
  if (r.type == kMapFromOdom) {
    core_.restoreMapFromOdom(state::getIsometry(in, "T_map_odom"));
    return;
  }
  if (r.type == kSession) {
    core_.readSession(in);
    if (in.remaining() != 0) in.fail(std::to_string(in.remaining()) + " bytes after the session's state");
    return;
  }
  if (r.type != kPlace) return Node::replayRecord(r);
  core_.readPlace(in);
  queries_csv_ += state::getString(in, "the query rows");
  attempts_csv_ += state::getString(in, "the attempt rows");
  timing_csv_ += state::getString(in, "the timing rows");
  readCounters(in);
}

void ScanContextNode::attemptRow(int64_t to_id, const Attempt& a, const char* source) {
  attempts_csv_ += attemptCsvRow(to_id, a, source);
  timing_csv_ += std::to_string(to_id) + ",verify," + std::to_string(a.candidate_id) + "," + std::to_string(a.verification.ms) + "\n";
}

void ScanContextNode::handleMap(const Result& r) {
  // The map's attempts in loop_attempts.csv, their source prefixed map_ (from_id: the map's keyframe).
  for (const Attempt& a : r.map_attempts)
    attemptRow(r.id, a, (std::string("map_") + name(a.source)).c_str());
  const SessionState& s = core_.session();
  if (r.relocalised_now) {
    const Eigen::Vector3d t = s.T_map_session.translation();
    GCSLAM_INFO("scancontext", "relocalised at keyframe " << r.id << " after " << s.path_until_m
                                                          << " m: the session is at (" << t.x() << ", " << t.y() << ", "
                                                          << t.z() << ") in the map's frame");
  }
  if (r.on_map_now) {
    if (*r.on_map_now) GCSLAM_INFO("scancontext", "keyframe " << r.id << ": back on the map");
    else warn("keyframe " + std::to_string(r.id) + " is more than " + std::to_string(core_.params().relocalise.off_map_m) +
              " m from every keyframe of the map: on odometry until it is back");
  }
  for (const MapMatch& m : r.map_matches) publish(ch_.map_match, lcm::toLcm(m));
}

void ScanContextNode::handle(const Result& r) {
  ++keyframes_;
  std::ostringstream q;
  q.precision(10);
  q << r.id << "," << r.utime << "," << r.best_id << ","
    << (r.best ? r.best->alignment.distance : NAN) << "," << (r.best ? r.best->alignment.yaw_rad : NAN) << "\n";
  queries_csv_ += q.str();
  timing_csv_ += std::to_string(r.id) + ",query,-1," + std::to_string(r.query_ms) + "\n";
  for (const Attempt& a : r.attempts) {
    ++(a.source == Source::Descriptor ? descriptor_candidates_ : proximity_candidates_);
    attemptRow(r.id, a, name(a.source));
  }
  if (core_.prior()) handleMap(r);
  if (r.place) {
    ++places_;
    GCSLAM_INFO("scancontext", "keyframe " << r.id << " is place " << r.place->id << " of earlier session "
                                           << r.place->session << " (distance " << r.place->distance << ")");
  }
  if (!r.loop) return;
  const Loop& l = *r.loop;
  ++loops_;
  ++(l.source == Source::Descriptor ? loops_descriptor_ : loops_proximity_);
  publish(ch_.loop, lcm::toLcm(l));
}

void ScanContextNode::finish() {
  if (save_path_.empty()) {
    GCSLAM_INFO("scancontext", "no save_path: the place database of " << core_.database().size()
                                                                     << " keyframes is not saved");
    return;
  }
  try {
    core_.save(save_path_);
    const auto dir = save_path_.parent_path();
    writeFileAtomic(dir / "scancontext_queries.csv", queries_csv_);
    writeFileAtomic(dir / "loop_attempts.csv", attempts_csv_);
    writeFileAtomic(dir / "scancontext_timing.csv", timing_csv_);
    GCSLAM_INFO("scancontext", "saved " << core_.database().size() << " places to " << save_path_.string());
  } catch (const std::exception& e) {
    warn(std::string("cannot save the place database: ") + e.what());
  }
}

std::vector<std::pair<std::string, double>> ScanContextNode::statusValues() const {
  std::vector<std::pair<std::string, double>> v = {{"keyframes", static_cast<double>(keyframes_)},
          {"database_entries", static_cast<double>(core_.database().size())},
          {"earlier_sessions", static_cast<double>(core_.database().sessions())},
          {"descriptor_candidates", static_cast<double>(descriptor_candidates_)},
          {"proximity_candidates", static_cast<double>(proximity_candidates_)},
          {"loops", static_cast<double>(loops_)},
          {"loops_descriptor", static_cast<double>(loops_descriptor_)},
          {"loops_proximity", static_cast<double>(loops_proximity_)},
          {"earlier_session_places", static_cast<double>(places_)}};
  if (const PriorMap* m = core_.prior()) {
    const SessionState& s = core_.session();
    const Eigen::Vector3d t = s.T_map_session.translation();
    const Eigen::Quaterniond q(s.T_map_session.linear());
    for (const auto& kv : std::vector<std::pair<std::string, double>>{
             {"map_places", static_cast<double>(m->size())},
             {"map_keyframes_left_out", static_cast<double>(m->leftOut().size())},
             {"relocalised", s.relocalised ? 1.0 : 0.0},
             {"relocalised_at_utime", static_cast<double>(s.relocalised_at_utime)},
             {"relocalised_keyframe", static_cast<double>(s.relocalised_keyframe)},
             {"relocalised_after_m", s.relocalised ? s.path_until_m : NAN},
             {"T_map_session_x_m", t.x()}, {"T_map_session_y_m", t.y()}, {"T_map_session_z_m", t.z()},
             {"T_map_session_qw", q.w()}, {"T_map_session_qx", q.x()}, {"T_map_session_qy", q.y()},
             {"T_map_session_qz", q.z()},
             {"on_map", s.on_map ? 1.0 : 0.0},
             {"left_map", static_cast<double>(s.left_map)},
             {"returned_to_map", static_cast<double>(s.returned)},
             {"map_attempts", static_cast<double>(s.attempts)},
             {"map_matches", static_cast<double>(s.matches)},
             {"map_hypotheses_unconfirmed", static_cast<double>(s.rejected_hypotheses)}})
      v.push_back(kv);
  }
  if (liveCheckpoint()) {
    v.emplace_back("keyframes_repeated", static_cast<double>(catch_up_.repeated()));
    v.emplace_back("keyframe_gaps", static_cast<double>(catch_up_.gaps()));
  }
  return v;
}

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  Params p = Params::fromYaml(sc.config.section("scancontext"));
  p.map_dir = sc.runtime.map;
  return std::make_unique<ScanContextNode>(lcm, p, sc.channels, o);
}

}  // namespace gcslam::scancontext
