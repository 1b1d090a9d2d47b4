#include "gcslam/scancontext/detector.hpp"

#include "gcslam/common/state_io.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

namespace gcslam::scancontext {

const char* name(Source s) {
  switch (s) {
    case Source::Descriptor: return "descriptor";
    case Source::Proximity: return "proximity";
    case Source::Gps: return "gps";
  }
  return "?";
}

Params Params::fromYaml(const config::Section& s) {
  Params p;
  s.get("rings", p.descriptor.rings).get("sectors", p.descriptor.sectors)
      .get("max_range_m", p.descriptor.max_range_m).get("sensor_height_m", p.descriptor.sensor_height_m)
      .get("exclude_recent_s", p.search.exclude_recent_s).get("candidates", p.search.candidates)
      .get("shift_search_radius", p.search.shift_search_radius).get("rebuild_every", p.search.rebuild_every)
      .get("distance_threshold", p.distance_threshold).get("proximity", p.proximity)
      .get("proximity_radius_m", p.proximity_radius_m).get("submap_keyframes", p.submap_keyframes)
      .get("load_path", p.load_path).get("save_path", p.save_path);
  const config::Section rl = s.sub("relocalise");
  RelocaliseParams& r = p.relocalise;
  rl.get("matches", r.matches, config::Range{2, 10}).get("agree_m", r.agree_m, config::Range{0.05, 20})
      .get("agree_deg", r.agree_deg, config::Range{0.1, 30}).get("agree_drift_per_m", r.agree_drift_per_m, config::Range{0, 0.5})
      .get("separation_m", r.separation_m, config::Range{0, 1000}).get("hypothesis_s", r.hypothesis_s, config::Range{1, 36000})
      .get("off_map_m", r.off_map_m, config::Range{1, 10000}).get("cache_keyframes", r.cache_keyframes, config::Range{1, 100000})
      .get("gps", r.gps).get("gps_radius_m", r.gps_radius_m, config::Range{0.5, 1000})
      .get("gps_max_age_s", r.gps_max_age_s, config::Range{0.01, 60});
  rl.checkNoUnknownKeys();
  const config::Section v = s.sub("verify");
  VerifyParams& q = p.verify;
  v.get("method", q.method).get("coarse_voxel_m", q.coarse_voxel_m).get("coarse_max_distance_m", q.coarse_max_distance_m)
      .get("voxel_m", q.voxel_m).get("max_points", q.max_points).get("max_distance_m", q.max_distance_m).get("max_iterations", q.max_iterations)
      .get("inlier_radius_m", q.inlier_radius_m).get("max_fitness_m2", q.max_fitness_m2)
      .get("overlap_radius_m", q.overlap_radius_m).get("min_overlap", q.min_overlap)
      .get("sigma_floor_m", q.sigma_floor_m).get("sigma_floor_rad", q.sigma_floor_rad);
  s.checkNoUnknownKeys();
  v.checkNoUnknownKeys();
  auto require = [&](bool ok, const std::string& key, const char* what) {
    if (!ok) throw config::ConfigError(key + " must be " + what);
  };
  const std::string at = s.path() + ".", vat = v.path() + ".";
  require(p.descriptor.rings >= 1 && p.descriptor.rings <= 1000, at + "rings", "in [1, 1000]");
  require(p.descriptor.sectors >= 2 && p.descriptor.sectors <= 3600, at + "sectors", "in [2, 3600]");
  require(p.descriptor.max_range_m > 0 && std::isfinite(p.descriptor.max_range_m), at + "max_range_m", "positive");
  require(std::isfinite(p.descriptor.sensor_height_m) && p.descriptor.sensor_height_m >= 0, at + "sensor_height_m", ">= 0");
  require(p.search.exclude_recent_s >= 0 && std::isfinite(p.search.exclude_recent_s), at + "exclude_recent_s", ">= 0");
  require(p.search.candidates >= 1 && p.search.candidates <= 1000, at + "candidates", "in [1, 1000]");
  require(p.search.rebuild_every >= 1, at + "rebuild_every", ">= 1");
  require(p.distance_threshold > 0 && p.distance_threshold <= 1, at + "distance_threshold", "in (0, 1]");
  require(p.proximity_radius_m > 0 && std::isfinite(p.proximity_radius_m), at + "proximity_radius_m", "positive");
  require(p.submap_keyframes >= 0 && p.submap_keyframes <= 100, at + "submap_keyframes", "in [0, 100]");
  for (auto [key, val] : {std::pair{"coarse_voxel_m", q.coarse_voxel_m}, {"coarse_max_distance_m", q.coarse_max_distance_m},
                          {"voxel_m", q.voxel_m}, {"max_distance_m", q.max_distance_m},
                          {"inlier_radius_m", q.inlier_radius_m}, {"max_fitness_m2", q.max_fitness_m2},
                          {"overlap_radius_m", q.overlap_radius_m}})
    require(val > 0 && std::isfinite(val), vat + key, "positive");
  require(q.voxel_m >= 0.05 && q.coarse_voxel_m >= 0.05, vat + "voxel_m and coarse_voxel_m", ">= 0.05 m");
  require(q.method == "point_to_plane" || q.method == "pcl_point_to_plane" || q.method == "pcl_gicp", vat + "method",
          "point_to_plane, pcl_point_to_plane or pcl_gicp");
  require(q.max_points >= 500 && q.max_points <= 1000000, vat + "max_points", "in [500, 1000000]");
  require(q.max_iterations >= 1 && q.max_iterations <= 1000, vat + "max_iterations", "in [1, 1000]");
  require(q.min_overlap >= 0 && q.min_overlap <= 1, vat + "min_overlap", "in [0, 1]");
  require(q.sigma_floor_m > 0 && q.sigma_floor_rad > 0, vat + "sigma_floor_m and sigma_floor_rad", "positive");
  return p;
}

Detector::Detector(const Params& p) : p_(p), db_(p.descriptor, p.search) {
  if (!p.map_dir.empty()) {
    // The map's places first: they are session 1 of the database.
    PriorMap::checkFolder(p.map_dir);
    db_.load(std::filesystem::path(p.map_dir) / "scancontext.bin");
    prior_session_ = 1;
    prior_ = std::make_unique<PriorMap>(p.map_dir, db_, prior_session_, p.verify.voxel_m, p.relocalise.cache_keyframes);
    for (size_t i = 0; i < db_.size(); ++i)
      if (db_.entry(i).session == prior_session_) prior_entry_[db_.entry(i).id] = i;
  }
  if (!p.load_path.empty()) db_.load(p.load_path);
}

Eigen::Isometry3d Detector::mapPose(const Kf& k) const { return k.T_map_body ? *k.T_map_body : T_map_odom_ * k.T_odom_body; }

void Detector::writePlace(ByteWriter& w, int64_t id) const {
  const Kf& k = kfs_.at(id);
  const Entry& e = db_.entry(k.entry);
  w.put(id);
  w.put(k.utime);
  state::put(w, k.T_odom_body);
  state::put(w, e.T_map_body);
  w.put(static_cast<int32_t>(e.descriptor.rings));
  w.put(static_cast<int32_t>(e.descriptor.sectors));
  for (const float c : e.descriptor.cells) w.put(c);
  state::put(w, k.cloud);
}

int64_t Detector::readPlace(ByteReader& r) {
  Entry e;
  Kf k;
  e.id = r.get<int64_t>("the place's keyframe id");
  e.utime = k.utime = r.get<int64_t>("the place's time");
  k.T_odom_body = state::getIsometry(r, "the place's T_odom_body");
  e.T_map_body = state::getIsometry(r, "the place's T_map_body");
  e.descriptor.rings = r.get<int32_t>("the descriptor's rings");
  e.descriptor.sectors = r.get<int32_t>("the descriptor's sectors");
  if (e.descriptor.rings != p_.descriptor.rings || e.descriptor.sectors != p_.descriptor.sectors)
    r.fail("a descriptor of " + std::to_string(e.descriptor.rings) + " x " + std::to_string(e.descriptor.sectors) +
           " cells, the config's is " + std::to_string(p_.descriptor.rings) + " x " + std::to_string(p_.descriptor.sectors));
  e.descriptor.cells.resize(static_cast<size_t>(e.descriptor.rings) * static_cast<size_t>(e.descriptor.sectors));
  for (float& c : e.descriptor.cells) c = r.get<float>("a descriptor cell");
  k.cloud = state::getPoints(r, "the place's verification cloud");
  if (!kfs_.empty() && e.id <= kfs_.rbegin()->first)
    r.fail("place " + std::to_string(e.id) + " after place " + std::to_string(kfs_.rbegin()->first));
  e.ring_key = e.descriptor.ringKey();
  k.entry = db_.size();
  if (!kfs_.empty()) path_total_m_ += (kfs_.rbegin()->second.T_odom_body.translation() - k.T_odom_body.translation()).norm();
  const int64_t utime = e.utime;
  kfs_.emplace(e.id, std::move(k));
  db_.add(std::move(e));
  return utime;
}

void Detector::setPath(const std::vector<KeyframePose>& path, bool session_frame) {
  const Kf* newest = nullptr;
  Eigen::Isometry3d T_newest = Eigen::Isometry3d::Identity();
  int64_t newest_id = std::numeric_limits<int64_t>::min();
  const bool move = session_frame && session_.relocalised;
  for (const auto& k : path) {
    auto it = kfs_.find(k.id);
    if (it == kfs_.end()) continue;
    it->second.T_map_body = move ? session_.T_map_session * k.T_map_body : k.T_map_body;
    if (k.id > newest_id) newest = &it->second, T_newest = *it->second.T_map_body, newest_id = k.id;
  }
  if (newest) T_map_odom_ = T_newest * newest->T_odom_body.inverse();
}

void Detector::writeSession(ByteWriter& w) const {
  const SessionState& s = session_;
  w.put(static_cast<uint8_t>(s.relocalised)), w.put(static_cast<uint8_t>(s.on_map));
  for (const int64_t v : {s.relocalised_at_utime, s.relocalised_keyframe, s.left_map, s.returned, s.matches, s.attempts,
                          s.rejected_hypotheses})
    w.put(v);
  state::put(w, s.T_map_session);
  w.put(s.path_until_m), w.put(path_total_m_);
  state::put(w, T_map_odom_);
  w.put(static_cast<uint64_t>(hypotheses_.size()));
  for (const Hypothesis& h : hypotheses_) {
    w.put(h.match.utime), w.put(h.match.keyframe_id), w.put(h.match.map_keyframe_id);
    state::put(w, h.match.T_map_prior);
    state::put(w, h.match.T_prior_body);
    state::put(w, h.match.covariance);
    w.put(h.match.fitness_m2);
    state::put(w, h.T_map_session);
    w.put(h.path_m);
  }
}

void Detector::readSession(ByteReader& r) {
  SessionState s;
  s.relocalised = r.get<uint8_t>("whether placed") != 0;
  s.on_map = r.get<uint8_t>("whether on the map") != 0;
  for (int64_t* v : {&s.relocalised_at_utime, &s.relocalised_keyframe, &s.left_map, &s.returned, &s.matches, &s.attempts,
                     &s.rejected_hypotheses})
    *v = r.get<int64_t>("a session counter");
  s.T_map_session = state::getIsometry(r, "T_map_session");
  s.path_until_m = r.get<double>("the path until placed");
  const double path = r.get<double>("the path");
  const Eigen::Isometry3d T_map_odom = state::getIsometry(r, "T_map_odom");
  const auto n = r.get<uint64_t>("the waiting matches");
  std::vector<Hypothesis> hypotheses;
  for (uint64_t i = 0; i < n; ++i) {
    Hypothesis h;
    h.match.utime = r.get<int64_t>("a match's time");
    h.match.keyframe_id = r.get<int64_t>("a match's keyframe");
    h.match.map_keyframe_id = r.get<int64_t>("a match's map keyframe");
    h.match.T_map_prior = state::getIsometry(r, "a match's T_map_prior");
    h.match.T_prior_body = state::getIsometry(r, "a match's T_prior_body");
    h.match.covariance = state::get<Matrix6d>(r, "a match's covariance");
    h.match.fitness_m2 = r.get<double>("a match's fitness");
    h.T_map_session = state::getIsometry(r, "a match's T_map_session");
    h.path_m = r.get<double>("a match's path");
    hypotheses.push_back(h);
  }

  if (s.relocalised && !session_.relocalised) relocalise(s.T_map_session, s.relocalised_at_utime, s.relocalised_keyframe);
  session_ = s;
  path_total_m_ = path;
  T_map_odom_ = T_map_odom;
  hypotheses_ = std::move(hypotheses);
}

void Detector::relocalise(const Eigen::Isometry3d& T_map_session, int64_t utime, int64_t id) {
  session_.relocalised = true;
  session_.relocalised_at_utime = utime;
  session_.relocalised_keyframe = id;
  session_.T_map_session = T_map_session;
  session_.path_until_m = path_total_m_;
  session_.on_map = true;
  hypotheses_.clear();
  // Everything this session holds moves into the map's frame.
  T_map_odom_ = T_map_session * T_map_odom_;
  for (auto& [kid, k] : kfs_) {
    if (k.T_map_body) k.T_map_body = T_map_session * *k.T_map_body;
    Entry& e = db_.entry(k.entry);
    e.T_map_body = T_map_session * e.T_map_body;
  }
}

bool Detector::confirm(MapMatch& m, const Eigen::Isometry3d& T_frame_query, Result& out) {
  const RelocaliseParams& rp = p_.relocalise;
  const Eigen::Isometry3d H = m.T_map_prior * m.T_prior_body * T_frame_query.inverse();
  hypotheses_.erase(std::remove_if(hypotheses_.begin(), hypotheses_.end(),
                                   [&](const Hypothesis& h) {
                                     return static_cast<double>(m.utime - h.match.utime) > rp.hypothesis_s * 1e6;
                                   }),
                    hypotheses_.end());
  std::vector<const Hypothesis*> agreeing;
  for (const Hypothesis& h : hypotheses_) {
    const double between = path_total_m_ - h.path_m;
    if (between < rp.separation_m) continue;
    const Eigen::Isometry3d d = h.T_map_session.inverse() * H;
    const double angle = Eigen::AngleAxisd(d.linear()).angle();
    if (d.translation().norm() <= rp.agree_m + rp.agree_drift_per_m * between && angle <= rp.agree_deg * M_PI / 180)
      agreeing.push_back(&h);
  }
  if (static_cast<int>(agreeing.size()) + 1 < rp.matches) {
    if (!hypotheses_.empty()) ++session_.rejected_hypotheses;  // none of the earlier ones agreed (yet)
    hypotheses_.push_back({m, H, path_total_m_});
    return false;
  }
  for (const Hypothesis* h : agreeing) {
    MapMatch earlier = h->match;
    earlier.relocalising = true;
    earlier.T_map_session = H;
    out.map_matches.push_back(earlier);
  }
  m.relocalising = true;
  m.T_map_session = H;
  out.map_matches.push_back(m);
  session_.matches += static_cast<int64_t>(out.map_matches.size());
  out.relocalised_now = true;
  relocalise(H, m.utime, m.keyframe_id);
  return true;
}

void Detector::matchPrior(int64_t id, const std::vector<Candidate>& candidates, const Eigen::Matrix3d& R_level_query,
                          Result& out) {
  const Kf& q = kfs_.at(id);
  std::vector<Eigen::Vector3f> query;
  std::vector<int64_t> tried;
  auto verifyOnto = [&](Source s, int64_t map_id, const Alignment& al, const Eigen::Isometry3d& guess) {
    tried.push_back(map_id);
    const std::vector<Eigen::Vector3f> from = prior_->submap(map_id, p_.submap_keyframes);
    if (from.empty()) return false;
    if (query.empty()) query = submap(id, Submap::UpToIt);
    Attempt a;
    a.source = s;
    a.candidate_id = map_id;
    a.descriptor_distance = al.distance;
    a.yaw_rad = al.yaw_rad;
    a.verification = verify(from, query, guess, p_.verify);
    out.map_attempts.push_back(a);
    ++session_.attempts;
    if (!a.verification.accepted) return false;
    MapMatch m;
    m.utime = q.utime;
    m.keyframe_id = id;
    m.map_keyframe_id = map_id;
    m.T_map_prior = prior_->place(map_id).T_map_body;
    m.T_prior_body = a.verification.T_from_to;
    m.covariance = a.verification.covariance;
    m.fitness_m2 = a.verification.fitness_m2;
    if (!session_.relocalised) return confirm(m, mapPose(q), out);
    out.map_matches.push_back(m);
    ++session_.matches;
    return true;
  };
  // The best of the map's descriptor candidates: its yaw between the levelled frames.
  for (const Candidate& c : candidates) {
    const Entry& ce = db_.entry(c.index);
    if (ce.session != prior_session_ || !prior_->contains(ce.id)) continue;
    if (c.alignment.distance >= p_.distance_threshold) break;
    const Eigen::Matrix3d R_level_cand = levellingRotation(prior_->place(ce.id).T_map_body.linear());
    Eigen::Isometry3d guess = Eigen::Isometry3d::Identity();
    guess.linear() = R_level_cand.transpose() * Eigen::AngleAxisd(c.alignment.yaw_rad, Eigen::Vector3d::UnitZ()) *
                     R_level_query;
    if (verifyOnto(Source::Descriptor, ce.id, c.alignment, guess)) return;
    break;
  }
  if (!session_.relocalised) {
    // Not placed yet, with a GPS fix: the map's place nearest to it by the map's own fixes, the
    // descriptors' yaw between the two as the guess (a fix says where, not which way).
    if (!p_.relocalise.gps || !last_fix_ || std::llabs(q.utime - last_fix_->utime) > p_.relocalise.gps_max_age_s * 1e6)
      return;
    const double sigma_h = std::sqrt(std::max(last_fix_->cov_enu(0, 0), last_fix_->cov_enu(1, 1)));
    const auto g = prior_->nearestToFix(*last_fix_, p_.relocalise.gps_radius_m + 3 * sigma_h);
    if (!g || std::find(tried.begin(), tried.end(), *g) != tried.end()) return;
    const auto e = prior_entry_.find(*g);
    if (e == prior_entry_.end()) return;
    const Alignment al = align(db_.entry(q.entry).descriptor, db_.entry(e->second).descriptor, p_.search.shift_search_radius);
    Eigen::Isometry3d guess = Eigen::Isometry3d::Identity();
    guess.linear() = levellingRotation(prior_->place(*g).T_map_body.linear()).transpose() *
                     Eigen::AngleAxisd(al.yaw_rad, Eigen::Vector3d::UnitZ()) * R_level_query;
    verifyOnto(Source::Gps, *g, al, guess);
    return;
  }
  // Placed: the map's keyframe nearest to the estimate, the estimate's relative pose as the guess.
  const Eigen::Isometry3d T_map_query = mapPose(q);
  const auto near = prior_->nearest(T_map_query.translation(), p_.proximity_radius_m);
  if (near && std::find(tried.begin(), tried.end(), *near) == tried.end()) {
    const auto e = prior_entry_.find(*near);
    const Alignment al = e == prior_entry_.end() ? Alignment{}
                                                 : align(db_.entry(q.entry).descriptor, db_.entry(e->second).descriptor,
                                                         p_.search.shift_search_radius);
    verifyOnto(Source::Proximity, *near, al, prior_->place(*near).T_map_body.inverse() * T_map_query);
  }
}

void Detector::localise(int64_t id, const std::vector<Candidate>& candidates, const Eigen::Matrix3d& R_level_query,
                        Result& res) {
  // The map's places are the candidates; this session's own loops are not looked for (the map,
  // fixed, holds every place it knows).
  matchPrior(id, candidates, R_level_query, res);
  if (session_.relocalised) {
    const bool on = prior_->distanceToNearest(mapPose(kfs_.at(id)).translation()) <= p_.relocalise.off_map_m;
    if (on != session_.on_map) {
      res.on_map_now = on;
      ++(on ? session_.returned : session_.left_map);
      session_.on_map = on;
    }
  }
  trimClouds();
}

void Detector::trimClouds() {
  // A query's submap is it and submap_keyframes before it; older clouds are not needed again.
  int kept = 0;
  for (auto it = kfs_.rbegin(); it != kfs_.rend(); ++it) {
    if (kept++ <= p_.submap_keyframes) continue;
    if (it->second.cloud.empty()) break;
    std::vector<Eigen::Vector3f>().swap(it->second.cloud);
  }
}

std::vector<Eigen::Vector3f> Detector::submap(int64_t centre, Submap extent) const {
  const auto c = kfs_.find(centre);
  const Eigen::Isometry3d T_centre_odom = c->second.T_odom_body.inverse();
  std::vector<Eigen::Vector3f> out;
  auto append = [&](const Kf& k) {
    const Eigen::Isometry3f T = (T_centre_odom * k.T_odom_body).cast<float>();
    for (const auto& p : k.cloud) out.push_back(T * p);
  };
  append(c->second);
  auto it = c;
  for (int n = 0; n < p_.submap_keyframes && it != kfs_.begin(); ++n) append((--it)->second);
  if (extent == Submap::AroundIt) {
    it = std::next(c);
    for (int n = 0; n < p_.submap_keyframes && it != kfs_.end(); ++n, ++it) append(it->second);
  }
  return out;
}

std::optional<int64_t> Detector::nearest(const Eigen::Isometry3d& T_map_query, int64_t utime) const {
  std::optional<int64_t> best;
  double best_d = p_.proximity_radius_m;
  for (const auto& [id, k] : kfs_) {
    if (static_cast<double>(utime - k.utime) < p_.search.exclude_recent_s * 1e6) break;  // in time order
    const double d = (mapPose(k).translation() - T_map_query.translation()).norm();
    if (d <= best_d) best_d = d, best = id;
  }
  return best;
}

Attempt Detector::attempt(Source s, int64_t cand, int64_t query, const Alignment& al, const Eigen::Isometry3d& guess) const {
  Attempt a;
  a.source = s;
  a.candidate_id = cand;
  a.descriptor_distance = al.distance;
  a.yaw_rad = al.yaw_rad;
  a.verification = verify(submap(cand, Submap::AroundIt), submap(query, Submap::UpToIt), guess, p_.verify);
  return a;
}

const char* const kAttemptsCsvHeader =
    "to_id,from_id,source,descriptor_distance,yaw_rad,converged,accepted,fitness_m2,overlap,points_from,"
    "points_to,x,y,z,qw,qx,qy,qz,reason\n";

std::string attemptCsvRow(int64_t to_id, const Attempt& a, const char* source) {
  const Verification& v = a.verification;
  const Eigen::Quaterniond qt(v.T_from_to.linear());
  const Eigen::Vector3d t = v.T_from_to.translation();
  std::ostringstream s;
  s.precision(10);
  s << to_id << "," << a.candidate_id << "," << source << "," << a.descriptor_distance << "," << a.yaw_rad
    << "," << v.converged << "," << v.accepted << "," << v.fitness_m2 << "," << v.overlap << "," << v.points_from
    << "," << v.points_to << "," << t.x() << "," << t.y() << "," << t.z() << "," << qt.w() << ","
    << qt.x() << "," << qt.y() << "," << qt.z() << ",\"" << v.reason << "\"\n";
  return s.str();
}

void Detector::addGps(const GpsFix& f) {
  if (f.fix_type == FixType::None || !f.cov_enu.allFinite()) return;
  if (last_fix_ && f.utime < last_fix_->utime) return;
  last_fix_ = f;
}

Result Detector::addKeyframe(const Keyframe& k) {
  if (!kfs_.empty() && k.id <= kfs_.rbegin()->first)
    throw std::invalid_argument("keyframe " + std::to_string(k.id) + " is not after keyframe " +
                                std::to_string(kfs_.rbegin()->first));
  Result res;
  res.id = k.id;
  res.utime = k.utime;
  if (!kfs_.empty()) path_total_m_ += (kfs_.rbegin()->second.T_odom_body.translation() - k.T_odom_body.translation()).norm();
  const Eigen::Isometry3d T_map_query = T_map_odom_ * k.T_odom_body;
  const Eigen::Matrix3d R_level_query = levellingRotation(T_map_query.linear());

  const auto t0 = std::chrono::steady_clock::now();
  Entry e;
  e.id = k.id;
  e.utime = k.utime;
  e.descriptor = makeDescriptor(k.cloud, R_level_query, p_.descriptor);
  e.ring_key = e.descriptor.ringKey();
  e.T_map_body = T_map_query;
  const std::vector<Candidate> candidates = db_.search(e.descriptor, k.utime);
  res.query_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  for (const Candidate& c : candidates) {
    const Entry& ce = db_.entry(c.index);
    if (ce.session == 0 && !res.best) res.best = c, res.best_id = ce.id;
    if (ce.session != 0 && ce.session != prior_session_ && !res.place && c.alignment.distance < p_.distance_threshold)
      res.place = Place{ce.session, ce.id, c.alignment.distance, c.alignment.yaw_rad, ce.T_map_body};
  }

  Kf kf;
  kf.utime = k.utime;
  kf.T_odom_body = k.T_odom_body;
  kf.entry = db_.size();
  kf.cloud = voxelDownsample(k.cloud, p_.verify.voxel_m);
  kfs_.emplace(k.id, std::move(kf));
  db_.add(std::move(e));

  if (prior_) {
    localise(k.id, candidates, R_level_query, res);
    return res;
  }

  // The descriptor's candidate: its yaw between the levelled frames, no translation (a revisit).
  if (res.best && res.best->alignment.distance < p_.distance_threshold) {
    const Kf& c = kfs_.at(res.best_id);
    const Eigen::Matrix3d R_level_cand = levellingRotation(mapPose(c).linear());
    Eigen::Isometry3d guess = Eigen::Isometry3d::Identity();
    guess.linear() = R_level_cand.transpose() * Eigen::AngleAxisd(res.best->alignment.yaw_rad, Eigen::Vector3d::UnitZ()) *
                     R_level_query;
    res.attempts.push_back(attempt(Source::Descriptor, res.best_id, k.id, res.best->alignment, guess));
  }
  // The nearest keyframe in the map: the estimate's relative pose as the guess.
  if (p_.proximity && (res.attempts.empty() || !res.attempts.back().verification.accepted)) {
    const auto near = nearest(T_map_query, k.utime);
    if (near && (res.attempts.empty() || res.attempts.back().candidate_id != *near))
      res.attempts.push_back(attempt(Source::Proximity, *near, k.id,
                                     align(db_.entry(kfs_.at(k.id).entry).descriptor,
                                           db_.entry(kfs_.at(*near).entry).descriptor, p_.search.shift_search_radius),
                                     mapPose(kfs_.at(*near)).inverse() * T_map_query));
  }
  for (const Attempt& a : res.attempts) {
    if (!a.verification.accepted) continue;
    Loop l;
    l.from_id = a.candidate_id;
    l.to_id = k.id;
    l.utime = k.utime;
    l.T_from_to = a.verification.T_from_to;
    l.covariance = a.verification.covariance;
    l.descriptor_distance = a.descriptor_distance;
    l.fitness_m2 = a.verification.fitness_m2;
    l.source = a.source;
    res.loop = l;
    break;
  }
  return res;
}

void Detector::save(const std::filesystem::path& path) {
  for (const auto& [id, k] : kfs_) db_.entry(k.entry).T_map_body = mapPose(k);
  db_.save(path);
}

}  // namespace gcslam::scancontext
