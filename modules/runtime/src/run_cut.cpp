#include "gcslam/runtime/run_cut.hpp"

#include "gcslam/common/binary.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/state_io.hpp"
#include "gcslam/lcm/stack_config.hpp"

namespace gcslam::runtime {
namespace fs = std::filesystem;

fs::path runCutFile(const fs::path& run_dir) { return lcm::checkpointDir(run_dir) / "run.cut"; }
fs::path runConfigFile(const fs::path& run_dir) { return lcm::checkpointDir(run_dir) / "config.yaml"; }

checkpoint::Identity runIdentity(const std::string& session, const std::string& config_yaml) {
  return {"run", session, checkpoint::hashText(config_yaml)};
}

std::string encodeRunCut(const RunCut& c) {
  ByteWriter w;
  state::put(w, c.input);
  state::putAll(w, c.modules, [](ByteWriter& o, const std::string& m) { state::put(o, m); });
  state::put(w, c.gt), state::put(w, c.record), state::put(w, c.record_channels);
  w.put(c.messages_in), w.put(c.scans);
  w.put(static_cast<uint8_t>(c.next_known)), w.put(c.next_utime);
  state::put(w, c.next_channel);
  state::put(w, c.timing_csv);
  w.put(c.record_events), w.put(c.record_bytes);
  state::put(w, c.recorder);
  state::putAll(w, c.parts, [](ByteWriter& o, const lcm::CutPart& p) {
    o.put(p.version);
    state::put(o, p.state);
    o.put(p.journal_bytes);
    state::put(o, p.counters);
  });
  state::putAll(w, c.resumes, [](ByteWriter& o, const RunResume& r) {
    o.put(r.messages_in);
    o.put(r.scans);
  });
  return w.bytes();
}

RunCut decodeRunCut(const std::string& bytes, const std::string& name) {
  ByteReader r(bytes, name);
  RunCut c;
  c.input = state::getString(r, "the input");
  state::getAll(r, sizeof(uint64_t), "the modules", c.modules,
                [](ByteReader& i) { return state::getString(i, "a module's name"); });
  c.gt = state::getString(r, "the ground truth's path");
  c.record = state::getString(r, "the recording's path");
  c.record_channels = state::getString(r, "the recorded channels");
  c.messages_in = r.get<int64_t>("the input messages");
  c.scans = r.get<int64_t>("the scans");
  if (c.messages_in < 0 || c.scans < 0 || c.scans > c.messages_in)
    r.fail("the cut's position is impossible: " + std::to_string(c.scans) + " scans in " +
           std::to_string(c.messages_in) + " messages");
  c.next_known = r.get<uint8_t>("the next message's flag") != 0;
  c.next_utime = r.get<int64_t>("the next message's time");
  c.next_channel = state::getString(r, "the next message's channel");
  c.timing_csv = state::getString(r, "the timing table");
  c.record_events = r.get<int64_t>("the recorded events");
  c.record_bytes = r.get<uint64_t>("the recording's length");
  c.recorder = state::getString(r, "the recorder's state");
  state::getAll(r, sizeof(uint32_t) + 3 * sizeof(uint64_t), "the modules' states", c.parts, [](ByteReader& i) {
    lcm::CutPart p;
    p.version = i.get<uint32_t>("a module's state version");
    p.state = state::getString(i, "a module's state");
    p.journal_bytes = i.get<uint64_t>("a module's journal length");
    p.counters = state::getString(i, "a module's counters");
    return p;
  });
  if (c.parts.size() != c.modules.size())
    r.fail(std::to_string(c.parts.size()) + " module states for " + std::to_string(c.modules.size()) + " modules");
  state::getAll(r, 2 * sizeof(int64_t), "the earlier resumes", c.resumes, [](ByteReader& i) {
    RunResume x;
    x.messages_in = i.get<int64_t>("a resume's position");
    x.scans = i.get<int64_t>("a resume's scans");
    return x;
  });
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the cut");
  return c;
}

RunCut readRunCut(const fs::path& run_dir, std::string* session) {
  const fs::path file = runCutFile(run_dir), config = runConfigFile(run_dir);
  if (!fs::exists(file))
    throw std::runtime_error(run_dir.string() + " holds no checkpoint of gcslam run (" + file.string() +
                             " missing): a run that finished removed it, or the run was started with --no-checkpoint");
  const auto s = checkpoint::readSession(lcm::checkpointDir(run_dir));
  if (!s) throw checkpoint::Refused(checkpoint::sessionFile(lcm::checkpointDir(run_dir)).string() + ": missing, beside " + file.string());
  if (!fs::exists(config)) throw checkpoint::Refused(config.string() + ": missing, beside " + file.string());
  const checkpoint::Snapshot snap = checkpoint::readSnapshot(file, runIdentity(*s, readFile(config)), kRunCutVersion);
  try {
    RunCut c = decodeRunCut(snap.payload, file.string());
    *session = *s;
    return c;
  } catch (const std::runtime_error& e) {
    throw checkpoint::Refused(e.what());
  }
}

}  // namespace gcslam::runtime
