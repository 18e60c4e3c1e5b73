"""The vectorised decoders give the same samples as the generic per-message decoders."""
import numpy as np
import pytest
from _analyze_helpers import NAVDATA_MSG, kinematic_flight
from quadpath.analysis import extract, open_log
from quadpath.analysis.fastdecode import parse_lcm_struct
from quadpath.io.writers import WRITE_FORMATS, write_log

kTolYaw = 1e-12  # numpy's and math's atan2 differ in the last bit


@pytest.mark.parametrize("fmt", [f for f in WRITE_FORMATS if f != "mcap-json"])
def test_fast_and_generic_paths_agree(tmp_path, fmt):
    if fmt == "navdata-ros1" and not NAVDATA_MSG.is_file():
        pytest.skip("Navdata definition absent")
    path, rec = kinematic_flight("ellipse", 1.5)
    f = write_log(rec, tmp_path / f"x.{fmt}", fmt,
                  navdata_msgdef=NAVDATA_MSG.read_text() if NAVDATA_MSG.is_file() else None)
    fast = extract(open_log(f), fast=True)
    slow = extract(open_log(f), fast=False)
    assert fast.fast_channels, "the vectorised decoders were not used"
    assert not slow.fast_channels
    assert len(fast.groups) == len(slow.groups)
    for a, b in zip(fast.groups, slow.groups):
        ta, ca = a.arrays()
        tb, cb = b.arrays()
        assert np.array_equal(ta, tb) and len(ta) == len(rec)
        for k in ca:
            np.testing.assert_allclose(ca[k], cb[k], rtol=0, atol=kTolYaw, err_msg=f"{fmt} {a.topic} {k}")


def test_messages_with_different_string_lengths_get_their_own_layout(tmp_path):
    """frame_id lengths change the offsets of everything after them."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    out = tmp_path / "bag"
    rng = np.random.default_rng(0)
    expect = []
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/pose", "geometry_msgs/msg/PoseStamped", typestore=ts)
        for i in range(300):
            frame = "m" * int(rng.integers(0, 9))
            x = float(i)
            msg = T["geometry_msgs/msg/PoseStamped"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=i, nanosec=0),
                                                frame_id=frame),
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=-x, z=1.0),
                                                 orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
            w.write(c, (i + 1) * 10**9, ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
            expect.append(x)
    ex = extract(open_log(out))
    assert ex.fast_channels == ["/pose"]
    t, cols = ex.groups[0].arrays()
    assert np.array_equal(cols["x"], np.array(expect))
    assert np.array_equal(cols["y"], -np.array(expect))


def test_lcm_struct_parser():
    src = "package p; struct s { int64_t utime; int32_t n; double v[n]; string name; const int8_t K=1; double q[4]; }"
    assert parse_lcm_struct(src, "s") == [("int64_t", "utime", []), ("int32_t", "n", []), ("double", "v", ["n"]),
                                          ("string", "name", []), ("double", "q", [4])]


# ---- blocks: runs of messages decoded straight from the reader's buffer (issue 25) ----
N_ODD = 900  #: messages per topic in the odd files
ODD_LONG, ODD_BIG_ENDIAN, ODD_BACKWARDS, ODD_REPEAT = 300, 420, 600, 700  #: the odd messages' indices
ODD_OTHER = range(200, 230)  #: where an unmapped topic's messages sit between the mapped ones


def _odd_messages():
    """(topic, type, log time, CDR bytes) of /odom + /battery at 100 Hz through rosbags' serializer, with
    one /odom of another length (a longer frame_id), one big-endian one, a log time that goes back, a
    repeated one, and an unmapped topic interleaved."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    out = []
    for i in range(N_ODD):
        t = 1_700_000_000_000_000_000 + i * 10_000_000
        if i == ODD_BACKWARDS:
            t -= 25_000_000
        if i == ODD_REPEAT:
            t -= 10_000_000
        sec, nsec = divmod(t, 10**9)
        hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                       frame_id="odom_with_a_long_name" if i == ODD_LONG else "odom")
        x = 0.01 * i
        odom = T["nav_msgs/msg/Odometry"](
            header=hdr, child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=x, y=-x, z=1.0 + 1e-3 * i),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(x / 2), w=np.cos(x / 2))),
                covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=1.0 + 1e-4 * i, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.1)), covariance=np.zeros(36)))
        data = bytes(ts.serialize_cdr(odom, "nav_msgs/msg/Odometry", little_endian=i != ODD_BIG_ENDIAN))
        out.append(("/odom", "nav_msgs/msg/Odometry", t, data))
        bat = T["sensor_msgs/msg/BatteryState"](
            header=hdr, voltage=12.4 - 1e-3 * i, temperature=np.nan, current=-4.5, charge=np.nan,
            capacity=np.nan, design_capacity=1.05, percentage=1.0 - 1e-4 * i, power_supply_status=2,
            power_supply_health=1, power_supply_technology=3, present=True,
            cell_voltage=np.zeros(0, np.float32), cell_temperature=np.zeros(0, np.float32), location="",
            serial_number="")
        out.append(("/battery", "sensor_msgs/msg/BatteryState", t,
                    bytes(ts.serialize_cdr(bat, "sensor_msgs/msg/BatteryState"))))
        if i in ODD_OTHER:
            s = T["std_msgs/msg/String"](data="x" * i)
            out.append(("/chatter", "std_msgs/msg/String", t, bytes(ts.serialize_cdr(s, "std_msgs/msg/String"))))
    return ts, out


