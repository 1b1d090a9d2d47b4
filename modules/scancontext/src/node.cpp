#include "gcslam/scancontext/node.hpp"

#include <cmath>
#include <sstream>

#include "gcslam/common/fs.hpp"

namespace gcslam::scancontext {

ScanContextNode::ScanContextNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o)
    : Node(lcm, "scancontext", o), core_(p), ch_(ch) {
  if (!p.save_path.empty()) save_path_ = p.save_path;
  else if (!o.out_dir.empty()) save_path_ = o.out_dir / "scancontext.bin";
  if (core_.database().sessions() > 0)
    GCSLAM_INFO("scancontext", "loaded " << core_.database().size() << " places of " << core_.database().sessions()
                                         << " earlier session(s) from " << p.load_path);
  queries_csv_ = "keyframe_id,utime,best_id,best_distance,best_yaw_rad\n";
  attempts_csv_ =
      "to_id,from_id,source,descriptor_distance,yaw_rad,converged,accepted,fitness_m2,overlap,points_from,"
      "points_to,x,y,z,qw,qx,qy,qz,reason\n";
  timing_csv_ = "keyframe_id,step,candidate_id,ms\n";
  subscribe<gcslam::keyframe_t>(ch.keyframe, [this](const Keyframe& k) { handle(core_.addKeyframe(k)); });
  subscribe<gcslam::path_t>(ch.path, [this](const KeyframePath& path) { core_.setPath(path.poses); });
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
    const Verification& v = a.verification;
    const Eigen::Quaterniond qt(v.T_from_to.linear());
    const Eigen::Vector3d t = v.T_from_to.translation();
    std::ostringstream s;
    s.precision(10);
    s << r.id << "," << a.candidate_id << "," << name(a.source) << "," << a.descriptor_distance << "," << a.yaw_rad
      << "," << v.converged << "," << v.accepted << "," << v.fitness_m2 << "," << v.overlap << "," << v.points_from
      << "," << v.points_to << "," << t.x() << "," << t.y() << "," << t.z() << "," << qt.w() << ","
      << qt.x() << "," << qt.y() << "," << qt.z() << ",\"" << v.reason << "\"\n";
    attempts_csv_ += s.str();
    timing_csv_ += std::to_string(r.id) + ",verify," + std::to_string(a.candidate_id) + "," + std::to_string(v.ms) + "\n";
  }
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
  return {{"keyframes", static_cast<double>(keyframes_)},
          {"database_entries", static_cast<double>(core_.database().size())},
          {"earlier_sessions", static_cast<double>(core_.database().sessions())},
          {"descriptor_candidates", static_cast<double>(descriptor_candidates_)},
          {"proximity_candidates", static_cast<double>(proximity_candidates_)},
          {"loops", static_cast<double>(loops_)},
          {"loops_descriptor", static_cast<double>(loops_descriptor_)},
          {"loops_proximity", static_cast<double>(loops_proximity_)},
          {"earlier_session_places", static_cast<double>(places_)}};
}

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  return std::make_unique<ScanContextNode>(lcm, Params::fromYaml(sc.config.section("scancontext")), sc.channels, o);
}

}  // namespace gcslam::scancontext
