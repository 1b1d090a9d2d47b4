#include "gcslam/view/server.hpp"

#include <civetweb.h>

#include <chrono>
#include <cstring>
#include <stdexcept>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"
#include "web_assets.hpp"

namespace gcslam::view {
namespace {

using Clock = std::chrono::steady_clock;

const char* mimeOf(const std::string& path) {
  auto ends = [&](const char* s) {
    const size_t n = std::strlen(s);
    return path.size() >= n && path.compare(path.size() - n, n, s) == 0;
  };
  if (ends(".html")) return "text/html; charset=utf-8";
  if (ends(".js")) return "text/javascript; charset=utf-8";
  if (ends(".css")) return "text/css; charset=utf-8";
  return "application/octet-stream";
}

void respond(mg_connection* conn, int code, const char* reason, const char* mime, const std::string& body) {
  mg_printf(conn,
            "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\nCache-Control: no-store\r\n"
            "X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
            code, reason, mime, body.size());
  mg_write(conn, body.data(), body.size());
}

bool isLoopback(const std::string& address) { return address.rfind("127.", 0) == 0 || address == "localhost"; }

/// The page's timing report: key=value pairs of numbers from the query string.
nlohmann::json parseReport(const char* query) {
  nlohmann::json j = nlohmann::json::object();
  std::string q = query ? query : "";
  size_t pos = 0;
  while (pos < q.size()) {
    size_t amp = q.find('&', pos);
    if (amp == std::string::npos) amp = q.size();
    const std::string kv = q.substr(pos, amp - pos);
    const size_t eq = kv.find('=');
    if (eq != std::string::npos) {
      char* end = nullptr;
      const std::string value = kv.substr(eq + 1);
      const double v = std::strtod(value.c_str(), &end);
      if (end && *end == '\0' && !value.empty()) j[kv.substr(0, eq)] = v;
    }
    pos = amp + 1;
  }
  return j;
}

}  // namespace

struct Server::Page {
  mg_connection* conn = nullptr;
  std::atomic<bool> closed{false};
  std::thread sender;
  ClientSync sync;
};

Server::Server(Scene& scene, ServerParams p) : scene_(scene), p_(std::move(p)) {
  for (const auto& [name, content] : webAssets()) files_["/" + name] = content;
  files_["/"] = files_.at("/index.html");
  for (const auto& [url, file] : {std::pair<const char*, const char*>{"/three/three.min.js", "three.min.js"},
                                  {"/three/OrbitControls.js", "examples/js/controls/OrbitControls.js"}}) {
    const auto path = p_.three_dir / file;
    if (!std::filesystem::exists(path))
      throw std::runtime_error("three.js is missing: " + path.string() + " (install libjs-three: scripts/setup)");
    files_[url] = readFile(path);
  }
  if (p_.port < 0 || p_.port > 65535) throw std::runtime_error("--port " + std::to_string(p_.port) + ": not in [0, 65535]");
  mg_init_library(0);
  const std::string ports = p_.bind + ":" + std::to_string(p_.port);
  const std::string threads = std::to_string(p_.max_pages + 4);  // civetweb holds a thread per WebSocket
  const std::string timeout_ms = std::to_string(static_cast<int>(p_.write_timeout_s * 1000));
  // Loopback only, by address too, unless the user opened it (--bind).
  const std::string acl = isLoopback(p_.bind) ? "-0.0.0.0/0,+127.0.0.0/8" : "";
  std::vector<const char*> options = {"listening_ports", ports.c_str(), "num_threads", threads.c_str(),
                                      "request_timeout_ms", timeout_ms.c_str(), "enable_websocket_ping_pong", "yes",
                                      "websocket_timeout_ms", "30000"};
  if (!acl.empty()) {
    options.push_back("access_control_list");
    options.push_back(acl.c_str());
  }
  options.push_back(nullptr);
  mg_callbacks callbacks{};
  callbacks.log_message = [](const mg_connection*, const char* message) {
    GCSLAM_DEBUG("view", "civetweb: " << message);
    return 1;
  };
  char error[256] = "";
  mg_init_data init{};
  init.callbacks = &callbacks;
  init.user_data = this;
  init.configuration_options = options.data();
  mg_error_data err{};
  err.text = error;
  err.text_buffer_size = sizeof(error);
  ctx_ = mg_start2(&init, &err);
  if (!ctx_)
    throw std::runtime_error("cannot serve on " + ports + ": " + (error[0] ? std::string(error) : "civetweb failed to start"));
  mg_server_port sp[4];
  const int n = mg_get_server_ports(ctx_, 4, sp);
  port_ = n > 0 ? sp[0].port : p_.port;
  mg_set_request_handler(ctx_, "/", &Server::onRequest, this);
  mg_set_websocket_handler(ctx_, "/ws", &Server::onWsConnect, &Server::onWsReady, &Server::onWsData,
                           &Server::onWsClose, this);
}

Server::~Server() { stop(); }

void Server::stop() {
  if (!ctx_) return;
  mg_stop(ctx_);  // closes every connection: the close handler joins each page's sender
  ctx_ = nullptr;
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& [conn, page] : pages_) {
    page->closed = true;
    if (page->sender.joinable()) page->sender.join();
  }
  pages_.clear();
}