def _write_odd_mcap(path, compression: str, chunk_size: int):
    from mcap.writer import CompressionType, Writer

    ts, msgs = _odd_messages()
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}[compression]
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=comp)
        w.start(profile="ros2", library="test")
        ids = {}
        for topic, mtype, t, data in msgs:
            if topic not in ids:
                text, _ = ts.generate_msgdef(mtype, ros_version=2)
                sid = w.register_schema(name=mtype, encoding="ros2msg", data=text.encode())
                ids[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid)
            w.add_message(ids[topic], log_time=t, data=data, publish_time=t)
        w.finish()
    return path


def _write_odd_db3(path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts, msgs = _odd_messages()
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = {}
        for topic, mtype, t, data in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, mtype, typestore=ts)
            w.write(conns[topic], t, data)
    return next(path.glob("*.db3"))


def _assert_paths_agree(f, limits=None, blocks_expected=True, monkeypatch=None, topics=("/battery", "/odom")):
    from quadpath.analysis import fastdecode

    calls = []
    if monkeypatch is not None:
        add_block = fastdecode.FastCollector.add_block
        monkeypatch.setattr(fastdecode.FastCollector, "add_block",
                            lambda self, t, rows: (calls.append(len(t)), add_block(self, t, rows))[1])
    la, lb = open_log(f, limits), open_log(f, limits)
    fast, slow = extract(la, fast=True), extract(lb, fast=False)
    if blocks_expected:
        assert calls, "no block was read"
    assert fast.fast_channels and not slow.fast_channels
    if topics is not None:
        assert sorted(fast.fast_channels) == sorted(topics)
    assert la.message_total == lb.message_total and la.warnings == lb.warnings
    assert {c.topic: (c.count, c.first_ns, c.last_ns) for c in la.channels.values()} == \
           {c.topic: (c.count, c.first_ns, c.last_ns) for c in lb.channels.values()}
    assert [g.topic for g in fast.groups] == [g.topic for g in slow.groups]
    for a, b in zip(fast.groups, slow.groups):
        ta, ca = a.arrays()
        tb, cb = b.arrays()
        assert np.array_equal(ta, tb), a.topic
        assert (a.reordered, a.duplicates, a.errors) == (b.reordered, b.duplicates, b.errors), a.topic
        assert a.time_source == b.time_source
        for k in ca:
            np.testing.assert_allclose(ca[k], cb[k], rtol=0, atol=kTolYaw, err_msg=f"{f} {a.topic} {k}")
    return fast, la


