#include "anemone/logger/udp_source.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "anemone/schema/clock.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::logger {
namespace {

std::string sockaddr_text(const sockaddr_storage& addr, std::uint16_t& port) {
  char host[INET6_ADDRSTRLEN] = {};
  if (addr.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&addr);
    ::inet_ntop(AF_INET6, &a->sin6_addr, host, sizeof host);
    port = ntohs(a->sin6_port);
    return "[" + std::string(host) + "]:" + std::to_string(port);
  }
  const auto* a = reinterpret_cast<const sockaddr_in*>(&addr);
  ::inet_ntop(AF_INET, &a->sin_addr, host, sizeof host);
  port = ntohs(a->sin_port);
  return std::string(host) + ":" + std::to_string(port);
}

speed_t baud_constant(int baud) {
  switch (baud) {
    case 4800:
      return B4800;
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    default:
      throw Error("unsupported baud rate " + std::to_string(baud) +
                  " (expected 4800, 9600, 19200, 38400, 57600 or 115200)");
  }
}

constexpr std::size_t kReadChunk = std::size_t{64} * 1024;

}  // namespace

UdpEndpoint parse_udp_endpoint(std::string_view text) {
  UdpEndpoint e;
  std::string_view port_text = text;
  if (!text.empty() && text[0] == '[') {
    auto close = text.find(']');
    if (close == std::string_view::npos || close + 1 >= text.size() || text[close + 1] != ':') {
      throw Error("bad UDP address '" + std::string(text) + "' (expected [IPv6]:PORT)");
    }
    e.host = std::string(text.substr(1, close - 1));
    port_text = text.substr(close + 2);
  } else if (auto colon = text.rfind(':'); colon != std::string_view::npos) {
    if (colon > 0) e.host = std::string(text.substr(0, colon));
    port_text = text.substr(colon + 1);
  }
  auto port = parse_int(port_text);
  if (!port || *port < 0 || *port > 65535) {
    throw Error("bad UDP address '" + std::string(text) +
                "' (expected HOST:PORT with a port from 0 to 65535, e.g. 127.0.0.1:5600)");
  }
  e.port = static_cast<std::uint16_t>(*port);
  return e;
}

// ---- UDP ----------------------------------------------------------------------------------------

UdpSource::UdpSource(const UdpEndpoint& endpoint, const VehicleConfig& config)
    : decoder_(config), buffer_(kMaxLineBytes) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  hints.ai_flags = AI_NUMERICSERV | AI_PASSIVE;
  addrinfo* found = nullptr;
  const std::string where = endpoint.host + ":" + std::to_string(endpoint.port);
  std::string port = std::to_string(endpoint.port);
  if (int rc = ::getaddrinfo(endpoint.host.c_str(), port.c_str(), &hints, &found); rc != 0) {
    throw Error("cannot resolve UDP address " + where + ": " + ::gai_strerror(rc));
  }
  std::string reason = "no address";
  for (addrinfo* ai = found; ai; ai = ai->ai_next) {
    int fd =
        ::socket(ai->ai_family, ai->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, ai->ai_protocol);
    if (fd < 0) {
      reason = std::strerror(errno);
      continue;
    }
    if (::bind(fd, ai->ai_addr, ai->ai_addrlen) != 0) {
      reason = std::strerror(errno);
      ::close(fd);
      continue;
    }
    fd_ = fd;
    break;
  }
  ::freeaddrinfo(found);
  if (fd_ < 0) throw Error("cannot listen on UDP " + where + ": " + reason);
  // A commit with synchronous=FULL pauses reading for a few milliseconds (an fsync); the queue
  // must hold what arrives meanwhile. The kernel caps this at net.core.rmem_max.
  int bytes = 4 * 1024 * 1024;
  ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes);
  int on = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on);
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  local_ = sockaddr_text(addr, port_);
}

UdpSource::~UdpSource() {
  if (fd_ >= 0) ::close(fd_);
}

