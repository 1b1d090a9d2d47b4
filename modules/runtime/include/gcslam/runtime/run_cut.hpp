#pragma once
// gcslam run's checkpoint (docs/DECISIONS.md 79): a cut, every module's state at one input
// position together with the run's own (what it was asked, how far it read, what the recorder
// and the timing table hold), in RUN/checkpoint/run.cut. `gcslam run --resume RUN` reads the input
// again to that position without the modules, restores them and goes on: the outputs are those
// of a run that was never stopped.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "gcslam/common/checkpoint.hpp"
#include "gcslam/lcm/node.hpp"

namespace gcslam::runtime {

/// An earlier resume of the run, for status.json's `resumes`.
struct RunResume {
  int64_t messages_in = 0;  ///< input messages the run had published at the cut it resumed from
  int64_t scans = 0;
};

struct RunCut {
  // What the run was asked (so that --resume RUN needs nothing else). Paths are absolute.
  std::string input;
  std::vector<std::string> modules;
  std::string gt, record, record_channels;
  // Where it was.
  int64_t messages_in = 0;  ///< input messages published before the cut
  int64_t scans = 0;
  /// The input message right after the cut (a cut made before a scan), to check that the input
  /// read again is the one the run read; a cut made when the run was stopped has none.
  bool next_known = false;
  int64_t next_utime = 0;
  std::string next_channel;
  std::string timing_csv;    ///< timing.csv's rows so far (its header included)
  int64_t record_events = 0;  ///< --record: events in its log at the cut
  uint64_t record_bytes = 0;  ///< and the log's length [byte]
  std::string recorder;       ///< Recorder::save
  std::vector<lcm::CutPart> parts;  ///< one per module, in `modules`' order
  std::vector<RunResume> resumes;   ///< the resumes before this cut
};

/// RUN/checkpoint/run.cut.
std::filesystem::path runCutFile(const std::filesystem::path& run_dir);
/// RUN/checkpoint/config.yaml: the config in effect (overrides applied), which a resume loads.
std::filesystem::path runConfigFile(const std::filesystem::path& run_dir);
/// The cut's identity: module "run", the run's session, the hash of its config.yaml.
checkpoint::Identity runIdentity(const std::string& session, const std::string& config_yaml);

/// The bytes of a cut (checkpoint::encodeSnapshot's payload) and back. decodeRunCut throws
/// std::runtime_error naming `name` and the byte.
std::string encodeRunCut(const RunCut& cut);
RunCut decodeRunCut(const std::string& bytes, const std::string& name);
constexpr uint32_t kRunCutVersion = 1;

/// Reads RUN's cut: its session, its config.yaml, then run.cut against them. Throws
/// checkpoint::Refused naming the file and the byte, or std::runtime_error when RUN has no cut.
RunCut readRunCut(const std::filesystem::path& run_dir, std::string* session);

}  // namespace gcslam::runtime
