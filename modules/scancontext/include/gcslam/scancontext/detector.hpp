#pragma once
// The loop detector (no LCM): every keyframe is described and searched in the database
// (descriptor candidates), and compared with the keyframes near its estimated pose (proximity
// candidates); the best of each is verified by registering the two submaps, and a verified one
// becomes a loop for the graph. Wrong loops bend maps for good: precision comes before recall.
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/messages.hpp"
#include "gcslam/common/binary.hpp"
#include "gcslam/scancontext/database.hpp"
#include "gcslam/scancontext/descriptor.hpp"
#include "gcslam/scancontext/prior_map.hpp"
#include "gcslam/scancontext/verify.hpp"

namespace gcslam::scancontext {

/// Coming back to a saved map (`--map`, section `scancontext.relocalise`): when a session's place
/// in the map counts as found, and when it has left the map.
struct RelocaliseParams {
  /// verified matches onto the map whose session-to-map transforms agree before one is accepted
  /// (a single verification can be of a look-alike place; two at places apart rarely agree)
  int matches = 2;
  double agree_m = 1.0;             ///< [m] their transforms' positions agree this well ...
  double agree_deg = 2.0;           ///< [deg] ... and their rotations
  double agree_drift_per_m = 0.02;  ///< plus this per metre of odometry between them (its drift)
  double separation_m = 5.0;        ///< [m] of odometry between two matches that count (not one view twice)
  double hypothesis_s = 120.0;      ///< [s] an unconfirmed match is forgotten after this
  double off_map_m = 20.0;          ///< [m] from every keyframe of the map: the session is off it
  int cache_keyframes = 200;        ///< the map's downsampled clouds kept in memory
  /// With a GPS fix and a map that recorded its own (DIR/gps.csv): before the session is placed,
  /// the map's keyframe whose fix is nearest to the session's newest one (within gps_radius_m
  /// plus 3 sigma of the fix, the fix at most gps_max_age_s older than the keyframe) is verified
  /// too. A guess to verify, not to trust: its match is confirmed as any other.
  bool gps = true;
  double gps_radius_m = 10.0;   ///< [m]
  double gps_max_age_s = 0.5;   ///< [s]
};

struct Params {
  DescriptorParams descriptor;
  SearchParams search;
  VerifyParams verify;
  double distance_threshold = 0.4;   ///< a descriptor candidate below this is verified
  bool proximity = true;             ///< also verify the nearest keyframe within the radius
  double proximity_radius_m = 5.0;   ///< [m] around the keyframe's estimated pose in the map
  int submap_keyframes = 5;          ///< neighbours on each side of the older keyframe, before the newer
  std::string load_path;             ///< a saved database to recognise earlier runs' places in
  std::string save_path;             ///< where the node saves it (empty: DIR/scancontext.bin of gcslam run)
  RelocaliseParams relocalise;
  /// A finished run to localise in (`runtime.map`, `--map`): its places and clouds; empty: none.
  std::string map_dir;

  static Params fromYaml(const config::Section& s);
};

enum class Source { Descriptor, Proximity, Gps };
const char* name(Source s);

/// One candidate verified.
struct Attempt {
  Source source = Source::Descriptor;
  int64_t candidate_id = 0;
  double descriptor_distance = 1;  ///< at the best shift (also for proximity candidates)
  double yaw_rad = 0;              ///< [rad] the descriptor's yaw
  Verification verification;
};

/// loop_attempts.csv, one row per verification: its header, and the row of attempt `a` for
/// keyframe `to_id` (from_id the candidate, `source` how it was found).
extern const char* const kAttemptsCsvHeader;
std::string attemptCsvRow(int64_t to_id, const Attempt& a, const char* source);

/// A verified loop (what GCSLAM_LOOP carries) and how its candidate was found.
struct Loop : LoopClosure {
  Source source = Source::Descriptor;
};

/// A place of an earlier run recognised by its descriptor (not verified: its cloud is not kept).
struct Place {
  int32_t session = 0;
  int64_t id = 0;  ///< the earlier run's keyframe id
  double distance = 1, yaw_rad = 0;
  Eigen::Isometry3d T_map_body = Eigen::Isometry3d::Identity();  ///< in the earlier run's map
};

/// Where the session stands against the saved map.
struct SessionState {
  bool relocalised = false;
  int64_t relocalised_at_utime = 0;  ///< [us] the keyframe that confirmed it
  int64_t relocalised_keyframe = -1;
  Eigen::Isometry3d T_map_session = Eigen::Isometry3d::Identity();
  double path_until_m = 0;           ///< [m] of odometry from the first keyframe until then
  bool on_map = false;               ///< within off_map_m of the map's keyframes (relocalised)
  int64_t left_map = 0, returned = 0;  ///< times it went off the map and came back
  int64_t matches = 0, attempts = 0, rejected_hypotheses = 0;
};

struct Result {
  int64_t id = 0, utime = 0;
  /// The best descriptor candidate of this run, whether below the threshold or not.
  std::optional<Candidate> best;
  int64_t best_id = -1;
  std::vector<Attempt> attempts;
  std::optional<Loop> loop;
  std::optional<Place> place;
  double query_ms = 0;  ///< [ms] descriptor, search and column shift
  /// With a saved map: the verifications onto it, the matches accepted (with `relocalising`
  /// set on those that placed the session, the older first), and a change of on_map.
  std::vector<Attempt> map_attempts;
  std::vector<MapMatch> map_matches;
  bool relocalised_now = false;
  std::optional<bool> on_map_now;
};

class Detector {
 public:
  explicit Detector(const Params& p);