std::string Server::url() const {
  const std::string host = p_.bind == "0.0.0.0" ? "127.0.0.1" : p_.bind;
  return "http://" + host + ":" + std::to_string(port_) + "/";
}

ServerStats Server::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  ServerStats s = stats_;
  s.pages = pages_.size();
  return s;
}

std::optional<nlohmann::json> Server::waitForReport(int after, double timeout_s) {
  std::unique_lock<std::mutex> lock(mutex_);
  report_cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return reports_ > after; });
  if (reports_ <= after) return std::nullopt;
  nlohmann::json j = report_;
  j["report"] = reports_;
  return j;
}

int Server::onRequest(mg_connection* conn, void* self) { return static_cast<Server*>(self)->request(conn); }

int Server::request(mg_connection* conn) {
  const mg_request_info* ri = mg_get_request_info(conn);
  const std::string method = ri->request_method ? ri->request_method : "";
  const std::string path = ri->local_uri ? ri->local_uri : "/";
  if (method != "GET") {
    respond(conn, 405, "Method Not Allowed", "text/plain", "the viewer is read-only: GET only\n");
    return 405;
  }
  if (path == "/snapshot") {
    respond(conn, 200, "OK", "application/octet-stream", packSnapshot(scene_.snapshot()));
    return 200;
  }
  if (path == "/timing") {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      report_ = parseReport(ri->query_string);
      ++reports_;
    }
    report_cv_.notify_all();
    respond(conn, 204, "No Content", "text/plain", "");
    return 204;
  }
  const auto it = files_.find(path);
  if (it == files_.end()) {
    respond(conn, 404, "Not Found", "text/plain", "no such page: " + path + "\n");
    return 404;
  }
  respond(conn, 200, "OK", mimeOf(path == "/" ? "/index.html" : path), it->second);
  return 200;
}

int Server::onWsConnect(const mg_connection*, void* self) {
  auto* s = static_cast<Server*>(self);
  std::lock_guard<std::mutex> lock(s->mutex_);
  if (s->pages_.size() >= s->p_.max_pages) {
    ++s->stats_.pages_refused;
    return 1;  // refused
  }
  return 0;
}

void Server::onWsReady(mg_connection* conn, void* self) {
  auto* s = static_cast<Server*>(self);
  auto page = std::make_shared<Page>();
  page->conn = conn;
  std::lock_guard<std::mutex> lock(s->mutex_);
  ++s->stats_.pages_served;
  s->pages_[conn] = page;
  page->sender = std::thread([s, page] { s->sendLoop(*page); });
}

int Server::onWsData(mg_connection*, int bits, char*, size_t, void* self) {
  const int opcode = bits & 0xf;
  if (opcode == MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE) return 0;
  if (opcode == MG_WEBSOCKET_OPCODE_TEXT || opcode == MG_WEBSOCKET_OPCODE_BINARY) {
    auto* s = static_cast<Server*>(self);
    std::lock_guard<std::mutex> lock(s->mutex_);
    ++s->stats_.page_messages_ignored;  // read-only: a page has nothing to say to the stack
  }
  return 1;
}

void Server::onWsClose(const mg_connection* conn, void* self) {
  auto* s = static_cast<Server*>(self);
  std::shared_ptr<Page> page;
  {
    std::lock_guard<std::mutex> lock(s->mutex_);
    const auto it = s->pages_.find(conn);
    if (it == s->pages_.end()) return;
    page = it->second;
    s->pages_.erase(it);
  }
  page->closed = true;
  if (page->sender.joinable()) page->sender.join();  // the connection is freed after this returns
}

void Server::sendLoop(Page& page) {
  auto last = Clock::now() - std::chrono::hours(1);
  const auto interval = std::chrono::duration<double>(p_.min_interval_s);
  while (!page.closed) {
    const uint64_t seen = scene_.version();
    const uint64_t skipped_before = page.sync.scans_skipped;
    std::vector<Frame> frames = scene_.collect(page.sync, p_.round_bytes);
    if (frames.empty()) {
      scene_.waitForChange(seen, std::chrono::milliseconds(100));
      continue;
    }
    uint64_t bytes = 0;
    for (const auto& f : frames) {
      const int opcode = f.text ? MG_WEBSOCKET_OPCODE_TEXT : MG_WEBSOCKET_OPCODE_BINARY;
      if (page.closed || mg_websocket_write(page.conn, opcode, f.bytes.data(), f.bytes.size()) <= 0) {
        page.closed = true;
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.pages_dropped;
        break;
      }
      bytes += f.bytes.size();
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.frames_sent += frames.size();
      stats_.bytes_sent += bytes;
      stats_.scans_skipped += page.sync.scans_skipped - skipped_before;
    }
    const auto next = last + interval;
    last = Clock::now();
    if (next > last) std::this_thread::sleep_for(next - last);
  }
}

}  // namespace gcslam::view
