// gcslam-planner-client: listens to GCSLAM_OCTOMAP and answers occupancy questions, the way a
// planner downstream of GC-SLAM would.
//   gcslam-planner-client [--lcm-url URL] [--channel C] [--query x,y,z]... [--path x,y,z:x,y,z]...
//                         [--once] [--timeout S]
// Each map received replaces the previous one; with queries, they are answered on every map.
#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <cstdio>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "planner_client.hpp"

using namespace gcslam;

namespace {

Eigen::Vector3d parsePoint(const std::string& s) {
  const auto v = gcslam::lcm::splitList(s);
  if (v.size() != 3) throw std::invalid_argument("'" + s + "' is not x,y,z");
  return {config::parseDouble(v[0], s), config::parseDouble(v[1], s), config::parseDouble(v[2], s)};
}

/// Answers the questions on every map received.
struct Client {
  std::vector<Eigen::Vector3d> points;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> segments;
  int maps = 0;

  void handle(const ::lcm::ReceiveBuffer* rb, const std::string& channel) {
    try {
      const planner::MapView map = planner::MapView::fromLcm(rb->data, rb->data_size);
      ++maps;
      std::printf("map at %lld on %s: %.2f m, %zu leaves\n", static_cast<long long>(map.utime()), channel.c_str(),
                  map.resolution(), map.leaves());
      for (const auto& p : points)
        std::printf("  point %.2f,%.2f,%.2f: %s\n", p.x(), p.y(), p.z(), planner::name(map.at(p)));
      for (const auto& [a, b] : segments) {
        const auto r = map.path(a, b);
        std::printf("  path %.2f,%.2f,%.2f -> %.2f,%.2f,%.2f: ", a.x(), a.y(), a.z(), b.x(), b.y(), b.z());
        if (r.free) std::printf("free\n");
        else
          std::printf("not free (%s voxel at %.2f,%.2f,%.2f)\n", planner::name(r.blocked_by), r.where.x(), r.where.y(),
                      r.where.z());
      }
      std::fflush(stdout);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "gcslam-planner-client: %s\n", e.what());
    }
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"answers free/occupied/unknown questions on GC-SLAM's OctoMap (GCSLAM_OCTOMAP)"};
  std::string url, channel = "GCSLAM_OCTOMAP";
  std::vector<std::string> queries, paths;
  bool once = false;
  double timeout = 0;
  app.add_option("--lcm-url", url, "LCM URL (default: LCM_DEFAULT_URL or LCM's own default)");
  app.add_option("--channel", channel, "the map channel")->capture_default_str();
  app.add_option("--query", queries, "a point x,y,z in the map frame (repeatable)");
  app.add_option("--path", paths, "a straight path x,y,z:x,y,z (repeatable)");
  app.add_flag("--once", once, "exit after the first map");
  app.add_option("--timeout", timeout, "[s] give up when no map came in this long (0: wait forever)");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    Client client;
    for (const auto& q : queries) client.points.push_back(parsePoint(q));
    for (const auto& p : paths) {
      const auto colon = p.find(':');
      if (colon == std::string::npos) throw std::invalid_argument("--path '" + p + "' is not x,y,z:x,y,z");
      client.segments.emplace_back(parsePoint(p.substr(0, colon)), parsePoint(p.substr(colon + 1)));
    }
    ::lcm::LCM lcm(url);
    if (!lcm.good()) throw std::runtime_error("cannot open LCM" + (url.empty() ? std::string() : " at " + url));
    lcm.subscribe(channel, &Client::handle, &client);
    auto last = std::chrono::steady_clock::now();
    while (!(once && client.maps > 0)) {
      const int before = client.maps;
      lcm.handleTimeout(200);
      if (client.maps > before) last = std::chrono::steady_clock::now();
      if (timeout > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - last).count() > timeout) {
        std::fprintf(stderr, "gcslam-planner-client: no map on %s for %.0f s\n", channel.c_str(), timeout);
        return gcslam::cli::kExitFailure;
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam-planner-client: %s\n", e.what());
    return 1;
  }
  return 0;
}
