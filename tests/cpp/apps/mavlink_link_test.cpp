// Tests of the MAVLink link (cpp/apps/mavlink_link.hpp): URLs as PX4 / ArduPilot / MAVSDK users write them, and
// frames over a real UDP socket pair on loopback, garbage and truncated datagrams included.
#include "common/mavlink_link.hpp"

#include <gtest/gtest.h>
#include <poll.h>

#include <string>
#include <vector>

#include "common/app_util.hpp"

using quadpath::apps::MavlinkLink;
using quadpath::apps::MavlinkUrl;
using quadpath::apps::parse_mavlink_url;
using quadpath::apps::UsageError;

TEST(MavlinkUrl, TheUsualSpellings) {
  const MavlinkUrl a = parse_mavlink_url("udp:0.0.0.0:14540");
  EXPECT_EQ(a.kind, MavlinkUrl::Kind::UdpIn);
  EXPECT_EQ(a.host, "0.0.0.0");
  EXPECT_EQ(a.port, 14540);
  EXPECT_EQ(parse_mavlink_url("udpin:127.0.0.1:14550").kind, MavlinkUrl::Kind::UdpIn);
  const MavlinkUrl o = parse_mavlink_url("udpout:127.0.0.1:14580");
  EXPECT_EQ(o.kind, MavlinkUrl::Kind::UdpOut);
  EXPECT_EQ(o.text(), "udpout:127.0.0.1:14580");
  const MavlinkUrl s = parse_mavlink_url("serial:/dev/ttyACM0:921600");
  EXPECT_EQ(s.kind, MavlinkUrl::Kind::Serial);
  EXPECT_EQ(s.host, "/dev/ttyACM0");
  EXPECT_EQ(s.baud, 921600);
  // MAVSDK's spellings
  EXPECT_EQ(parse_mavlink_url("udp://:14540").host, "0.0.0.0");
  EXPECT_EQ(parse_mavlink_url("udpin://0.0.0.0:14540").port, 14540);
  EXPECT_EQ(parse_mavlink_url("serial:///dev/ttyUSB0:57600").host, "/dev/ttyUSB0");
  EXPECT_EQ(parse_mavlink_url("udpout:localhost:14550").host, "localhost");
}

TEST(MavlinkUrl, BadOnesNameTheProblem) {
  for (const std::string bad : {"tcp:1.2.3.4:5760", "udp:0.0.0.0", "udp:0.0.0.0:0", "udp:0.0.0.0:70000",
                                "udp:0.0.0.0:port", "udpout::14540", "udp:my.host:14540", "serial:/dev/ttyACM0:12345",
                                "serial::921600", "14540", ""}) {
    try {
      (void)parse_mavlink_url(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const UsageError& e) {
      EXPECT_NE(std::string(e.what()).find("MAVLink URL '" + bad + "'"), std::string::npos) << e.what();
    }
  }
}

namespace {

mavlink_message_t heartbeat(uint8_t sysid) {
  mavlink_message_t m;
  mavlink_msg_heartbeat_pack(sysid, 1, &m, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                             6u << 16, MAV_STATE_ACTIVE);
  return m;
}

/// Waits up to 1 s for `link` to be readable, then receives; returns the system ids of the frames.
std::vector<int> receive(MavlinkLink& link) {
  pollfd p{link.fd(), POLLIN, 0};
  (void)poll(&p, 1, 1000);
  std::vector<int> ids;
  link.receive([&ids](const mavlink_message_t& m) { ids.push_back(m.sysid); });
  return ids;
}

constexpr int kPort = 47651;  // loopback only

}  // namespace

TEST(MavlinkLink, FramesBothWaysOverUdpAndTheListenerAnswersItsSender) {
  MavlinkLink server(parse_mavlink_url("udp:127.0.0.1:" + std::to_string(kPort)));
  MavlinkLink client(parse_mavlink_url("udpout:127.0.0.1:" + std::to_string(kPort)));
  EXPECT_FALSE(server.has_peer());  // nobody to answer yet
  mavlink_message_t m = heartbeat(3);
  EXPECT_FALSE(server.send(m));
  EXPECT_EQ(server.counters().send_errors, 1);
  ASSERT_TRUE(client.send(heartbeat(3)));
  EXPECT_EQ(receive(server), std::vector<int>{3});
  ASSERT_TRUE(server.has_peer());
  ASSERT_TRUE(server.send(heartbeat(9)));
  EXPECT_EQ(receive(client), std::vector<int>{9});
  EXPECT_EQ(server.counters().frames, 1);
  EXPECT_EQ(client.counters().sent, 1);
}

TEST(MavlinkLink, GarbageAndTruncatedDatagramsAreDroppedAndTheNextFrameIsWhole) {
  MavlinkLink server(parse_mavlink_url("udp:127.0.0.1:" + std::to_string(kPort + 1)));
  const int out = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(kPort + 1);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  uint8_t frame[MAVLINK_MAX_PACKET_LEN];
  const mavlink_message_t hb = heartbeat(5);
  const uint16_t len = mavlink_msg_to_send_buffer(frame, &hb);
  auto send = [&](const uint8_t* data, std::size_t n) {
    (void)sendto(out, data, n, 0, reinterpret_cast<const sockaddr*>(&to), sizeof(to));
  };
  send(frame, len - 3);  // truncated: its parser state must not swallow the next datagram
  send(frame, len);
  std::vector<uint8_t> corrupt(frame, frame + len);
  corrupt[12] ^= 0x40;  // CRC fails
  send(corrupt.data(), corrupt.size());
  const uint8_t junk[] = {0xFD, 0xFD, 0xFD, 0x09, 0x00, 0x00, 0x00, 0xFF, 0xFF, 0xFF};
  send(junk, sizeof(junk));
  std::vector<uint8_t> two(frame, frame + len / 2);  // half a frame, then a whole one, in one datagram
  two.insert(two.end(), frame, frame + len);
  send(two.data(), two.size());
  std::vector<int> ids;
  for (int i = 0; i < 5 && ids.size() < 2; ++i) {
    const auto got = receive(server);
    ids.insert(ids.end(), got.begin(), got.end());
  }
  EXPECT_EQ(ids, (std::vector<int>{5, 5}));
  EXPECT_GE(server.counters().bad_frames, 1);
  close(out);
}
