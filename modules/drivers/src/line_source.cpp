#include "gcslam/drivers/line_source.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <map>
#include <stdexcept>

namespace gcslam::drivers {
namespace {

constexpr size_t kMaxLine = 4096;

int64_t hostUtime() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch()).count();
}

speed_t baudConstant(long baud) {
  static const std::map<long, speed_t> k = {
      {4800, B4800},     {9600, B9600},     {19200, B19200},   {38400, B38400},   {57600, B57600},
      {115200, B115200}, {230400, B230400}, {460800, B460800}, {921600, B921600}};
  const auto it = k.find(baud);
  if (it == k.end())
    throw std::runtime_error("unsupported baud rate " + std::to_string(baud) +
                             " (4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)");
  return it->second;
}

std::string errnoText() { return std::strerror(errno); }

}  // namespace

LineSource::LineSource(const std::string& spec) : spec_(spec) {
  if (spec == "stdin" || spec == "-") {
    fd_ = STDIN_FILENO;
    own_fd_ = false;
  } else if (spec.rfind("file:", 0) == 0) {
    const std::string path = spec.substr(5);
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw std::runtime_error("cannot open " + path + ": " + errnoText());
  } else if (spec.rfind("serial:", 0) == 0) {
    std::string rest = spec.substr(7), path = rest;
    long baud = 115200;
    if (const size_t q = rest.find('?'); q != std::string::npos) {
      path = rest.substr(0, q);
      const std::string query = rest.substr(q + 1);
      if (query.rfind("baud=", 0) != 0) throw std::runtime_error(spec + ": the only option is ?baud=N");
      char* end = nullptr;
      baud = std::strtol(query.c_str() + 5, &end, 10);
      if (!end || *end) throw std::runtime_error(spec + ": baud is not a number");
    }
    const speed_t speed = baudConstant(baud);
    fd_ = ::open(path.c_str(), O_RDONLY | O_NOCTTY | O_CLOEXEC);
    if (fd_ < 0) throw std::runtime_error("cannot open serial port " + path + ": " + errnoText());
    termios t{};
    if (::tcgetattr(fd_, &t) != 0) {
      const std::string why = errnoText();
      ::close(fd_);
      throw std::runtime_error(path + " is not a serial port: " + why);
    }
    ::cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    ::cfsetispeed(&t, speed);
    ::cfsetospeed(&t, speed);
    t.c_cc[VMIN] = 1;
    t.c_cc[VTIME] = 0;
    if (::tcsetattr(fd_, TCSANOW, &t) != 0) {
      const std::string why = errnoText();
      ::close(fd_);
      throw std::runtime_error("cannot configure serial port " + path + ": " + why);
    }
  } else if (spec.rfind("udp:", 0) == 0) {
    char* end = nullptr;
    const long port = std::strtol(spec.c_str() + 4, &end, 10);
    if (!end || *end || port <= 0 || port > 65535) throw std::runtime_error(spec + ": not a UDP port");
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error("cannot create a UDP socket: " + errnoText());
    const int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      const std::string why = errnoText();
      ::close(fd_);
      throw std::runtime_error("cannot listen on UDP port " + std::to_string(port) + ": " + why);
    }
    datagrams_ = true;
  } else {
    throw std::runtime_error("unknown line source '" + spec +
                             "' (serial:/dev/ttyX?baud=N, udp:PORT, file:PATH, stdin)");
  }
}

LineSource::~LineSource() {
  if (own_fd_ && fd_ >= 0) ::close(fd_);
}

bool LineSource::fill(int timeout_ms) {
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, timeout_ms);
  if (r < 0) {
    if (errno == EINTR) return false;
    throw std::runtime_error(spec_ + ": poll failed: " + errnoText());
  }
  if (r == 0) return false;
  char chunk[65536];
  const ssize_t n = datagrams_ ? ::recv(fd_, chunk, sizeof chunk, 0) : ::read(fd_, chunk, sizeof chunk);
  if (n < 0) {
    if (errno == EINTR || errno == EAGAIN) return false;
    // A pseudo-terminal whose other side closed reads EIO: the end, as for a file.
    if (errno == EIO) {
      finished_ = true;
      return false;
    }
    throw std::runtime_error(spec_ + ": read failed: " + errnoText());
  }
  if (n == 0) {
    if (!datagrams_) finished_ = true;
    return false;
  }
  if (buf_.empty()) pending_arrival_ = hostUtime();
  buf_.append(chunk, static_cast<size_t>(n));
  if (datagrams_ && buf_.back() != '\n') buf_ += '\n';  // a datagram ends its last line
  return true;
}

std::optional<std::string> LineSource::next(int timeout_ms) {
  for (int round = 0; round < 2; ++round) {
    const size_t nl = buf_.find('\n');
    if (nl != std::string::npos || buf_.size() > kMaxLine) {
      size_t take = nl != std::string::npos ? nl : kMaxLine;
      if (take > kMaxLine) {
        ++overlong_;
        take = kMaxLine;
      }
      std::string line = buf_.substr(0, take);
      buf_.erase(0, nl != std::string::npos && nl == take ? take + 1 : take);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      arrival_utime_ = pending_arrival_;
      if (!buf_.empty()) pending_arrival_ = hostUtime();
      return line;
    }
    if (finished_) {
      if (buf_.empty()) return std::nullopt;
      std::string line;
      line.swap(buf_);  // a last line without its newline
      arrival_utime_ = pending_arrival_;
      return line;
    }
    if (!fill(timeout_ms)) return std::nullopt;
  }
  return std::nullopt;
}

}  // namespace gcslam::drivers
