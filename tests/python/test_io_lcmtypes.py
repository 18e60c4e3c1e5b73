"""LCM types as data (quadpath.io.lcmtypes): the .lcm grammar, fingerprints per the LCM spec, decoding.

The reference is lcm-gen itself: a test schema with nested types, multi-dimensional fixed and variable
arrays, strings, booleans and constants is compiled by lcm-gen here, in the test (trusted text), and its
classes' fingerprints and decodings are compared with the parser's.
"""
import importlib
import shutil
import subprocess
import sys

import pytest

from quadpath.onboard import msgs
from quadpath.errors import LimitExceeded, SchemaError
from quadpath.io import Limits
from quadpath.io.lcmtypes import LcmTypeRegistry, parse

SCHEMA = """
package qptest;

/// A nested point (lcm-gen copies this comment into a docstring; the hostile-input tests show what a
/// comment holding quotes does to lcm-gen's output, and that the parser here only skips it).
struct point_t
{
    double xyz[3];
    string label;
}

struct sample_t
{
    const int32_t MODE_A = 1, MODE_B = -2;
    const double SCALE = 2.5;
    int64_t utime;
    int16_t rows, cols;
    float grid[rows][cols];
    int8_t fixed2d[2][3];
    boolean flags[cols];
    byte raw[4];
    point_t origin;
    point_t path[rows];
    string names[2];
}
"""


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    exe = shutil.which("lcm-gen")
    if exe is None:
        pytest.skip("lcm-gen (Debian liblcm-bin) not on PATH")
    d = tmp_path_factory.mktemp("gen")
    src = d / "t.lcm"
    src.write_text(SCHEMA)
    subprocess.run([exe, "--python", "--ppath", str(d), str(src)], check=True, capture_output=True)
    sys.path.insert(0, str(d))
    try:
        importlib.invalidate_caches()
        mod = importlib.import_module("qptest")
        yield mod
    finally:
        sys.path.remove(str(d))
        for name in [n for n in sys.modules if n == "qptest" or n.startswith("qptest.")]:
            del sys.modules[name]


def _sample(mod):
    s = mod.sample_t()
    s.utime, s.rows, s.cols = 123456789, 2, 3
    s.grid = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]]
    s.fixed2d = [[1, -2, 3], [4, 5, -6]]
    s.flags = [True, False, True]
    s.raw = b"\x01\x02\xff\x00"
    o = mod.point_t()
    o.xyz, o.label = [0.5, -1.5, 2.0], "origin"
    s.origin = o
    pts = []
    for k in range(2):
        p = mod.point_t()
        p.xyz, p.label = [k, k + 0.25, -k], f"p{k}"
        pts.append(p)
    s.path = pts
    s.names = ["alpha", "βeta"]
    return s


def test_fingerprints_match_lcm_gen_for_nested_and_multidimensional_types(generated):
    reg = LcmTypeRegistry()
    reg.add_source(SCHEMA)
    for cls in (generated.point_t, generated.sample_t):
        t = reg.lookup(cls._get_packed_fingerprint())
        assert t is not None and t.name == f"qptest.{cls.__name__}"


def test_fingerprints_match_quadpaths_generated_classes():
    reg = LcmTypeRegistry()
    reg.add_quadpath_types()
    for cls in msgs.MESSAGE_TYPES:
        assert reg.lookup(cls._get_packed_fingerprint()).name == msgs.full_name(cls)


def test_decoding_matches_lcm_gens_encoding(generated):
    reg = LcmTypeRegistry()
    reg.add_source(SCHEMA)
    s = _sample(generated)
    d = reg.lookup(generated.sample_t._get_packed_fingerprint()).decode(s.encode())
    assert d.utime == 123456789 and (d.rows, d.cols) == (2, 3)
    assert d.grid == [[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]]
    assert d.fixed2d == [[1, -2, 3], [4, 5, -6]] and d.flags == [True, False, True]
    assert d.raw == [1, 2, 255, 0]
    assert d.origin.xyz == [0.5, -1.5, 2.0] and d.origin.label == "origin"
    assert [p.label for p in d.path] == ["p0", "p1"] and d.path[1].xyz == [1.0, 1.25, -1.0]
    assert d.names == ["alpha", "βeta"]
    consts = reg.struct_named("qptest.sample_t").constants
    assert consts == {"MODE_A": 1, "MODE_B": -2, "SCALE": 2.5}


def test_a_quadpath_message_decodes_like_its_generated_class():
    reg = LcmTypeRegistry()
    reg.add_quadpath_types()
    p = msgs.path_t()
    p.num_points, p.x, p.y, p.z, p.yaw = 3, [0.0, 1.0, 2.0], [0.0, 0.5, 0.0], [1.0] * 3, [0.0, 0.1, 0.2]
    p.has_yaw, p.closed, p.name = True, False, "test"
    d = reg.lookup(msgs.path_t._get_packed_fingerprint()).decode(p.encode())
    assert d.y == [0.0, 0.5, 0.0] and d.has_yaw is True and d.closed is False and d.name == "test"


