#pragma once
/// One MAVLink 2 link of quadpath's apps: a UDP socket (listening, or sending to a peer) or a serial port, with
/// MAVLink's own frame parser (CRC and CRC_EXTRA checked per message, short MAVLink 2 payloads zero-filled)
/// over this object's buffers. The MAVLink C headers are generated at build time by pymavlink's mavgen from
/// its common.xml (cpp/apps/CMakeLists.txt).
#include <netinet/in.h>

#include <cstdint>
#include <string>

#include "common/mavlink.h"

namespace quadpath::apps {

/// A link address as PX4, ArduPilot and MAVProxy users write it.
struct MavlinkUrl {
  enum class Kind : uint8_t {
    UdpIn,   ///< Listen on host:port; answer whoever sent the last good packet (or the peer the app adopts).
    UdpOut,  ///< Send to host:port from an ephemeral port; receive its answers there.
    Serial,  ///< A serial device at a baud rate.
  };
  Kind kind{Kind::UdpIn};
  std::string host;  ///< UdpIn: the address to bind; UdpOut: the peer's address; Serial: the device.
  int port{0};       ///< UDP port.
  int baud{0};       ///< Serial baud rate.

  /// The URL written back ("udp:0.0.0.0:14540", "udpout:127.0.0.1:14580", "serial:/dev/ttyACM0:921600").
  [[nodiscard]] std::string text() const;
};

/// Parses "udp:HOST:PORT" or "udpin:HOST:PORT" (listen), "udpout:HOST:PORT" (send to), "serial:DEVICE:BAUD",
/// and MAVSDK's spellings "udp://HOST:PORT", "udpin://", "udpout://", "serial://DEVICE:BAUD" (an empty
/// listening host is 0.0.0.0). HOST is a numeric IPv4 address or "localhost". Throws UsageError naming the URL.
[[nodiscard]] MavlinkUrl parse_mavlink_url(const std::string& url);

/// Counts of one link.
struct MavlinkLinkCounters {
  int64_t reads{0};          ///< Datagrams (UDP) or reads (serial).
  int64_t bytes{0};          ///< Bytes received.
  int64_t frames{0};         ///< Good frames (CRC and CRC_EXTRA right).
  int64_t bad_frames{0};     ///< Frames with a wrong CRC or of an unknown message: dropped.
  int64_t sent{0};           ///< Frames sent.
  int64_t send_errors{0};    ///< Frames not sent (no peer yet, or the write failed).
};

/// A MAVLink link: opened at construction, reads without blocking, sends whole frames.
class MavlinkLink {
 public:
  /// Opens the socket or the serial port. Throws std::runtime_error naming the URL and the reason.
  explicit MavlinkLink(const MavlinkUrl& url);
  ~MavlinkLink();
  MavlinkLink(const MavlinkLink&) = delete;
  MavlinkLink& operator=(const MavlinkLink&) = delete;

  [[nodiscard]] int fd() const noexcept { return fd_; }
  [[nodiscard]] const MavlinkUrl& url() const noexcept { return url_; }

  /// Reads everything waiting (at most `max_reads` datagrams or reads) and calls on_frame(const
  /// mavlink_message_t&) for each good frame. UDP: a frame never spans datagrams, so the parser restarts at
  /// each one (a truncated frame cannot swallow the next datagram's), and after a bad frame it scans again from
  /// the byte after that frame's start (a truncated frame cannot swallow a whole one behind it). Never blocks,
  /// allocates nothing.
  template <class OnFrame>
  void receive(OnFrame&& on_frame, int max_reads = 64) noexcept {
    const bool datagrams = url_.kind != MavlinkUrl::Kind::Serial;
    for (int i = 0; i < max_reads; ++i) {
      const int n = read_chunk();
      if (n <= 0) return;
      if (datagrams) reset_parser();
      int start = -1;  // where the frame being parsed began (datagrams)
      for (int k = 0; k < n; ++k) {
        const bool idle = rx_status_.parse_state <= MAVLINK_PARSE_STATE_IDLE;
        const uint8_t r = mavlink_frame_char_buffer(&rx_, &rx_status_, buf_[k], &msg_, &status_);
        if (idle && rx_status_.parse_state > MAVLINK_PARSE_STATE_IDLE) start = k;
        if (r == MAVLINK_FRAMING_OK) {
          ++counters_.frames;
          note_good_frame();
          on_frame(static_cast<const mavlink_message_t&>(msg_));
        } else if (r == MAVLINK_FRAMING_BAD_CRC || r == MAVLINK_FRAMING_BAD_SIGNATURE) {
          ++counters_.bad_frames;
          if (datagrams && start >= 0) {
            reset_parser();
            k = start;  // the loop's ++k resumes one byte after the bad frame's start byte
            start = -1;
          }
        }
      }
    }
  }

  /// Sends one frame (to the peer: the UdpOut address; for UdpIn the adopted sender, else the sender of the
  /// last datagram that held a good frame). False when it
  /// could not be sent (no peer yet, or the write failed), counted.
  bool send(const mavlink_message_t& msg) noexcept;
  /// The sender of the datagram being received (call it from on_frame): UDP, its IPv4 address and port packed
  /// as address << 16 | port; serial: 0 (the wire is the sender).
  [[nodiscard]] uint64_t source_address() const noexcept;
  /// UdpIn: from now on send to `address` (a source_address(), e.g. the autopilot's once it is locked on), and
  /// no longer follow other senders. UdpOut and serial: nothing (their peer is given).
  void adopt(uint64_t address) noexcept;
  /// "127.0.0.1:14580" for a source_address() ("serial" for 0 on a serial link).
  [[nodiscard]] std::string address_text(uint64_t address) const;
  /// True when send() has somewhere to go.
  [[nodiscard]] bool has_peer() const noexcept { return have_peer_; }
  [[nodiscard]] const MavlinkLinkCounters& counters() const noexcept { return counters_; }

 private:
  int read_chunk() noexcept;
  void reset_parser() noexcept;
  void note_good_frame() noexcept;

  MavlinkUrl url_;
  int fd_{-1};
  sockaddr_in peer_{};
  sockaddr_in source_{};
  bool have_peer_{false};
  bool peer_adopted_{false};
  bool pending_source_{false};  // the datagram being parsed may name the peer (UdpIn, none adopted)
  uint8_t buf_[2048]{};
  uint8_t out_[MAVLINK_MAX_PACKET_LEN]{};
  mavlink_message_t rx_{};
  mavlink_status_t rx_status_{};
  mavlink_message_t msg_{};
  mavlink_status_t status_{};
  MavlinkLinkCounters counters_{};
};

}  // namespace quadpath::apps
