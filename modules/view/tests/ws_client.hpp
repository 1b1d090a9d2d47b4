#pragma once
// Test clients of the viewer: a WebSocket page (civetweb's client) that keeps what it receives,
// a raw socket page that shakes hands and then never reads, and plain HTTP GETs.
#include <arpa/inet.h>
#include <civetweb.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "gcslam/view/protocol.hpp"

namespace viewtest {

class WsPage {
 public:
  explicit WsPage(int port) {
    char err[256] = "";
    conn_ = mg_connect_websocket_client("127.0.0.1", port, 0, err, sizeof(err), "/ws", nullptr, &WsPage::onData,
                                        &WsPage::onClose, this);
    if (!conn_) throw std::runtime_error(std::string("websocket connect: ") + err);
  }
  ~WsPage() {
    if (conn_) mg_close_connection(conn_);
  }
  /// Waits until `done(frames)` holds or the timeout passes; returns whether it held.
  bool waitFor(const std::function<bool(const std::vector<gcslam::view::Frame>&)>& done, double timeout_s) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return done(frames_); });
  }
  std::vector<gcslam::view::Frame> frames() {
    std::lock_guard<std::mutex> lock(mutex_);
    return frames_;
  }
  void sendText(const std::string& s) { mg_websocket_client_write(conn_, MG_WEBSOCKET_OPCODE_TEXT, s.data(), s.size()); }
  bool closed() {
    std::lock_guard<std::mutex> lock(mutex_);
    return closed_;
  }

 private:
  static int onData(mg_connection*, int bits, char* data, size_t len, void* self) {
    auto* p = static_cast<WsPage*>(self);
    const int opcode = bits & 0xf;
    if (opcode == MG_WEBSOCKET_OPCODE_TEXT || opcode == MG_WEBSOCKET_OPCODE_BINARY) {
      std::lock_guard<std::mutex> lock(p->mutex_);
      p->frames_.push_back(gcslam::view::Frame{std::string(data, len), opcode == MG_WEBSOCKET_OPCODE_TEXT});
      p->cv_.notify_all();
    }
    return 1;
  }
  static void onClose(const mg_connection*, void* self) {
    auto* p = static_cast<WsPage*>(self);
    std::lock_guard<std::mutex> lock(p->mutex_);
    p->closed_ = true;
    p->cv_.notify_all();
  }
  mg_connection* conn_ = nullptr;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<gcslam::view::Frame> frames_;
  bool closed_ = false;
};

/// A page that opens the WebSocket and then takes nothing: its socket's buffers fill up.
class StalledPage {
 public:
  explicit StalledPage(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    const int small = 4096;
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &small, sizeof(small));
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) throw std::runtime_error("stalled page: connect");
    const std::string hello =
        "GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
    if (::send(fd_, hello.data(), hello.size(), 0) != ssize_t(hello.size())) throw std::runtime_error("stalled page: send");
    char buf[512];
    const ssize_t n = ::recv(fd_, buf, sizeof(buf) - 1, 0);  // the 101 answer, then nothing more is read
    answer_ = n > 0 ? std::string(buf, size_t(n)) : "";
  }
  ~StalledPage() { ::close(fd_); }
  const std::string& answer() const { return answer_; }

 private:
  int fd_ = -1;
  std::string answer_;
};

struct HttpReply {
  int status = 0;
  std::string body;
};

inline HttpReply http(int port, const std::string& method, const std::string& path) {
  char err[256] = "";
  mg_connection* c = mg_download("127.0.0.1", port, 0, err, sizeof(err), "%s %s HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n",
                                 method.c_str(), path.c_str());
  if (!c) throw std::runtime_error(std::string("http: ") + err);
  HttpReply r;
  r.status = mg_get_response_info(c)->status_code;
  char buf[65536];
  for (int n; (n = mg_read(c, buf, sizeof(buf))) > 0;) r.body.append(buf, size_t(n));
  mg_close_connection(c);
  return r;
}

}  // namespace viewtest
