#include "gcslam/lcm/module_main.hpp"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/stop.hpp"
#include "gcslam/common/time.hpp"

namespace gcslam::lcm {
namespace {
constexpr int kHandleTimeoutMs = 100;  ///< [ms] how often the stop flag is looked at

/// The session: --session, else the run folder's, else a new one (written to the folder).
std::string runSession(const std::filesystem::path& out, const std::string& given) {
  const std::filesystem::path dir = checkpointDir(out);
  const auto existing = checkpoint::readSession(dir);
  if (!given.empty()) {
    if (!checkpoint::isSessionId(given)) throw std::runtime_error("--session '" + given + "' is not 32 hex digits");
    if (!existing) checkpoint::writeSession(dir, given);
    return given;
  }
  if (existing) return *existing;
  const std::string s = checkpoint::newSessionId();
  checkpoint::writeSession(dir, s);
  return s;
}
}  // namespace

int runModuleMain(int argc, char** argv, const std::string& module, const std::string& description,
                  const NodeFactory& factory) {
  CLI::App app{description};
  std::string config, url, out, session;
  bool fresh = false;
  std::vector<std::string> overrides;
  app.add_option("--config", config, "YAML config")->required()->check(CLI::ExistingFile);
  app.add_option("--lcm-url", url, "LCM URL (default: runtime.lcm_url)");
  app.add_option("--set", overrides, "override a config value, key=value (repeatable)");
  app.add_option("--out", out, "run folder: the module's outputs and its checkpoint (RUN/checkpoint), from which "
                               "it resumes when started again");
  app.add_option("--session", session, "the run's session (32 hex digits; default: the run folder's, or a new one)")
      ->needs("--out");
  app.add_flag("--fresh", fresh, "discard this module's checkpoint in --out and start afresh")->needs("--out");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  const std::string name = "gcslam-" + module;
  try {
    const StackConfig sc = loadStackConfig(config, overrides);
    log::setLevel(sc.runtime.logLevel());
    if (url.empty()) url = sc.runtime.lcm_url;
    ::lcm::LCM lcm(url);
    if (!lcm.good()) throw std::runtime_error("cannot open LCM " + url);
    NodeOptions options = sc.nodeOptions();
    if (!out.empty()) {
      std::filesystem::create_directories(out);
      options.out_dir = out;
      options.checkpoint = checkpointOptions(sc, module, out, runSession(out, session), CheckpointOptions::Trigger::Module);
    }
    const std::unique_ptr<Node> node = factory(lcm, sc, options);
    if (!out.empty()) {
      if (fresh) {
        node->discardCheckpoint();
        GCSLAM_INFO(module, "--fresh: its checkpoint in " << options.checkpoint.dir.string() << " discarded");
      }
      try {
        GCSLAM_INFO(module, node->resume().summary);
        node->publishStatus();  // says at once whether and from where it resumed
      } catch (const checkpoint::Refused& e) {
        std::fprintf(stderr, "%s: cannot resume from its checkpoint: %s; --fresh discards it and starts afresh\n",
                     name.c_str(), e.what());
        return cli::kExitRefused;
      }
    }
    stop::onSignals();  // the first SIGINT or SIGTERM: finish and save; a second: the end at once
    GCSLAM_INFO(module, "running on " << url);
    while (!stop::requested() && node->fatal().empty()) {
      // Messages held by a late limit (the odometry's scans, Node::setLateLimit) go once LCM
      // has nothing else ready: everything queued is read first, so the node knows the newest.
      if (!node->holding()) {
        lcm.handleTimeout(kHandleTimeoutMs);
      } else if (lcm.handleTimeout(0) == 0) {
        node->idle();
      }
    }
    if (!node->fatal().empty()) {
      node->publishStatus();
      std::fprintf(stderr, "%s: cannot go on: %s\n", name.c_str(), node->fatal().c_str());
      return cli::kExitRefused;
    }
    // What waited when the stop came (a back-end behind its input: the mapping's queued
    // keyframes) is handled before the outputs are saved; a message received after the stop ends
    // it, and a second signal ends the process at once.
    const int64_t stop_utime = wallUtimeNow();
    int64_t drained = 0;
    while (node->fatal().empty() && node->lastReceivedUtime() < stop_utime &&
           (lcm.handleTimeout(0) > 0 || node->idle()))
      ++drained;
    if (drained > 0) GCSLAM_INFO(module, "stop: handled the " << drained << " messages that were waiting");
    node->finish();
    node->publishStatus();
    GCSLAM_INFO(module, "stopped: " << node->messagesIn() << " messages in, " << node->messagesOut() << " out, "
                                    << node->drops() << " dropped, " << node->errors() << " errors");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", name.c_str(), e.what());
    return 1;
  }
}

}  // namespace gcslam::lcm
