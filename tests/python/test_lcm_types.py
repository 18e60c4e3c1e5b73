"""The LCM message types: generated at build time, importable after pip install, round trips, fingerprints."""
import lcm
import pytest

from quadpath.onboard import msgs


def test_generated_package_is_importable_both_ways():
    import quadpath_msgs

    assert quadpath_msgs.vehicle_state_t is msgs.vehicle_state_t
    assert {c.__name__ for c in msgs.MESSAGE_TYPES} == {
        "vehicle_state_t", "velocity_command_t", "battery_state_t", "path_t", "controller_status_t"}


def test_fingerprints_are_distinct_and_lead_every_encoding():
    fps = msgs.by_fingerprint()
    assert len(fps) == len(msgs.MESSAGE_TYPES)
    for cls in msgs.MESSAGE_TYPES:
        assert cls().encode()[:8] == cls._get_packed_fingerprint()


def test_state_round_trip_keeps_every_field():
    s = msgs.vehicle_state_t()
    s.utime, s.seq = 1_700_000_000_000_000, 42
    s.position, s.yaw = [1.0, -2.0, 3.5], 0.25
    s.velocity_body, s.yaw_rate = [0.1, 0.2, -0.3], -0.5
    s.attitude, s.source = [0.01, -0.02, 0.25], "vicon"
    d = msgs.decode(s.encode())
    assert isinstance(d, msgs.vehicle_state_t)
    assert (d.utime, d.seq, list(d.position), d.yaw, list(d.velocity_body), d.yaw_rate, list(d.attitude),
            d.source) == (s.utime, 42, [1.0, -2.0, 3.5], 0.25, [0.1, 0.2, -0.3], -0.5, [0.01, -0.02, 0.25], "vicon")


def test_path_round_trip_with_variable_length_arrays():
    p = msgs.path_t()
    p.num_points = 3
    p.x, p.y, p.z, p.yaw = [0.0, 1.0, 2.0], [0.0, 0.5, 0.0], [1.0] * 3, [0.0, 0.1, 0.2]
    p.has_yaw, p.closed, p.name = True, False, "test"
    d = msgs.path_t.decode(p.encode())
    assert list(d.y) == [0.0, 0.5, 0.0] and d.has_yaw and not d.closed and d.name == "test"


def test_decode_unknown_fingerprint_is_none_and_corrupt_body_is_value_error():
    assert msgs.decode(b"\x00" * 40) is None
    good = msgs.velocity_command_t().encode()
    with pytest.raises(ValueError, match="velocity_command_t"):
        msgs.decode(good[:20])


def test_type_source_is_the_lcm_definition():
    src = msgs.type_source(msgs.vehicle_state_t)
    assert "struct vehicle_state_t" in src and "package quadpath_msgs;" in src
    assert msgs.full_name(msgs.vehicle_state_t) == "quadpath_msgs.vehicle_state_t"


def test_in_process_publish_subscribe_over_memq():
    lc = lcm.LCM("memq://")
    got = []
    lc.subscribe("QUADPATH_COMMAND", lambda ch, data: got.append(msgs.velocity_command_t.decode(data)))
    c = msgs.velocity_command_t()
    c.velocity_body, c.status, c.seq = [1.0, 0.0, 0.0, 0.1], 0, 7
    lc.publish("QUADPATH_COMMAND", c.encode())
    lc.handle_timeout(100)
    assert len(got) == 1 and got[0].seq == 7 and list(got[0].velocity_body) == [1.0, 0.0, 0.0, 0.1]


def test_hover_statuses_match_the_lcm_definition():
    src = msgs.type_source(msgs.velocity_command_t)
    for code, name in msgs.STATUS.items():
        assert f"{code} {name.split(' (')[0]}" in src
    assert msgs.HOVER_STATUSES == {2, 3, 4, 5}


def test_status_codes_are_the_lcm_constants_and_every_one_is_named():
    consts = {k: v for k, v in vars(msgs.velocity_command_t).items() if k.startswith("STATUS_")}
    assert set(consts.values()) == set(msgs.STATUS)  # a new STATUS_* constant needs its name in msgs.STATUS
    assert len(consts) == len(set(consts.values()))  # no code used twice
    c = msgs.velocity_command_t
    assert msgs.HOVER_STATUSES == {c.STATUS_INVALID_STATE, c.STATUS_STALE_STATE, c.STATUS_NO_STATE, c.STATUS_STOPPING}
    assert c.STATUS_STALLED not in msgs.HOVER_STATUSES  # reserved for issue 9: the controller's command, flagged
    refusals = {v for k, v in vars(msgs.controller_status_t).items() if k.startswith("PATH_")}
    assert refusals == set(msgs.PATH_REFUSAL)


def test_channel_names_come_from_the_lcm_files():
    from quadpath_msgs import channels

    assert msgs.CHANNELS == {"state": "QUADPATH_STATE", "command": "QUADPATH_COMMAND", "battery": "QUADPATH_BATTERY",
                             "path": "QUADPATH_PATH", "path_request": "QUADPATH_PATH_REQUEST",
                             "status": "QUADPATH_STATUS"}
    assert channels.STATE == msgs.CHANNELS["state"]
    for name, channel in channels.ALL.items():  # each is declared in the .lcm source of its type
        declared = [cls for cls in msgs.MESSAGE_TYPES if f"// @channel {name} = {channel}" in msgs.type_source(cls)]
        assert len(declared) == 1, name
