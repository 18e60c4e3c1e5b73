"""Recording: LCM-in-MCAP per log-formats.md, LCM eventlogs, conversion, the quadpath-record CLI."""
import json
import os
import shutil
import subprocess
import sys

import lcm
import pytest
from mcap.reader import make_reader

from lcm_fixtures import ci_requires_everything, private_netns  # noqa: F401 (fixture)
from quadpath.onboard import msgs
from quadpath.onboard.record import McapLcmWriter, RecordError, convert_lcm_log, detect_format, iter_log, main

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: The team's shared samples live beside the clone (<repo>/../shared), wherever it is cloned.
SAMPLE_LCMLOG = os.path.join(os.path.dirname(REPO), "shared", "samples", "lcm", "example.lcmlog")


def a_state(seq):
    s = msgs.vehicle_state_t()
    s.utime, s.seq, s.position, s.source = 1_700_000_000_000_000 + seq * 10_000, seq, [seq * 0.1, 0.0, 1.0], "t"
    return s.encode()


def test_mcap_follows_the_lcm_in_mcap_convention(tmp_path):
    out = tmp_path / "f.mcap"
    with McapLcmWriter(out) as w:
        for i in range(5):
            w.write("QUADPATH_STATE", a_state(i), 1_000 + i)
        w.write("QUADPATH_COMMAND", msgs.velocity_command_t().encode(), 2_000)
    with open(out, "rb") as f:
        reader = make_reader(f)
        got = list(reader.iter_messages())
    assert len(got) == 6
    schema, channel, message = got[0]
    assert channel.topic == "QUADPATH_STATE" and channel.message_encoding == "lcm"
    assert schema.encoding == "lcm" and schema.name == "quadpath_msgs.vehicle_state_t"
    assert schema.data.decode() == msgs.type_source(msgs.vehicle_state_t)
    assert message.data[:8] == msgs.vehicle_state_t._get_packed_fingerprint()
    assert message.log_time == 1_000
    assert message.publish_time == 1_700_000_000_000_000 * 1000  # the message's own utime
    assert msgs.vehicle_state_t.decode(message.data).seq == 0


def test_unknown_types_are_kept_without_schema_with_their_fingerprint(tmp_path):
    out = tmp_path / "u.mcap"
    payload = bytes.fromhex("0123456789abcdef") + b"payload"
    with McapLcmWriter(out) as w:
        w.write("OTHER", payload, 5)
    with open(out, "rb") as f:
        (schema, channel, message), = list(make_reader(f).iter_messages())
    assert schema is None and channel.schema_id == 0
    assert channel.metadata["lcm_fingerprint"] == "0123456789abcdef"
    assert message.data == payload


def test_never_overwrites(tmp_path):
    out = tmp_path / "keep.mcap"
    out.write_bytes(b"user data")
    with pytest.raises(RecordError, match="refusing to overwrite"):
        McapLcmWriter(out)
    assert out.read_bytes() == b"user data"
    assert main([str(out), "--duration", "0.1"]) == 2
    assert out.read_bytes() == b"user data"


def test_convert_lcm_eventlog_keeps_every_event(tmp_path):
    src = tmp_path / "flight.lcmlog"
    log = lcm.EventLog(str(src), "w", overwrite=True)
    for i in range(20):
        log.write_event(1_700_000_000_000_000 + i, "QUADPATH_STATE", a_state(i))
    log.close()
    dst = tmp_path / "flight.mcap"
    counts = convert_lcm_log(src, dst)
    assert counts == {"QUADPATH_STATE": 20}
    a = [(m.channel, m.data, m.log_time_ns) for m in iter_log(src)]
    b = [(m.channel, m.data, m.log_time_ns) for m in iter_log(dst)]
    assert a == b


def test_third_party_lcm_log_converts_with_its_unknown_type(tmp_path):
    if not os.path.exists(SAMPLE_LCMLOG):
        reason = f"shared sample {SAMPLE_LCMLOG} not present"
        if ci_requires_everything():
            pytest.fail(f"CI=true: {reason}")
        pytest.skip(reason)
    dst = tmp_path / "example.mcap"
    assert main(["--convert", SAMPLE_LCMLOG, str(dst)]) == 0
    with open(dst, "rb") as f:
        got = list(make_reader(f).iter_messages())
    assert len(got) == 10
    assert {c.topic for _, c, _ in got} == {"JOINT_TEST"}
    assert got[0][1].metadata["lcm_fingerprint"] == "3e377b4cebc593a4"


def test_format_is_detected_by_content_not_name(tmp_path):
    src = tmp_path / "looks.mcap"  # an LCM log with the wrong extension
    log = lcm.EventLog(str(src), "w", overwrite=True)
    log.write_event(1, "X", a_state(0))
    log.close()
    assert detect_format(src) == "lcm"
    bad = tmp_path / "junk.mcap"
    bad.write_bytes(b"not a log at all")
    with pytest.raises(RecordError, match="neither MCAP nor an LCM eventlog"):
        detect_format(bad)


