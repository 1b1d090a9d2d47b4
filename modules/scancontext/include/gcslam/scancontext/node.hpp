#pragma once
// The loop detector's LCM node: GCSLAM_KEYFRAME and GCSLAM_PATH in, GCSLAM_LOOP out; with a
// saved map (`--map`), GCSLAM_MAP_MATCH out instead: the keyframes verified against the map's. At the end
// it saves the place database (scancontext.bin), what it tried (scancontext_queries.csv,
// loop_attempts.csv: deterministic) and how long it took (scancontext_timing.csv) into gcslam
// run's folder, or beside `save_path`. With a checkpoint (a live module started with --out) its
// journal gets each place as it is added, with what the keyframe added to the CSV files, and
// each new correction: a restarted detector has its database back without querying again.
#include <filesystem>
#include <memory>
#include <string>

#include "gcslam/lcm/catch_up.hpp"
#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/scancontext/detector.hpp"

namespace gcslam::scancontext {

class ScanContextNode : public lcm::Node {
 public:
  ScanContextNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o);
  void finish() override;
  std::vector<std::pair<std::string, double>> statusValues() const override;
  bool keepsJournal() const override { return checkpointing(); }
  void replayRecord(const checkpoint::Record& r) override;
  void afterResume() override;
  /// The newest place restored: the odometry publishes again the keyframes after it.
  std::optional<int64_t> resumedFromUtime() const override { return resumed_from_utime_; }

 private:
  /// Journal records: a place (Detector::writePlace, the CSV rows, the counters after it) and
  /// a new correction T_map_odom.
  /// With a saved map also the session's state after each keyframe (Detector::writeSession).
  enum Record : uint8_t { kPlace = kOwnRecords, kMapFromOdom, kSession };
  void addKeyframe(const Keyframe& k);
  void journalPlace(int64_t id, size_t queries_from, size_t attempts_from, size_t timing_from);
  void writeCounters(ByteWriter& w) const;
  void readCounters(ByteReader& r);
  void handle(const Result& r);
  void handleMap(const Result& r);
  void attemptRow(int64_t to_id, const Attempt& a, const char* source);
  Detector core_;
  lcm::Channels ch_;
  std::filesystem::path save_path_;
  std::string queries_csv_, attempts_csv_, timing_csv_;
  int64_t keyframes_ = 0, descriptor_candidates_ = 0, proximity_candidates_ = 0, loops_ = 0,
          loops_descriptor_ = 0, loops_proximity_ = 0, places_ = 0;
  lcm::CatchUp<Keyframe> catch_up_;
  int64_t resumed_from_utime_ = 0;  ///< [us] the newest place restored
};

/// The node with the config's `scancontext` section (gcslam run's registry and gcslam-scancontext).
std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o);

}  // namespace gcslam::scancontext
