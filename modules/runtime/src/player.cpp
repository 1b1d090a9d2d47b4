#include "gcslam/runtime/player.hpp"

#include <chrono>
#include <stdexcept>
#include <thread>

#include "gcslam/common/time.hpp"
#include "gcslam/lcm/node.hpp"
#include "gcslam/runtime/input.hpp"

namespace gcslam::runtime {
namespace {

/// The player on GCSLAM_STATUS: what the validation dropped, by reason, and the damage met.
class PlayerStatus : public lcm::Node {
 public:
  PlayerStatus(::lcm::LCM& lcm, const lcm::StackConfig& stack, const InputStream& input)
      : Node(lcm, "player", stack.nodeOptions()), input_(input) {}
  std::vector<std::pair<std::string, double>> statusValues() const override {
    std::vector<std::pair<std::string, double>> v;
    double total = 0;
    for (const auto& [reason, n] : input_.rejected()) total += static_cast<double>(n);
    v.emplace_back("input_rejected", total);
    v.emplace_back("input_damaged", static_cast<double>(input_.damage().size()));
    for (const auto& [reason, n] : input_.rejected()) v.emplace_back("rejected " + reason, static_cast<double>(n));
    return v;
  }

 private:
  const InputStream& input_;
};

}  // namespace

PlayerSummary play(::lcm::LCM& lcm, const PlayerOptions& o, const lcm::StackConfig& stack,
                   const std::function<bool()>& stop) {
  if (o.speed < 0) throw std::invalid_argument("--speed must be >= 0 (0: as fast as possible)");
  if (o.start_s < 0 || o.duration_s < 0)
    throw std::invalid_argument("--start and --duration must be >= 0");
  auto input = openInput(o.input, stack);
  PlayerStatus status(lcm, stack, *input);
  PlayerSummary s;
  Progress progress("gcslam-player", input->totalScans());
  const auto wall0 = std::chrono::steady_clock::now();
  int64_t first_utime = 0, play_utime0 = 0;
  bool have_first = false, started = false;
  while (auto m = input->next()) {
    if (stop && stop()) break;
    if (!have_first) {
      first_utime = m->utime;
      have_first = true;
    }
    const int64_t since_first = m->utime - first_utime;
    if (since_first < secondsToUtime(o.start_s) || m->utime < o.start_utime) {
      ++s.skipped;
      continue;
    }
    if (o.duration_s > 0 && since_first > secondsToUtime(o.start_s + o.duration_s)) break;
    if (!started) {
      play_utime0 = m->utime;
      started = true;
    }
    if (o.speed > 0) {
      const double due_s = utimeToSeconds(m->utime - play_utime0) / o.speed;
      const auto due = wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                   std::chrono::duration<double>(due_s));
      std::this_thread::sleep_until(due);
    }
    if (lcm.publish(m->channel, m->bytes.data(), static_cast<unsigned>(m->bytes.size())) != 0)
      throw std::runtime_error("publish on " + m->channel + " failed (" +
                               std::to_string(m->bytes.size()) + " bytes)");
    if (o.after_publish) o.after_publish();
    status.maybePublishStatus();
    ++s.messages;
    ++s.by_channel[m->channel];
    s.bytes += static_cast<int64_t>(m->bytes.size());
    if (m->is_scan) ++s.scans;
    if (o.progress) progress.update(s.scans, input->progress());
  }
  s.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  status.publishStatus();
  s.damage = input->damage();
  s.rejected = input->rejected();
  if (o.progress) progress.finish(s.scans);
  return s;
}

}  // namespace gcslam::runtime