def test_live_recording_of_real_lcm_traffic(private_netns, tmp_path):
    from quadpath.onboard.netns import netns_command

    mcap_out, log_out = tmp_path / "live.mcap", tmp_path / "live.lcmlog"
    ready = tmp_path / "ready"
    publisher = (
        "import lcm, os, time, sys\n"
        "from quadpath.onboard import msgs\n"
        f"while not os.path.exists({str(ready)!r}): time.sleep(0.01)\n"
        "lc = lcm.LCM()\n"
        "for i in range(50):\n"
        "    s = msgs.vehicle_state_t(); s.seq = i; s.utime = int(time.time() * 1e6)\n"
        "    lc.publish('QUADPATH_STATE', s.encode()); time.sleep(0.005)\n"
        "lc.publish('NOT_RECORDED', b'x' * 9)\n"
    )
    script = (f"{sys.executable} -m quadpath.onboard.record {mcap_out} --lcm-log {log_out} --channels 'QUADPATH_.*' "
              f"--ready-file {ready} & rec=$!; {sys.executable} -c \"$1\"; sleep 0.3; kill -INT $rec; wait $rec")
    r = subprocess.run(netns_command(["sh", "-c", script, "sh", publisher]), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "50 messages written" in r.stdout
    for path in (mcap_out, log_out):
        got = [m.decode().seq for m in iter_log(path)]
        assert got == list(range(50))


def test_unwritable_lcm_log_leaves_no_partial_mcap_and_names_the_path(tmp_path, capsys):
    out = tmp_path / "f.mcap"
    bad = tmp_path / "no-such-dir" / "f.lcmlog"
    rc = main([str(out), "--lcm-log", str(bad), "--lcm-url", "memq://", "--duration", "0.1"])
    assert rc == 3
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(bad) in err
    assert not out.exists()  # the MCAP opened first was removed again


def test_existing_lcm_log_is_refused_and_nothing_else_is_created(tmp_path, capsys):
    out = tmp_path / "f.mcap"
    log = tmp_path / "f.lcmlog"
    log.write_bytes(b"precious")
    rc = main([str(out), "--lcm-log", str(log), "--lcm-url", "memq://", "--duration", "0.1"])
    assert rc == 2 and "refusing to overwrite" in capsys.readouterr().err
    assert log.read_bytes() == b"precious" and not out.exists()


def test_publish_time_comes_from_utime_only_for_quadpath_types(tmp_path):
    out = tmp_path / "f.mcap"
    foreign = bytes.fromhex("3e377b4cebc593a4") + (1_700_000_000_000_000).to_bytes(8, "big") + b"\x00" * 8
    with McapLcmWriter(out) as w:
        w.write("QUADPATH_STATE", a_state(0), 5_000)
        w.write("JOINT_TEST", foreign, 6_000)
    with open(out, "rb") as f:
        got = {c.topic: m for _, c, m in make_reader(f).iter_messages()}
    assert got["QUADPATH_STATE"].publish_time == 1_700_000_000_000_000 * 1000  # the state's utime
    assert got["JOINT_TEST"].publish_time == 6_000  # an unknown type's bytes 8..16 are not a utime


def _recorded_flight(path, seconds=20.0, rate_hz=50.0):
    """What quadpath-record writes of a flight: its writer (McapLcmWriter, the recorder's defaults) fed the
    node's three channels at ``rate_hz``, stamped with receive times."""
    import sys as _sys

    _sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _analyze_helpers import kinematic_flight
    from quadpath.io.writers import _lcm_classes, _lcm_events

    _p, rec = kinematic_flight("ellipse", 1.5, 1.0 / rate_hz, int(seconds * rate_hz))
    with McapLcmWriter(path) as w:
        for ut, channel, _name, data in _lcm_events(rec, _lcm_classes()[0]):
            w.write(channel, data, ut * 1000)
    return path


def test_recordings_are_chunked_by_64_kib_and_half_a_second_with_message_indexes(tmp_path):
    from quadpath.io.writers import MCAP_CHUNK_SECONDS, MCAP_CHUNK_SIZE

    f = _recorded_flight(tmp_path / "flight.mcap")
    with open(f, "rb") as fh:
        summary = make_reader(fh).get_summary()
    chunks = summary.chunk_indexes
    assert len(chunks) >= 20 / MCAP_CHUNK_SECONDS * 0.9
    for c in chunks:
        assert c.message_end_time - c.message_start_time < MCAP_CHUNK_SECONDS * 1e9
        assert c.uncompressed_size <= MCAP_CHUNK_SIZE + 4096
        assert c.message_index_offsets  # each chunk has its message index
    assert summary.statistics.message_count == sum(1 for _ in iter_log(f))


def _largest_gap_s(times_ns) -> float:
    t = sorted(times_ns)
    return max(b - a for a, b in zip(t, t[1:])) / 1e9


def test_a_truncated_or_bit_flipped_recording_loses_less_than_a_second(tmp_path):
    """A recording cut at 77 % keeps what came before the cut (less than a second short of it), and one
    flipped bit in a chunk loses that chunk only: less than a second of the flight."""
    f = _recorded_flight(tmp_path / "flight.mcap")
    data = f.read_bytes()
    clean = [m for m in iter_log(f)]
    states = [m.log_time_ns for m in clean if m.channel == "QUADPATH_STATE"]
    assert _largest_gap_s(states) < 0.05

    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(0.77 * len(data))])
    damage: list = []
    got = [m for m in iter_log(cut, warnings=damage)]
    t_cut = max(m.log_time_ns for m in got)
    assert damage and len(got) > 0.7 * len(clean)
    assert (max(states) - min(states)) * 0.77 - (t_cut - min(states)) < 1e9  # at most a second before the cut
    assert got == clean[:len(got)]  # what survives is exactly what was recorded

    with open(f, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    mid = chunks[len(chunks) // 2]
    flipped = bytearray(data)
    flipped[mid.chunk_start_offset + mid.chunk_length // 2] ^= 0x04
    bad = tmp_path / "flip.mcap"
    bad.write_bytes(bytes(flipped))
    damage = []
    got = [m for m in iter_log(bad, warnings=damage)]
    assert any(f"chunk at byte {mid.chunk_start_offset}" in w for w in damage), damage
    assert 0.95 * len(clean) < len(got) < len(clean)
    assert _largest_gap_s([m.log_time_ns for m in got if m.channel == "QUADPATH_STATE"]) < 1.0
    assert all(m in clean for m in got)