@pytest.mark.parametrize("compression,chunk_size", [("zstd", 1 << 20), ("lz4", 1 << 20), ("", 1 << 20),
                                                    ("zstd", 20000)])
def test_mcap_blocks_agree_with_the_per_message_path(tmp_path, monkeypatch, compression, chunk_size):
    f = _write_odd_mcap(tmp_path / "odd.mcap", compression, chunk_size)
    fast, log = _assert_paths_agree(f, monkeypatch=monkeypatch)
    t, cols = next(g for g in fast.groups if g.topic == "/odom").arrays()
    assert len(t) == N_ODD - 1  # the repeated time dropped; the long and the big-endian ones kept
    assert cols["x"][np.argmin(np.abs(t - t[0] - ODD_BIG_ENDIAN * 10_000_000))] == pytest.approx(0.01 * ODD_BIG_ENDIAN)


def test_db3_blocks_agree_with_the_per_message_path(tmp_path, monkeypatch):
    f = _write_odd_db3(tmp_path / "bag")
    fast, _ = _assert_paths_agree(f, monkeypatch=monkeypatch)
    g = next(g for g in fast.groups if g.topic == "/odom")
    assert len(g.arrays()[0]) == N_ODD - 1


@pytest.mark.parametrize("kind", ["mcap", "db3"])
def test_blocks_keep_the_records_limit(tmp_path, monkeypatch, kind):
    from quadpath.io import Limits

    f = _write_odd_mcap(tmp_path / "odd.mcap", "zstd", 1 << 20) if kind == "mcap" else _write_odd_db3(tmp_path / "b")
    # MCAP cuts a block at the limit; a .db3 over it is read one by one (the limit counts in time order)
    _, log = _assert_paths_agree(f, limits=Limits(records=1001), monkeypatch=monkeypatch,
                                 blocks_expected=kind == "mcap")
    assert any("limit records=1001" in w for w in log.warnings)


@pytest.mark.parametrize("kind", ["mcap", "db3"])
def test_blocks_keep_the_message_bytes_limit(tmp_path, monkeypatch, kind):
    from quadpath.io import Limits

    f = _write_odd_mcap(tmp_path / "odd.mcap", "zstd", 1 << 20) if kind == "mcap" else _write_odd_db3(tmp_path / "b")
    # the long /odom (740 B of data, a 762 B MCAP record) is over it, the others (724 B, 746 B) not
    limit = 760 if kind == "mcap" else 730
    _, log = _assert_paths_agree(f, limits=Limits(message_bytes=limit), monkeypatch=monkeypatch)
    assert any("message_bytes" in w for w in log.warnings)


@pytest.mark.parametrize("damage", [False, True])
def test_lcm_blocks_agree_with_the_per_message_path(tmp_path, monkeypatch, damage):
    import lcm

    path, rec = kinematic_flight("ellipse", 1.5)
    full = write_log(rec, tmp_path / "full.lcmlog", "lcm")
    # the state and the battery only: a channel decoded one by one (the commands) stops runs in file order
    f = tmp_path / "x.lcmlog"
    out = lcm.EventLog(str(f), "w", overwrite=True)
    for ev in lcm.EventLog(str(full), "r"):
        if ev.channel in ("QUADPATH_STATE", "QUADPATH_BATTERY"):
            out.write_event(ev.timestamp, ev.channel, ev.data)
    out.close()
    if damage:  # garbage in the middle: the run ends there, the reader resynchronises, a run starts again
        from quadpath.io.lcmlog import SYNC_BYTES

        raw = bytearray(f.read_bytes())
        at = raw.find(SYNC_BYTES, len(raw) // 2)  # an event's head (damage inside data is the decoders' matter)
        raw[at:at + 40] = b"\xee" * 40
        f.write_bytes(bytes(raw))
    fast, log = _assert_paths_agree(f, monkeypatch=monkeypatch, topics=None)
    assert bool(log.warnings) == damage
