// Player throughput: a rawlog (or LCM log, or KITTI drive) read, validated, encoded and
// published as fast as possible on memq:// with a subscriber draining it after each message.
// (For udpm:// throughput, run gcslam-player --speed 0 inside a network namespace: it prints
// MB/s; see docs/BENCHMARKS.md.)  Usage: bench_player INPUT
#include <cstdio>

#include "gcslam/runtime/player.hpp"

using namespace gcslam;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s INPUT (rawlog, LCM log or KITTI drive)\n", argv[0]);
    return 2;
  }
  ::lcm::LCM lcm("memq://");
  runtime::PlayerOptions o;
  o.input = argv[1];
  o.speed = 0;
  o.progress = false;
  int64_t delivered = 0;
  struct Counter {
    int64_t* n;
    void on(const ::lcm::ReceiveBuffer*, const std::string&) { ++*n; }
  } counter{&delivered};
  lcm.subscribe(".*", &Counter::on, &counter);
  o.after_publish = [&] {
    while (lcm.handleTimeout(0) > 0) {
    }
  };
  const auto s = runtime::play(lcm, o, gcslam::lcm::loadStackConfig({}));
  std::printf("player, memq://, as fast as possible: %lld messages (%lld scans), %.1f MB in %.2f s"
              " = %.1f MB/s, %.1f scans/s; %lld delivered\n",
              static_cast<long long>(s.messages), static_cast<long long>(s.scans), s.bytes / 1e6,
              s.wall_s, s.bytes / 1e6 / s.wall_s, s.scans / s.wall_s,
              static_cast<long long>(delivered));
  return 0;
}
