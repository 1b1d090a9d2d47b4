#pragma once
// The viewer's web server (civetweb): the page and its scripts (three.js from Debian's
// libjs-three), GET /snapshot (everything so far, for a screenshot), and the WebSocket /ws that
// keeps each page up to date. Read-only: nothing a page sends reaches the stack (its messages
// are counted and ignored). Bound to 127.0.0.1 unless told otherwise, and then also refusing
// other hosts by address. Every page has its own sender thread: a slow or vanished browser
// only delays itself, and the scene gives it the newest state instead of a backlog.
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "gcslam/view/scene.hpp"

struct mg_context;
struct mg_connection;

namespace gcslam::view {

struct ServerParams {
  std::string bind = "127.0.0.1";  ///< IPv4 address to listen on; 0.0.0.0 opens it to the network
  int port = 8765;                 ///< 0: any free port (port() tells)
  size_t max_pages = 8;            ///< WebSocket connections at once; more are refused
  size_t round_bytes = size_t(4) << 20;  ///< a page's sender sends about this much between checks
  double min_interval_s = 0.05;    ///< [s] between two rounds to one page (live: at most 20 updates/s)
  double write_timeout_s = 5.0;    ///< [s] a page that takes no data this long is dropped
  std::filesystem::path three_dir = "/usr/share/javascript/three";  ///< Debian's libjs-three
};

struct ServerStats {
  size_t pages = 0;                 ///< connected now
  uint64_t pages_served = 0;        ///< WebSocket connections accepted so far
  uint64_t pages_refused = 0;       ///< over max_pages
  uint64_t frames_sent = 0, bytes_sent = 0;
  uint64_t scans_skipped = 0;       ///< scans a slow page did not get (it got a newer one)
  uint64_t page_messages_ignored = 0;
  uint64_t pages_dropped = 0;       ///< a write failed or timed out
};

class Server {
 public:
  /// Starts listening; throws std::runtime_error with the reason (address in use, ...).
  Server(Scene& scene, ServerParams p);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  int port() const { return port_; }
  /// http://ADDRESS:PORT/ (127.0.0.1 when bound to every address).
  std::string url() const;
  ServerStats stats() const;
  /// The newest timing report a page sent (GET /timing?..., the benchmark's page), waiting up to
  /// `timeout_s` for one newer than `after`.
  std::optional<nlohmann::json> waitForReport(int after, double timeout_s);
  /// Stops serving: every page is closed and its sender joined.
  void stop();

 private:
  struct Page;
  static int onRequest(mg_connection* conn, void* self);
  static int onWsConnect(const mg_connection* conn, void* self);
  static void onWsReady(mg_connection* conn, void* self);
  static int onWsData(mg_connection* conn, int bits, char* data, size_t len, void* self);
  static void onWsClose(const mg_connection* conn, void* self);
  int request(mg_connection* conn);
  void sendLoop(Page& page);

  Scene& scene_;
  ServerParams p_;
  std::map<std::string, std::string> files_;  ///< path -> content
  mg_context* ctx_ = nullptr;
  int port_ = 0;
  mutable std::mutex mutex_;
  std::map<const mg_connection*, std::shared_ptr<Page>> pages_;
  ServerStats stats_;
  std::condition_variable report_cv_;
  nlohmann::json report_;
  int reports_ = 0;
};

}  // namespace gcslam::view
