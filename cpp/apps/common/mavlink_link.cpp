#include "common/mavlink_link.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "common/app_util.hpp"

namespace quadpath::apps {
namespace {

speed_t baud_constant(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 500000: return B500000;
    case 576000: return B576000;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 1500000: return B1500000;
    case 2000000: return B2000000;
    case 3000000: return B3000000;
    default: return B0;
  }
}

std::runtime_error os_error(const MavlinkUrl& url, const char* what) {
  return std::runtime_error("MAVLink link " + url.text() + ": " + what + ": " + std::strerror(errno));
}

sockaddr_in address(const std::string& host, int port, const std::string& url) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  const std::string h = host == "localhost" ? "127.0.0.1" : host;
  if (inet_pton(AF_INET, h.c_str(), &a.sin_addr) != 1) {
    throw UsageError("MAVLink URL '" + url + "': '" + host + "' is not an IPv4 address");
  }
  return a;
}

}  // namespace

std::string MavlinkUrl::text() const {
  switch (kind) {
    case Kind::UdpIn: return "udp:" + host + ":" + std::to_string(port);
    case Kind::UdpOut: return "udpout:" + host + ":" + std::to_string(port);
    case Kind::Serial: return "serial:" + host + ":" + std::to_string(baud);
  }
  return "?";
}

MavlinkUrl parse_mavlink_url(const std::string& url) {
  const auto bad = [&url](const std::string& why) {
    return UsageError("MAVLink URL '" + url + "': " + why +
                      " (expected udp:HOST:PORT, udpout:HOST:PORT or serial:DEVICE:BAUD)");
  };
  const auto colon = url.find(':');
  if (colon == std::string::npos) throw bad("no scheme");
  const std::string scheme = url.substr(0, colon);
  std::string rest = url.substr(colon + 1);
  if (rest.rfind("//", 0) == 0) rest = rest.substr(2);  // MAVSDK's udp://HOST:PORT
  const auto last = rest.rfind(':');
  if (last == std::string::npos) throw bad("no port or baud rate");
  const std::string where = rest.substr(0, last);
  const std::string number = rest.substr(last + 1);
  long value = 0;
  try {
    value = parse_int(number, "MAVLink URL");
  } catch (const UsageError&) {
    throw bad("'" + number + "' is not a number");
  }
  MavlinkUrl u;
  if (scheme == "udp" || scheme == "udpin" || scheme == "udpout") {
    if (value < 1 || value > 65535) throw bad("port " + number + " out of [1, 65535]");
    u.kind = scheme == "udpout" ? MavlinkUrl::Kind::UdpOut : MavlinkUrl::Kind::UdpIn;
    u.host = where.empty() && u.kind == MavlinkUrl::Kind::UdpIn ? "0.0.0.0" : where;
    if (u.host.empty()) throw bad("no host to send to");
    u.port = static_cast<int>(value);
    (void)address(u.host, u.port, url);  // checked now, not when opening
  } else if (scheme == "serial") {
    if (where.empty()) throw bad("no device");
    if (value > 0x7fffffff || baud_constant(static_cast<int>(value)) == B0) throw bad("unsupported baud rate " + number);
    u.kind = MavlinkUrl::Kind::Serial;
    u.host = where;
    u.baud = static_cast<int>(value);
  } else {
    throw bad("unknown scheme '" + scheme + "'");
  }
  return u;
}

MavlinkLink::MavlinkLink(const MavlinkUrl& url) : url_(url) {
  if (url.kind == MavlinkUrl::Kind::Serial) {
    fd_ = open(url.host.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) throw os_error(url, "cannot open the serial port");
    termios t{};
    if (tcgetattr(fd_, &t) != 0) {
      close(fd_);
      throw os_error(url, "not a serial port");
    }
    cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    t.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS);
    cfsetispeed(&t, baud_constant(url.baud));
    cfsetospeed(&t, baud_constant(url.baud));
    if (tcsetattr(fd_, TCSANOW, &t) != 0) {
      close(fd_);
      throw os_error(url, "cannot set the baud rate");
    }
    have_peer_ = true;
    return;
  }
  fd_ = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw os_error(url, "socket");
  const sockaddr_in a = address(url.host, url.port, url.text());
  if (url.kind == MavlinkUrl::Kind::UdpIn) {
    const int yes = 1;
    setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
    if (bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) != 0) {
      close(fd_);
      throw os_error(url, "cannot listen");
    }
  } else {
    peer_ = a;
    have_peer_ = true;
  }
}

MavlinkLink::~MavlinkLink() {
  if (fd_ >= 0) close(fd_);
}

void MavlinkLink::reset_parser() noexcept {
  rx_status_.parse_state = MAVLINK_PARSE_STATE_IDLE;
  rx_status_.msg_received = MAVLINK_FRAMING_INCOMPLETE;
  rx_status_.packet_idx = 0;
}

int MavlinkLink::read_chunk() noexcept {
  ssize_t n = 0;
  if (url_.kind == MavlinkUrl::Kind::Serial) {
    n = read(fd_, buf_, sizeof(buf_));
  } else {
    socklen_t len = sizeof(source_);
    n = recvfrom(fd_, buf_, sizeof(buf_), 0, reinterpret_cast<sockaddr*>(&source_), &len);
    if (n >= 0 && url_.kind == MavlinkUrl::Kind::UdpIn && !peer_adopted_) {
      // Until a peer is adopted, answer whoever sent a datagram holding a good frame (checked in receive()).
      pending_source_ = true;
    }
  }
  if (n <= 0) return 0;
  ++counters_.reads;
  counters_.bytes += n;
  return static_cast<int>(n);
}

uint64_t MavlinkLink::source_address() const noexcept {
  if (url_.kind == MavlinkUrl::Kind::Serial) return 0;
  return (static_cast<uint64_t>(ntohl(source_.sin_addr.s_addr)) << 16) | ntohs(source_.sin_port);
}

void MavlinkLink::adopt(uint64_t address) noexcept {
  if (url_.kind != MavlinkUrl::Kind::UdpIn) return;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(static_cast<uint32_t>(address >> 16));
  a.sin_port = htons(static_cast<uint16_t>(address & 0xFFFFu));
  peer_ = a;
  have_peer_ = true;
  peer_adopted_ = true;
}

std::string MavlinkLink::address_text(uint64_t address) const {
  if (url_.kind == MavlinkUrl::Kind::Serial) return "serial";
  const auto ip = static_cast<uint32_t>(address >> 16);
  return std::to_string(ip >> 24) + "." + std::to_string((ip >> 16) & 0xFF) + "." + std::to_string((ip >> 8) & 0xFF) +
         "." + std::to_string(ip & 0xFF) + ":" + std::to_string(address & 0xFFFF);
}

void MavlinkLink::note_good_frame() noexcept {
  if (pending_source_ && !peer_adopted_) {
    peer_ = source_;
    have_peer_ = true;
  }
  pending_source_ = false;
}

bool MavlinkLink::send(const mavlink_message_t& msg) noexcept {
  if (!have_peer_) {
    ++counters_.send_errors;
    return false;
  }
  const uint16_t len = mavlink_msg_to_send_buffer(out_, &msg);
  ssize_t n = 0;
  if (url_.kind == MavlinkUrl::Kind::Serial) {
    n = write(fd_, out_, len);
  } else {
    n = sendto(fd_, out_, len, 0, reinterpret_cast<const sockaddr*>(&peer_), sizeof(peer_));
  }
  if (n != static_cast<ssize_t>(len)) {
    ++counters_.send_errors;
    return false;
  }
  ++counters_.sent;
  return true;
}

}  // namespace quadpath::apps
