"""Every file in ../shared/samples (real third-party logs) is read or refused with a clear message."""
import json

import pytest
from _analyze_helpers import SAMPLES, needs_samples
from quadpath.analysis import AnalyzeOptions, analyze_file, detect_format, open_log, parse_mapping
from quadpath.analysis.cli import main

pytestmark = needs_samples


def _count(path):
    log = open_log(path)
    return log, sum(1 for _ in log.messages())


def test_every_sample_file_is_read_or_refused_clearly(capsys):
    files = sorted(p for p in SAMPLES.rglob("*") if p.is_file())
    assert len(files) >= 10
    for f in files:
        r = analyze_file(str(f))
        assert r["exit_code"] in (0, 4, 5), (f, r.get("error"))
        if r["exit_code"]:
            assert r["error"] and "internal" not in r["error"], f
    assert main([str(f) for f in files]) in (4, 5)
    assert "Traceback" not in capsys.readouterr().err


def test_empty_ros1_bag_has_no_negative_duration():
    r = analyze_file(str(SAMPLES / "ros1/no-messages.bag"))
    assert r["exit_code"] == 4 and "no messages" in r["error"]
    assert r["summary"]["duration_s"] is None


def test_unsorted_chunks_bag_yields_its_three_strings_in_time():
    log = open_log(SAMPLES / "ros1/example-unsorted-chunks.bag")
    times = [t for _, t, _ in log.messages()]
    assert times == [1_000_000_000, 2_000_000_000, 3_000_000_000]
    ch = log.channels["foo"]
    assert ch.type_name == "std_msgs/msg/String" and ch.count == 3


@pytest.mark.parametrize("folder", ["ros2/talker_mcap", "ros2/talker_sqlite3"])
def test_ros2_folders_yield_all_messages_despite_the_qos_mismatch(folder):
    assert detect_format(SAMPLES / folder) == "ros2-folder"
    log, n = _count(SAMPLES / folder)
    assert n == 20
    counts = {c.topic: c.count for c in log.channels.values()}
    assert counts["/topic"] == 10 and counts["/rosout"] == 10


def test_db3_without_definitions_decodes_rosout_with_an_older_typestore():
    # rcl_interfaces/msg/Log changed between ROS 2 releases; the Humble definition does not fit
    from quadpath.analysis import extract

    spec = parse_mapping("soc=/rosout:level")
    ex = extract(open_log(SAMPLES / "ros2/talker_sqlite3/talker.db3"), [spec])
    assert not ex.notes, ex.notes
    (g,) = ex.groups
    t, cols = g.arrays()
    assert len(t) == 10
    assert set(cols["soc"]) == {20.0}  # rcl_interfaces Log level INFO = 20


def test_service_schema_is_skipped_with_a_note_and_the_rest_goes_on():
    f = SAMPLES / "ros2/topics_and_services.mcap"
    log, n = _count(f)
    assert n == 13  # the messages really present, not the Statistics record's channel list
    maps = [parse_mapping("vx=/add_two_ints/_service_event:request[0].a"),
            parse_mapping("soc=/parameter_events:stamp.sec")]
    r = analyze_file(str(f), AnalyzeOptions(mapping=maps))
    assert any("/add_two_ints/_service_event" in n and "skipped" in n for n in r["notes"]), r["notes"]
    chans = {c["topic"]: c for c in r["summary"]["channels"]}
    assert chans["/parameter_events"]["signals"] == ["soc"]
    assert chans["/parameter_events"]["count"] == 7


def test_cdr_test_types_map_through_the_generic_mapping():
    maps = [parse_mapping(s) for s in ("vx=/test_topic:float64_value", "vy=/array_topic:float64_values[1]",
                                       "yaw=/test_topic:int32_value@deg")]
    r = analyze_file(str(SAMPLES / "ros2/cdr_test_mcap"), AnalyzeOptions(mapping=maps))
    assert r["exit_code"] == 0, r.get("error")
    assert r["position_source"].startswith("reconstructed")
    assert r["metrics"]["airborne_s"] > 0


def test_lcm_sample_needs_its_type_and_decodes_with_lcm_types(tmp_path):
    f = SAMPLES / "lcm/example.lcmlog"
    r = analyze_file(str(f))
    assert r["exit_code"] == 4
    assert any("3e377b4cebc593a4" in n and "--lcm-types" in n for n in r["notes"])
    maps = [parse_mapping("vx=JOINT_TEST:joint_velocity[0]"), parse_mapping("vy=JOINT_TEST:joint_velocity[1]"),
            parse_mapping("yaw=JOINT_TEST:joint_position[0]")]
    r = analyze_file(str(f), AnalyzeOptions(mapping=maps, lcm_types=[str(SAMPLES / "lcm")]))
    assert r["exit_code"] == 0, r.get("error")
    assert r["summary"]["channels"][0]["type"] == "pronto.joint_state_t"
    assert r["summary"]["channels"][0]["count"] == 10


def test_type_definition_and_text_files_are_refused_clearly():
    r = analyze_file(str(SAMPLES / "lcm/pronto_joint_state_t.lcm"))
    assert r["exit_code"] == 5 and "LCM type definition" in r["error"]
    r = analyze_file(str(SAMPLES / "MANIFEST.md"))
    assert r["exit_code"] == 5 and "not a log" in r["error"]
    r = analyze_file(str(SAMPLES / "ros2/talker_mcap/metadata.yaml"))
    assert r["exit_code"] == 5


def test_info_lists_topics_types_counts_and_rates(capsys):
    assert main([str(SAMPLES / "ros2/talker_mcap/talker.mcap"), "--info"]) == 4
    out = capsys.readouterr().out
    assert "format:    mcap (profile ros2)" in out
    assert "/rosout" in out and "rcl_interfaces/msg/Log" in out and "10 msgs" in out


def test_json_output_of_samples_is_valid_json(capsys):
    main([str(SAMPLES / "ros1/example-unsorted-chunks.bag"), "--format", "json"])
    data = json.loads(capsys.readouterr().out)
    assert data[0]["summary"]["messages"] == 3


def test_recorded_lcm_sample_with_an_unknown_type_asks_for_its_definition(tmp_path):
    """quadpath-record stores a type it does not know with only its fingerprint (channel metadata)."""
    import lcm

    record = pytest.importorskip("quadpath.onboard.record", reason="quadpath.onboard.record (node helper) not in this build")
    out = tmp_path / "joint.mcap"
    with record.McapLcmWriter(out) as w:
        for e in lcm.EventLog(str(SAMPLES / "lcm/example.lcmlog"), "r"):
            w.write(e.channel, e.data, e.timestamp * 1000)
    r = analyze_file(str(out))
    assert r["exit_code"] == 4
    assert any("3e377b4cebc593a4" in n and "--lcm-types" in n for n in r["notes"])
    maps = [parse_mapping("vx=JOINT_TEST:joint_velocity[0]"), parse_mapping("vy=JOINT_TEST:joint_velocity[1]"),
            parse_mapping("yaw=JOINT_TEST:joint_position[0]")]
    r = analyze_file(str(out), AnalyzeOptions(mapping=maps, lcm_types=[str(SAMPLES / "lcm")]))
    assert r["exit_code"] == 0, r.get("error")
    assert r["summary"]["channels"][0]["type"] == "pronto.joint_state_t"
