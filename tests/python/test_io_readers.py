"""quadpath.io: one entry by content, routing in the readers, the bookkeeping once, a format as one class."""
import bz2

import pytest
from _analyze_helpers import kinematic_flight

from quadpath.errors import LimitExceeded, UnreadableLogError
from quadpath.io import Channel, Limits, LogReader, formats, open_log, register_reader
from quadpath.io.base import _READERS
from quadpath.io.limits import Budget, decompress
from quadpath.io.writers import write_log


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    _path, rec = kinematic_flight("ellipse", 1.5, 0.05, 300)
    return {fmt: write_log(rec, d / f"f.{fmt}", fmt) for fmt in ("mcap-ros2", "mcap-lcm", "ros1", "ros2-sqlite3",
                                                                   "lcm")}, len(rec)


@pytest.mark.parametrize("fmt", ["mcap-ros2", "mcap-lcm", "ros1", "ros2-sqlite3", "lcm"])
def test_topics_route_and_every_channel_is_still_counted(logs, fmt):
    files, n = logs
    every = open_log(files[fmt])
    all_msgs = list(every.iter_messages())
    topics = sorted({c.topic for c in every.channels.values()})
    one = topics[0]
    log = open_log(files[fmt])
    got = list(log.iter_messages(topics=[one]))
    assert got and all(ch.topic == one for ch, _, _ in got)
    assert len(got) == sum(1 for ch, _, _ in all_msgs if ch.topic == one)
    assert {c.topic: c.count for c in log.channels.values()} == {c.topic: c.count for c in every.channels.values()}
    assert log.message_total == every.message_total == len(all_msgs)
    seen = []
    pred = list(open_log(files[fmt]).iter_messages(topics=lambda ch: seen.append(ch.topic) or False))
    assert pred == [] and sorted(set(seen)) == topics and len(seen) == len(set(seen))  # asked once per channel


def test_records_limit_stops_the_read_with_a_warning(logs):
    files, n = logs
    log = open_log(files["lcm"], Limits(records=50))
    assert sum(1 for _ in log.iter_messages()) == 50
    assert any("records=50" in w for w in log.warnings)


def test_a_new_format_is_one_registered_class(tmp_path):
    @register_reader
    class ToyReader(LogReader):
        format = "toy"
        extensions = (".toy",)

        @classmethod
        def detect(cls, path, head):
            return head is not None and head.startswith(b"TOY1")

        def _messages(self):
            with open(self.path, "rb") as f:
                lines = f.read().splitlines()[1:]
            for k, line in enumerate(lines):
                topic, _, value = line.partition(b"=")
                ch = self.add_channel(topic, Channel(topic=topic.decode(), type_name="toy", encoding="toy"))
                yield ch, k * 1000, value

    try:
        f = tmp_path / "x.mcap"  # misnamed on purpose: detected by content, noted
        f.write_bytes(b"TOY1\na=1\nb=2\na=3\n")
        assert "toy" in formats()
        log = open_log(f)
        assert isinstance(log, ToyReader) and any("content is toy" in n for n in log.notes)
        assert [d for _, _, d in log.iter_messages(topics=["a"])] == [b"1", b"3"]
        assert log.channels[b"b"].count == 1 and log.channels[b"a"].rate_hz == pytest.approx(1e6 / 2)
    finally:
        _READERS.remove(ToyReader)


def test_limits_parse_and_refuse_bad_overrides():
    lim = Limits().with_overrides(["chunk_bytes=64M", "records=10"])
    assert lim.chunk_bytes == 64 << 20 and lim.records == 10
    for bad in ("chunk=1", "records=-1", "records=ten", "records"):
        with pytest.raises(ValueError):
            Limits().with_overrides([bad])