@pytest.mark.parametrize("text, what", [
    ("struct a { double x }", "expected"),
    ("struct a { }", "no members"),
    ("struct a { double x[n]; int32_t n; }", "no earlier integer member"),
    ("struct a { double x; double x; }", "twice"),
    ("package p; struct a { int32_t n; $ }", "unexpected character"),
    ("", "no struct"),
    ("struct a { const string S = 1; double x; }", "constant of type"),
])
def test_bad_schemas_are_refused_naming_the_problem(text, what):
    with pytest.raises(SchemaError, match=what):
        parse(text)


def test_limits_bound_schemas_and_messages():
    with pytest.raises(LimitExceeded, match="array_length"):
        parse("struct a { double x[2000][2000]; }")
    reg = LcmTypeRegistry(Limits(array_length=100, string_bytes=8))
    reg.add_quadpath_types()
    t = reg.lookup(msgs.path_t._get_packed_fingerprint())
    p = msgs.path_t()
    p.num_points = 101
    p.x = p.y = p.z = p.yaw = [0.0] * 101
    p.name = ""
    with pytest.raises(LimitExceeded, match="array_length"):
        t.decode(p.encode())
    p.num_points, p.x, p.y, p.z, p.yaw, p.name = 1, [0.0], [0.0], [0.0], [0.0], "a" * 9
    with pytest.raises(LimitExceeded, match="string_bytes"):
        t.decode(p.encode())


def test_lengths_are_checked_against_the_message():
    reg = LcmTypeRegistry()
    reg.add_quadpath_types()
    t = reg.lookup(msgs.path_t._get_packed_fingerprint())
    p = msgs.path_t()
    p.num_points, p.x, p.y, p.z, p.yaw, p.name = 2, [0.0] * 2, [0.0] * 2, [0.0] * 2, [0.0] * 2, "x"
    data = bytearray(p.encode())
    data[16:20] = (2**31 - 1).to_bytes(4, "big")  # num_points near 2^31, the node's overflow case
    with pytest.raises((ValueError, LimitExceeded)):
        t.decode(bytes(data))
    data[16:20] = (-5 & 0xFFFFFFFF).to_bytes(4, "big")
    with pytest.raises(ValueError, match="negative"):
        t.decode(bytes(data))
    with pytest.raises(ValueError, match="more bytes needed"):
        t.decode(p.encode()[:30])


def test_comments_are_skipped_whatever_they_hold():
    text = SCHEMA.replace("struct point_t", '/// """\n/// __import__("os").system("x")\n/* """ */ struct point_t')
    reg = LcmTypeRegistry()
    reg.add_source(SCHEMA)
    other = LcmTypeRegistry()
    other.add_source(text)
    assert {t.fingerprint for t in reg.types()} == {t.fingerprint for t in other.types()}


def test_a_nested_type_from_another_source_is_resolved_when_it_arrives():
    reg = LcmTypeRegistry()
    assert reg.add_source("package b; struct outer { a.inner i; }") == []  # a.inner not known yet
    added = reg.add_source("package a; struct inner { int8_t v; }")
    assert {t.name for t in added} == {"a.inner", "b.outer"}


def test_fan_out_and_wide_structs_cost_one_step_per_member():
    """Issue 21: a struct of 10,000 members sized by earlier ones parses with a lookup per size (not a scan of
    the members before it); types that fan out (t0 holds ten t1, ..., t8 an empty array: 10^8 paths) get
    their fingerprint at once, and a message of them (8 bytes) is refused after a bounded number of structs."""
    wide = "struct s { " + " ".join(f"int32_t n{i};" for i in range(5000)) + " " + \
        " ".join(f"double a{i}[n{i}];" for i in range(5000)) + " }"
    (st,) = parse(wide)
    assert len(st.members) == 10_000 and st.members[-1].dims == ["n4999"]
    fan = "package fan;\n" + "\n".join(f"struct t{k} {{ " + " ".join(f"t{k + 1} m{i};" for i in range(10)) + " }"
                                       for k in range(8)) + "\nstruct t8 { int8_t x[0]; }\n"
    reg = LcmTypeRegistry()
    reg.add_source(fan)
    t0 = next(t for t in reg.types() if t.name == "fan.t0")
    assert len(reg) == 9
    with pytest.raises(ValueError, match="fans out"):
        t0.decode(t0.fingerprint)
    t8 = next(t for t in reg.types() if t.name == "fan.t8")
    assert t8.decode(t8.fingerprint).x == []