ReadStatus UdpSource::read(SampleSink& sink) {
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec))];
  for (int i = 0; i < 256; ++i) {
    iovec iov{buffer_.data(), buffer_.size()};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    // MSG_TRUNC: the return value is the datagram's real length even when it did not fit.
    ssize_t n = ::recvmsg(fd_, &msg, MSG_TRUNC | MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      if (errno == EINTR || errno == ECONNREFUSED) continue;
      throw Error("receiving on UDP " + local_ + ": " + std::strerror(errno));
    }
    std::int64_t recv_ns = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
        timespec ts{};
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        recv_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
      }
    }
    if (recv_ns == 0) recv_ns = unix_now_ns();
    SourceCounters& counters = decoder_.counters();
    ++counters.datagrams;
    if (static_cast<std::size_t>(n) > buffer_.size() || (msg.msg_flags & MSG_TRUNC)) {
      ++counters.oversized;
      decoder_.note_problem("datagram of " + std::to_string(n) + " bytes exceeds the limit of " +
                            std::to_string(kMaxLineBytes));
      continue;
    }
    decoder_.decode_lines(std::string_view(buffer_.data(), static_cast<std::size_t>(n)), recv_ns,
                          sink);
  }
  return ReadStatus::Open;
}

// ---- line protocol over a byte stream -----------------------------------------------------------

LineStreamSource::LineStreamSource(int fd, std::string name, const VehicleConfig& config)
    : fd_(fd), name_(std::move(name)), decoder_(config), buffer_(kReadChunk) {}

ReadStatus LineStreamSource::read(SampleSink& sink) {
  ssize_t n = ::read(fd_, buffer_.data(), buffer_.size());
  if (n < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return ReadStatus::Open;
    throw Error("reading " + name_ + ": " + std::strerror(errno));
  }
  const std::int64_t recv_ns = unix_now_ns();
  auto on_line = [&](std::string_view line) { decoder_.decode_line(line, recv_ns, sink); };
  if (n == 0) {
    splitter_.finish(on_line);
    return ReadStatus::Ended;
  }
  splitter_.feed(std::string_view(buffer_.data(), static_cast<std::size_t>(n)), on_line, [&] {
    ++decoder_.counters().lines;
    ++decoder_.counters().oversized;
    decoder_.note_problem("line exceeds the limit of " + std::to_string(kMaxLineBytes) + " bytes");
  });
  return ReadStatus::Open;
}

// ---- NMEA from a file or device -----------------------------------------------------------------

NmeaSource::NmeaSource(const std::filesystem::path& path, const VehicleConfig& config, int baud)
    : path_(path), decoder_(config), buffer_(kReadChunk) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw Error(path.string() + ": cannot open NMEA input: " + std::strerror(errno));
  struct stat st {};
  ::fstat(fd_, &st);
  device_ = S_ISCHR(st.st_mode);
  if (device_ && ::isatty(fd_)) {
    termios tio{};
    if (::tcgetattr(fd_, &tio) == 0) {
      ::cfmakeraw(&tio);
      speed_t speed = baud_constant(baud);
      ::cfsetispeed(&tio, speed);
      ::cfsetospeed(&tio, speed);
      tio.c_cflag |= CLOCAL | CREAD;
      ::tcsetattr(fd_, TCSANOW, &tio);
    }
  }
}

NmeaSource::~NmeaSource() {
  if (fd_ >= 0) ::close(fd_);
}

ReadStatus NmeaSource::read(SampleSink& sink) {
  ssize_t n = ::read(fd_, buffer_.data(), buffer_.size());
  if (n < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return ReadStatus::Open;
    throw Error(path_.string() + ": reading NMEA input: " + std::strerror(errno));
  }
  const std::int64_t recv_ns = unix_now_ns();
  auto on_line = [&](std::string_view line) { decoder_.decode_line(line, recv_ns, sink); };
  if (n == 0) {
    // A regular file has ended. A serial device returns 0 only when it went away (hang-up).
    splitter_.finish(on_line);
    return ReadStatus::Ended;
  }
  splitter_.feed(std::string_view(buffer_.data(), static_cast<std::size_t>(n)), on_line, [&] {
    ++decoder_.counters().lines;
    ++decoder_.counters().oversized;
  });
  return ReadStatus::Open;
}

}  // namespace anemone::logger