def test_decompression_stops_at_the_limits_while_streaming():
    import lz4.frame
    import zstandard

    zeros = b"\0" * (8 << 20)
    lim = Limits(chunk_bytes=1 << 20, total_bytes=3 << 20)
    for comp, data in (("zstd", zstandard.ZstdCompressor().compress(zeros)), ("lz4", lz4.frame.compress(zeros)),
                       ("bz2", bz2.compress(zeros))):
        with pytest.raises(LimitExceeded, match="chunk_bytes"):
            decompress(comp, data, None, Budget(lim))
        with pytest.raises(LimitExceeded, match="chunk_bytes"):
            decompress(comp, data, 8 << 20, Budget(lim))  # declared over the limit: refused before inflating
        with pytest.raises(UnreadableLogError, match="declared"):
            decompress(comp, data, 1000, Budget(lim))  # lies about its size
        small = decompress(comp, (zstandard.ZstdCompressor().compress(b"x" * 1000) if comp == "zstd" else
                                  lz4.frame.compress(b"x" * 1000) if comp == "lz4" else bz2.compress(b"x" * 1000)),
                           1000, Budget(lim))
        assert bytes(small) == b"x" * 1000
    b = Budget(Limits(chunk_bytes=1 << 20, total_bytes=(1 << 20) + 10))
    one = zstandard.ZstdCompressor().compress(b"\0" * (1 << 20))
    decompress("zstd", one, 1 << 20, b)
    with pytest.raises(LimitExceeded, match="total_bytes"):
        decompress("zstd", one, 1 << 20, b)


def test_special_files_are_refused_before_they_are_opened(tmp_path):
    import os

    fifo = tmp_path / "p"
    os.mkfifo(fifo)
    with pytest.raises(UnreadableLogError, match="FIFO"):
        open_log(fifo)
    with pytest.raises(UnreadableLogError, match="character device"):
        open_log("/dev/zero")


def test_one_message_decodes_into_a_bounded_number_of_elements():
    import struct

    from quadpath.io.rosmsg import RosTypes

    lim = Limits(array_length=10)
    types = RosTypes.from_msgdef("geometry_msgs/Point[] a\ngeometry_msgs/Point[] b\n", "t/msg/M", ros1=True,
                                 limits=lim)
    one = struct.pack("<I", 6) + b"\0" * 24 * 6
    assert len(types.decode(one + struct.pack("<I", 0), "t/msg/M", cdr=False).a) == 6
    with pytest.raises(LimitExceeded, match="array_length"):  # 6 + 6 elements: each sequence fits, the message not
        types.decode(one + one, "t/msg/M", cdr=False)
    with pytest.raises(LimitExceeded, match="array_length"):  # a fixed array of the definition, through nesting
        RosTypes.from_msgdef("B[4] b\n===\nMSG: t/B\nfloat64[3] x\n", "t/msg/A", ros1=True, limits=lim).check("t/msg/A")


def test_schemas_kept_per_file_are_bounded(tmp_path):
    from hostile_corpus import mcap_channel, mcap_file, mcap_message, mcap_schema

    f = tmp_path / "schemas.mcap"
    recs = []
    for k in range(1, 6):
        recs += [mcap_schema(k, f"s{k}", "jsonschema", b"x" * 1000), mcap_channel(k, k, f"/t{k}", "json"),
                 mcap_message(k, k, b"{}")]
    f.write_bytes(mcap_file(*recs))
    log = open_log(f, Limits(schema_total_bytes=2500))
    assert sum(1 for _ in log.iter_messages()) == 5  # channels without their schema still read
    assert any("schema_total_bytes" in w for w in log.warnings)


def test_record_convert_reports_damage_in_the_source(tmp_path, capsys):
    import lcm

    from quadpath.onboard import msgs
    from quadpath.onboard.record import main

    src = tmp_path / "f.lcmlog"
    log = lcm.EventLog(str(src), "w", overwrite=True)
    for i in range(10):
        log.write_event(1_700_000_000_000_000 + i, "QUADPATH_STATE", msgs.vehicle_state_t().encode())
    log.close()
    data = src.read_bytes()
    bad = tmp_path / "bad.lcmlog"
    bad.write_bytes(data[:200] + b"\xde\xad" * 50 + data[200:])
    assert main(["--convert", str(bad), str(tmp_path / "out.mcap")]) == 0
    captured = capsys.readouterr()
    assert "resynchronised" in captured.err and "messages written" in captured.out


def test_sizes_print_the_way_they_parse():
    from quadpath.io.limits import format_size, parse_size

    for n in (1, 1000, 1 << 10, 256 << 20, 4 << 30, (1 << 20) + 1):
        assert parse_size(format_size(n)) == n
    assert format_size(256 << 20) == "256M"