  Result addKeyframe(const Keyframe& k);
  /// A GPS fix of the session (GCSLAM_GPS), kept for the map's GPS candidate (RelocaliseParams::gps).
  void addGps(const GpsFix& f);
  /// The graph's optimised T_map_body of keyframes (GCSLAM_PATH): proximity and levelling use
  /// them, and the odometry's pose moved by the newest one's correction for those after.
  /// `session_frame`: the path is still in the session's own frame (the graph has not applied
  /// the relocalisation yet), so T_map_session is applied to it here.
  void setPath(const std::vector<KeyframePose>& path, bool session_frame = false);
  const SessionState& session() const { return session_; }
  const PriorMap* prior() const { return prior_.get(); }
  /// With a saved map, a resumed module: the session's state after each keyframe (placed or
  /// not, the matches waiting for confirmation, T_map_odom), written and read back whole; a
  /// record that crosses the placement moves the places restored before it into the map's frame.
  void writeSession(ByteWriter& w) const;
  void readSession(ByteReader& r);
  /// Saves the database with every keyframe at its best pose.
  void save(const std::filesystem::path& path);
  // A resumed module (docs/DECISIONS.md 78): each place as the journal holds it, put back without
  // querying or verifying again.
  /// Keyframe `id`'s place: time, odometry pose, descriptor, pose in the map when added, and the
  /// cloud kept for verification.
  void writePlace(ByteWriter& w, int64_t id) const;
  /// Adds a place writePlace wrote; returns its time. Throws naming the field and byte (ByteReader).
  int64_t readPlace(ByteReader& r);
  const Eigen::Isometry3d& mapFromOdom() const { return T_map_odom_; }
  /// The newest keyframe's id (-1: none).
  int64_t newestId() const { return kfs_.empty() ? -1 : kfs_.rbegin()->first; }
  /// The newest keyframe's time [us] (0: none).
  int64_t newestUtime() const { return kfs_.empty() ? 0 : kfs_.rbegin()->second.utime; }
  void restoreMapFromOdom(const Eigen::Isometry3d& T) { T_map_odom_ = T; }
  const Database& database() const { return db_; }
  Database& database() { return db_; }
  const Params& params() const { return p_; }

 private:
  struct Kf {
    int64_t utime = 0;
    Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
    std::optional<Eigen::Isometry3d> T_map_body;  ///< from the graph
    size_t entry = 0;                             ///< in the database
    std::vector<Eigen::Vector3f> cloud;           ///< downsampled to the verification voxel
  };
  Eigen::Isometry3d mapPose(const Kf& k) const;
  /// A submap about a keyframe: it and `submap_keyframes` before it, or also as many after it
  /// (a candidate, whose later keyframes exist), in the centre keyframe's frame.
  enum class Submap { UpToIt, AroundIt };
  std::vector<Eigen::Vector3f> submap(int64_t centre, Submap extent) const;
  std::optional<int64_t> nearest(const Eigen::Isometry3d& T_map_query, int64_t utime) const;
  Attempt attempt(Source s, int64_t cand, int64_t query, const Alignment& al, const Eigen::Isometry3d& guess) const;

  /// Keyframe `id` of a session localising in the saved map: its candidates there, whether it
  /// is on the map, the clouds it no longer needs dropped.
  void localise(int64_t id, const std::vector<Candidate>& candidates, const Eigen::Matrix3d& R_level_query, Result& res);
  /// The saved map's candidates for keyframe `id`: verified, the accepted ones matches.
  void matchPrior(int64_t id, const std::vector<Candidate>& candidates, const Eigen::Matrix3d& R_level_query, Result& out);
  /// Accepts or remembers a match before the relocalisation; true once confirmed.
  bool confirm(MapMatch& m, const Eigen::Isometry3d& T_frame_query, Result& out);
  void relocalise(const Eigen::Isometry3d& T_map_session, int64_t utime, int64_t id);
  /// Localise mode keeps only the clouds its own submaps need.
  void trimClouds();

  struct Hypothesis {
    MapMatch match;
    Eigen::Isometry3d T_map_session;
    double path_m = 0;
  };
  Params p_;
  Database db_;
  std::unique_ptr<PriorMap> prior_;
  int32_t prior_session_ = -1;  ///< the database's session number of the map's places (-1: none)
  std::map<int64_t, size_t> prior_entry_;  ///< the map's keyframe id -> its database entry
  SessionState session_;
  std::vector<Hypothesis> hypotheses_;
  double path_total_m_ = 0;  ///< [m] odometry path up to the newest keyframe
  std::map<int64_t, Kf> kfs_;
  Eigen::Isometry3d T_map_odom_ = Eigen::Isometry3d::Identity();  ///< of the newest keyframe on the path
  std::optional<GpsFix> last_fix_;  ///< the session's newest usable fix
};

}  // namespace gcslam::scancontext
