#pragma once
// What the viewer shows, kept for every page: the map as chunks (keyframe clouds, or pieces of a
// finished run's map.pcd) within a point budget, the optimised keyframe poses, the odometry and
// corrected-pose trajectories, the newest scan, loop closures, GPS fixes and each module's
// status. Thread-safe: the LCM thread (or a run's loader) writes, each page's sender reads.
// A page is brought up to date by collect(), which sends only what it lacks and, for a page
// that fell behind, only the newest state of each layer: scans it could not take are skipped
// (counted), never queued.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gcslam/common/messages.hpp"
#include "gcslam/view/protocol.hpp"

namespace gcslam::view {

struct SceneParams {
  size_t point_budget = 1'000'000;      ///< map points kept and sent to a page, at most
  size_t scan_points = 30'000;          ///< points of the newest scan sent, at most (a VLP-16 sweep is 28.8 k)
  size_t trajectory_points = 200'000;   ///< per trajectory; beyond it every second one is dropped
  size_t gps_points = 100'000;          ///< fixes kept; beyond it every second one is dropped
};

/// A module's newest GCSLAM_STATUS, as the panel shows it.
/// What one page has been sent (owned by its sender).
struct ClientSync {
  std::map<int64_t, uint64_t> chunks;  ///< chunk id -> version sent
  uint64_t keyframes = 0, loops = 0, gps = 0, status = 0, info = 0;
  uint64_t scan = 0;  ///< sequence number of the newest scan sent (0: none)
  uint64_t odometry_epoch = 0, pose_epoch = 0, gps_epoch = 0;
  size_t odometry_sent = 0, pose_sent = 0, gps_sent = 0;
  uint64_t scans_skipped = 0;  ///< newer scans arrived before this page could take the last one
};

struct SceneStats {
  size_t chunks = 0, map_points = 0, map_points_received = 0;
  size_t stride = 1;  ///< map points kept: one in `stride` of what arrived
  size_t keyframes = 0, odometry = 0, poses = 0, loops = 0, gps = 0;
  uint64_t scans = 0;
};

class Scene {
 public:
  explicit Scene(SceneParams p = {});

  /// A keyframe cloud (or a piece of a map): replaces the chunk of the same id. Its points are
  /// thinned with the scene's stride; past the budget the stride doubles for every chunk.
  void addChunk(ChunkData c);
  /// The optimised keyframe poses (the whole path, replacing the previous one).
  void setKeyframes(std::vector<KeyframePose> k);
  void addTrajectoryPoint(TrajectoryKind which, int64_t utime, const Eigen::Vector3d& p);
  /// The newest scan (thinned to scan_points).
  void setScan(ScanData s);
  void addLoop(const LoopEdge& l);
  void addGps(const GpsPoint& g);
  void setGpsAlignment(const GpsAlignment& a);
  void setStatus(ModuleStatus s);
  /// The session's description for the page (mode, source, ...); `complete` once a finished
  /// run or log is wholly in (a screenshot waits for it).
  void setInfo(nlohmann::json info);
  /// Figures of the viewer itself, shown as module "view".
  void setViewerValues(std::vector<std::pair<std::string, double>> values);

  /// Frames that bring `sync` up to date, at most about `max_bytes` (a chunk is never split;
  /// what does not fit comes at the next call). Text frames (info, status) first.
  std::vector<Frame> collect(ClientSync& sync, size_t max_bytes) const;
  /// Everything, as a fresh page would get it.
  std::vector<Frame> snapshot() const;

  /// Increases with every change.
  uint64_t version() const;
  /// Waits until version() != seen or the timeout passes; returns version().
  uint64_t waitForChange(uint64_t seen, std::chrono::milliseconds timeout) const;
  SceneStats stats() const;
  const SceneParams& params() const { return p_; }

 private:
  struct Chunk {
    std::shared_ptr<const ChunkData> data;
    uint64_t version = 0;
  };
  template <class T>
  struct Series {
    std::vector<T> items;
    uint64_t epoch = 1;  ///< bumped when thinned: pages then take it again from the start
    uint64_t version = 0;
  };
  void changed();  ///< with mutex_ held
  template <class T>
  void append(Series<T>& s, const T& item, size_t cap);
  void rethinAll();  ///< with mutex_ held
  nlohmann::json statusJson() const;

  SceneParams p_;
  mutable std::mutex mutex_;
  mutable std::condition_variable cv_;
  uint64_t version_ = 0;
  std::map<int64_t, Chunk> chunks_;
  size_t stride_ = 1, map_points_ = 0, map_points_received_ = 0;
  std::vector<KeyframePose> keyframes_;
  uint64_t keyframes_version_ = 0;
  Series<TrajectoryPoint> odometry_, poses_;
  std::shared_ptr<const ScanData> scan_;
  uint64_t scan_version_ = 0, scans_ = 0;
  std::vector<LoopEdge> loops_;
  uint64_t loops_version_ = 0;
  Series<GpsPoint> gps_;
  GpsAlignment gps_alignment_;
  /// A module's newest report, and its messages in per second between its last two [Hz] (-1: unknown).
  struct StatusShown {
    ModuleStatus status;
    double rate_in_hz = -1;
  };
  std::map<std::string, StatusShown> statuses_;
  std::vector<std::pair<std::string, double>> viewer_values_;
  uint64_t status_version_ = 0;
  nlohmann::json info_ = nlohmann::json::object();
  uint64_t info_version_ = 0;
};

}  // namespace gcslam::view