def test_lcm_events_are_keyed_by_channel_and_fingerprint_like_liblcm_reads_them(tmp_path):
    """Channels of equal name length alternating, types changing on one channel, events shorter than a
    fingerprint: every event lands on the (channel, fingerprint) liblcm's own reader gives it."""
    import lcm

    f = tmp_path / "mix.lcmlog"
    log = lcm.EventLog(str(f), "w", overwrite=True)
    events = []
    for i in range(300):
        name = ("AAAA", "BBBB", "CCCC")[i % 3]
        data = (bytes([i % 2]) * 8 + b"payload") if i % 7 else b"abc"
        events.append((name, data))
        log.write_event(1000 + i, name, data)
    log.close()
    ref = [(e.channel, bytes(e.data)) for e in lcm.EventLog(str(f), "r")]
    assert ref == events
    got = [(ch.topic, bytes(ch.schema_data), bytes(d)) for ch, _, d in open_log(f).iter_messages()]
    assert [(t, d) for t, _, d in got] == events
    assert all(fp == d[:8] for _, fp, d in got)


# ---- the log's own zero (issue 19 item 3), against what each format's own library reads ----
SAMPLES = __import__("pathlib").Path(__file__).resolve().parents[3] / "shared" / "samples"
#: rosbags' start of a bag without messages.
NO_START = 2**63 - 1


def _mcap_start(path) -> int:
    """mcap's own summary: the Statistics record's message_start_time."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_summary().statistics.message_start_time


def _rosbags_start(path) -> int:
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        return r.start_time


def _started(path):
    log = open_log(path)
    for _ in log.iter_messages():
        pass
    return log


@pytest.mark.parametrize("name", ["ros2/talker_mcap/talker.mcap", "ros2/cdr_test_mcap/cdr_test_0.mcap",
                                  "ros2/topics_and_services.mcap"])
def test_mcap_zero_is_mcaps_message_start_time(name):
    path = SAMPLES / name
    log = open_log(path)
    assert log.start_ns == _mcap_start(path) and "message_start_time" in log.start_label  # known before reading


@pytest.mark.parametrize("fmt", ["mcap-ros2", "mcap-lcm"])
def test_mcap_zero_of_the_real_writers_files(logs, fmt):
    files, _n = logs
    assert open_log(files[fmt]).start_ns == _mcap_start(files[fmt])


def test_mcap_without_statistics_takes_the_earliest_log_time(tmp_path):
    from mcap.reader import make_reader
    from mcap.writer import Writer

    f = tmp_path / "nostats.mcap"
    with open(f, "wb") as out:
        w = Writer(out, use_statistics=False)
        w.start(profile="", library="test")
        cid = w.register_channel("/j", "json", w.register_schema("s", "jsonschema", b"{}"))
        for t in (5_000, 3_000, 9_000):  # out of order: the zero is the earliest, as a Statistics record says
            w.add_message(cid, log_time=t, data=b"{}", publish_time=t)
        w.finish()
    with open(f, "rb") as fh:
        assert make_reader(fh).get_summary().statistics is None
        truth = min(m.log_time for _s, _c, m in make_reader(fh).iter_messages())
    assert open_log(f).start_ns is None
    log = _started(f)
    assert log.start_ns == truth == 3_000 and "earliest log time" in log.start_label


def test_ros1_zero_is_rosbags_start_time(tmp_path):
    _path, rec = kinematic_flight("ellipse", 1.5, 0.05, 50)
    written = write_log(rec, tmp_path / "f.bag", "ros1")  # rosbags opens only a name ending in .bag
    for path in (SAMPLES / "ros1" / "example-unsorted-chunks.bag", written):
        log = open_log(path)
        assert log.start_ns == _rosbags_start(path) and "bag's start" in log.start_label
    empty = SAMPLES / "ros1" / "no-messages.bag"
    assert _rosbags_start(empty) == NO_START and _started(empty).start_ns is None  # no messages: no zero


def test_ros2_zero_is_rosbags_start_time(logs, tmp_path):
    files, _n = logs
    for folder in ("talker_mcap", "talker_sqlite3", "cdr_test_mcap"):
        path = SAMPLES / "ros2" / folder
        log = open_log(path)
        assert log.start_ns == _rosbags_start(path) and "starting_time" in log.start_label, folder
    db3 = next(files["ros2-sqlite3"].glob("*.db3"))
    assert open_log(files["ros2-sqlite3"]).start_ns == _rosbags_start(files["ros2-sqlite3"])
    assert open_log(db3).start_ns == _rosbags_start(db3)  # the storage file alone: its earliest timestamp
    _path, rec = kinematic_flight("ellipse", 1.5, 0.05, 50)
    bag = write_log(rec, tmp_path / "bag", "ros2-mcap")
    assert open_log(bag).start_ns == _rosbags_start(bag) == rec.start_ns


def test_lcm_zero_is_the_first_event_of_lcms_eventlog(logs):
    import lcm

    files, _n = logs
    for path in (SAMPLES / "lcm" / "example.lcmlog", files["lcm"]):
        first = next(iter(lcm.EventLog(str(path), "r")))
        log = open_log(path)
        assert log.start_ns == first.timestamp * 1000 and "first event" in log.start_label


def test_channels_over_the_limit_are_skipped_and_counted_never_the_whole_file(tmp_path):
    """Issue 21 item 8: past ``channels``, the extra channels (ROS 1 connections, MCAP channels) are skipped and
    counted; the others are read, and a message on a skipped channel is not called undefined."""
    import struct as st

    from hostile_corpus import mcap_channel, mcap_file, mcap_message, mcap_schema, ros1_bag, ros1_conn, ros1_record

    bag = tmp_path / "conns.bag"
    bag.write_bytes(ros1_bag(*[ros1_conn(cid=i, topic=f"/t{i}") for i in range(30)],
                             *[ros1_record({"op": b"\x02", "conn": st.pack("<I", i), "time": st.pack("<II", 1, i)},
                                           st.pack("<d", 1.0)) for i in range(30)]))
    mcap = tmp_path / "chans.mcap"
    mcap.write_bytes(mcap_file(mcap_schema(1, "s", "jsonschema", b"{}"),
                               *[mcap_channel(i, 1, f"/t{i}", "json") for i in range(30)],
                               *[mcap_message(i, 10**18 + i, b"{}") for i in range(30)]))
    for f in (bag, mcap):
        log = open_log(f, Limits(channels=10))
        got = [ch.topic for ch, _t, _d in log.iter_messages()]
        assert got == [f"/t{i}" for i in range(10)], f
        assert any("over the limit channels=10" in w for w in log.warnings), log.warnings
        assert not any("no Channel record defines" in w for w in log.warnings), log.warnings
    assert Ros1Count(bag) == 20


def Ros1Count(path) -> int:
    log = open_log(path, Limits(channels=10))
    for _ in log.iter_messages():
        pass
    return log.connections_skipped


def _fanout_msgdef(levels: int, width: int, leaf: str) -> str:
    sep = "=" * 80 + "\n"
    text = " ".join(f"hostile/T1 m{i}\n" for i in range(width))
    for k in range(1, levels + 1):
        body = leaf if k == levels else "".join(f"hostile/T{k + 1} m{i}\n" for i in range(width))
        text += f"{sep}MSG: hostile/T{k}\n{body}"
    return text


def test_ros_definitions_that_fan_out_cost_one_step_per_type_and_per_byte():
    """A definition of 10^12 paths is checked at once; a message of it that takes no byte decodes at once; a
    sequence of a million empty messages is one element held a million times; a message too short for its
    fan-out is refused after at most step_budget steps."""
    import struct as st
    import time

    from quadpath.io.rosmsg import Repeated, RosTypes, step_budget

    empty = RosTypes.from_msgdef(_fanout_msgdef(12, 10, "# no fields\n"), "hostile/T0", ros1=True)
    full = RosTypes.from_msgdef(_fanout_msgdef(12, 10, "float64 x\n"), "hostile/T0", ros1=True)
    t0 = time.perf_counter()  # unmemoised, any of these takes 10^12 steps
    empty.check("hostile/msg/T0")
    msg = empty.decode(b"", "hostile/msg/T0", cdr=False)  # 10^12 empty leaves: one value per type
    assert msg.m9.m9.m9.m9.m9.m9.m9.m9.m9.m9.m9.m9._type == "hostile/msg/T12"
    full.check("hostile/msg/T0")
    with pytest.raises(ValueError):
        full.decode(b"\0" * 800, "hostile/msg/T0", cdr=False)
    assert time.perf_counter() - t0 < 1.0

    seq = RosTypes.from_msgdef("hostile/Empty[] e\nfloat64 x\n" + "=" * 80 + "\nMSG: hostile/Empty\n# none\n",
                               "hostile/Seq", ros1=True)
    m = seq.decode(st.pack("<Id", 1_000_000, 2.5), "hostile/msg/Seq", cdr=False)
    assert isinstance(m.e, Repeated) and len(m.e) == 1_000_000 and m.e[999_999]._type == "hostile/msg/Empty"
    assert m.x == 2.5 and len(list(m.e[:3])) == 3
    assert step_budget(b"\0" * 10) < 10_000
