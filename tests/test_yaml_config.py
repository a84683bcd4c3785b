"""The one YAML loader and the schema checks every config file uses (``io._yaml``): YAML 1.2
numbers against Python's own float(), the messages a user sees for each mistake, and the merge
of a partial override, as properties over random inputs where they can be."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.errors import FileFormatError, InputError
from shiplift_cli.io import check_keys, config_number, config_vector, merge_config, parse_yaml, read_yaml
from shiplift_cli.io._yaml import read_override


@given(x=st.floats(allow_nan=False, allow_infinity=False),
       style=st.sampled_from(["{:e}", "{:E}", "{!r}", "{:.3e}", "{:+e}"]))
@settings(max_examples=150, deadline=None)
def test_floats_read_as_python_reads_them(x, style):
    text = style.format(x)
    got = parse_yaml(f"v: {text}\n", "x.yaml")["v"]
    assert isinstance(got, float) and got == float(text), text


@pytest.mark.parametrize("text,value", [
    ("1.0e6", 1.0e6), ("1e-3", 1e-3), ("-2E+2", -200.0), (".5", 0.5), ("-.5e1", -5.0),
    ("1_000.5", 1000.5), ("3.", 3.0), ("+1.5", 1.5), (".inf", math.inf), ("-.Inf", -math.inf),
    ("+.INF", math.inf)])
def test_yaml_12_floats(text, value):
    assert parse_yaml(f"v: {text}", "x")["v"] == value


@pytest.mark.parametrize("text,value", [
    ("12", 12), ("'1e3'", "1e3"), ("1e3x", "1e3x"), ("e3", "e3"), ("1.2.3", "1.2.3"),
    ("true", True), ("~", None), ("0x10", 16)])
def test_other_scalars_stay_what_yaml_says(text, value):
    got = parse_yaml(f"v: {text}", "x")["v"]
    assert got == value and type(got) is type(value)


def test_nan_reads_as_nan():
    for text in (".nan", ".NaN", ".NAN"):
        assert math.isnan(parse_yaml(f"v: {text}", "x")["v"])


def test_the_loader_is_safe_and_shared():
    with pytest.raises(FileFormatError, match=r"x.yaml: not valid YAML at line 1 \(.*python"):
        parse_yaml("v: !!python/object/apply:os.system ['true']", "x.yaml")
    from shiplift_cli.io import _yaml

    assert _yaml._loader() is _yaml._loader()
    _yaml._LOADER = None                                 # built afresh, as in a new process
    assert parse_yaml("v: 1.0e6", "x")["v"] == 1.0e6 and _yaml._LOADER is not None
    assert parse_yaml("v: -.5", "x")["v"] == -0.5 and parse_yaml("v: +2.", "x")["v"] == 2.0
    import yaml

    assert yaml.safe_load("v: 1.0e6")["v"] == "1.0e6"   # PyYAML's own resolver is untouched


def test_malformed_yaml_names_the_line():
    with pytest.raises(FileFormatError) as e:
        parse_yaml("a: 1\nb: [1, 2\nc: 3\n", "cfg.yaml")
    assert str(e.value).startswith("cfg.yaml: not valid YAML at line ")
    assert "expected ',' or ']'" in str(e.value)
    with pytest.raises(FileFormatError, match=r"^k.yaml: not valid YAML at line 2 \(found "
                                              "character '\\\\t'"):
        parse_yaml("a: 1\n\tb: 2\n", "k.yaml")


def test_an_unreadable_character_is_named_without_a_line():
    with pytest.raises(FileFormatError) as e:
        parse_yaml("a: \x07", "c.yaml")
    assert str(e.value).startswith("c.yaml: not valid YAML (unacceptable character #x0007")


def test_read_yaml_names_what_is_wrong_with_the_file(tmp_path):
    p = tmp_path / "geo.yaml"
    with pytest.raises(FileFormatError, match=f"^{p}: no such geometry file; check the path$"):
        read_yaml(p, "geometry")
    with pytest.raises(FileFormatError, match=f"^{tmp_path}: is a folder, expected a scene YAML "
                                              "file$"):
        read_yaml(tmp_path, "scene")
    p.write_bytes("a: 1\nname: caf\u00e9\n".encode("latin-1"))
    with pytest.raises(FileFormatError, match=rf"^{p}: not UTF-8 text \(byte 0xe9 at offset 14\); "
                                              "save the arm model file as UTF-8$"):
        read_yaml(p, "arm model")
    p.write_bytes(b"\xef\xbb\xbfa: 1.0e6\n")           # a BOM (Windows editors) is fine
    assert read_yaml(p) == {"a": 1.0e6}
    p.write_text("a: [\n")
    with pytest.raises(FileFormatError, match=f"^{p}: not valid YAML"):
        read_yaml(p)
    p.chmod(0)
    import os

    if os.geteuid() != 0:                                # root reads anything
        with pytest.raises(FileFormatError, match="cannot be read"):
            read_yaml(p)


def test_an_empty_override_is_refused(tmp_path):
    p = tmp_path / "o.yaml"
    p.write_text("# nothing here\n")
    with pytest.raises(FileFormatError, match=f"^{p}: empty scenario file; give the keys to "
                                              "change, or drop the option to use the shipped one$"):
        read_override(p, "scenario")
    p.write_text("a: 0\n")
    assert read_override(p, "scenario") == {"a": 0}


def test_check_keys_names_the_nearest_key():
    valid = {"home_height", "stroke", "speed_max"}
    assert check_keys({"stroke": 1}, valid, "g") == {"stroke": 1}
    with pytest.raises(FileFormatError, match="^g: unknown key 'home_hieght'; did you mean "
                                              "'home_height'\\?$"):
        check_keys({"home_hieght": 1}, valid, "g")
    with pytest.raises(FileFormatError, match="^g: unknown key 'zzz'; valid keys: home_height, "
                                              "speed_max, stroke$"):
        check_keys({"stroke": 1, "zzz": 2}, valid, "g")
    with pytest.raises(InputError, match="^g: expected a mapping of home_height, speed_max, "
                                         "stroke; got list$"):
        check_keys([1], valid, "g", error=InputError)
    with pytest.raises(FileFormatError, match="unknown key 3; valid keys: 1, 2"):
        check_keys({3: 0}, {1, 2}, "g")


DEFAULTS = {"waves": {"hs": 4.0, "tp": 8.0, "spectrum": {"kind": "jonswap", "gamma": 3.3}},
            "seed": 0, "slots": [1, 2]}


@given(hs=st.floats(0, 10), gamma=st.floats(1, 7), seed=st.integers(0, 99))
@settings(max_examples=30, deadline=None)
def test_a_partial_override_keeps_the_other_defaults(hs, gamma, seed):
    out = merge_config(DEFAULTS, {"waves": {"hs": hs, "spectrum": {"gamma": gamma}},
                                  "seed": seed}, "scenario.yaml")
    assert out == {"waves": {"hs": hs, "tp": 8.0, "spectrum": {"kind": "jonswap",
                                                               "gamma": gamma}},
                   "seed": seed, "slots": [1, 2]}
    assert DEFAULTS["waves"]["hs"] == 4.0 and DEFAULTS["waves"]["spectrum"]["gamma"] == 3.3


def test_merge_rules():
    # a list or a scalar replaces; None for a block keeps None (the user's "off")
    assert merge_config(DEFAULTS, {"slots": [3]}, "s")["slots"] == [3]
    assert merge_config(DEFAULTS, {"waves": None}, "s")["waves"] is None
    assert merge_config(DEFAULTS, {}, "s") == DEFAULTS
    assert merge_config(DEFAULTS, {"note": "x"}, "s", extra=("note",))["note"] == "x"
    with pytest.raises(FileFormatError, match="^s: waves: spectrum: unknown key 'gama'; did you "
                                              "mean 'gamma'\\?$"):
        merge_config(DEFAULTS, {"waves": {"spectrum": {"gama": 2}}}, "s")
    with pytest.raises(FileFormatError, match="^s: unknown key 'note'"):
        merge_config(DEFAULTS, {"note": "x"}, "s")
    with pytest.raises(FileFormatError, match="^s: waves: expected a mapping of hs, spectrum, tp; "
                                              "got float$"):
        merge_config(DEFAULTS, {"waves": 3.0}, "s")


@pytest.mark.parametrize("kw,ok,bad", [
    ({}, [0, -1.5, 1e300, 7], [math.nan, math.inf, "3", True, None, [1]]),
    ({"lo": 0}, [0, 0.0, 5], [-1e-12, -1]),
    ({"lo": 0, "open_lo": True}, [1e-300, 2], [0, -1]),
    ({"hi": 1}, [1, -5], [1.0000001]),
    ({"lo": 0, "hi": 1}, [0, 0.5, 1], [-0.1, 1.1]),
    ({"lo": 0, "hi": 1, "open_lo": True}, [0.5, 1], [0]),
    ({"integer": True}, [3, 3.0, -2], [2.5, math.inf]),
])
def test_config_number_ranges(kw, ok, bad):
    for v in ok:
        got = config_number(v, "k", **kw)
        assert got == v and type(got) is (int if kw.get("integer") else float)
    for v in bad:
        with pytest.raises(FileFormatError, match=r"^k: expected a "):
            config_number(v, "k", **kw)


@pytest.mark.parametrize("kw,words", [
    ({}, "k: expected a finite number, got 'x'"),
    ({"lo": 0}, "k: expected a finite number >= 0, got 'x'"),
    ({"lo": 0, "open_lo": True}, "k: expected a finite number > 0, got 'x'"),
    ({"hi": 2.5}, "k: expected a finite number <= 2.5, got 'x'"),
    ({"lo": 0, "hi": 1}, "k: expected a finite number in [0, 1], got 'x'"),
    ({"lo": 0, "hi": 1, "open_lo": True}, "k: expected a finite number in (0, 1], got 'x'"),
    ({"integer": True, "lo": 1}, "k: expected a whole number >= 1, got 'x'"),
])
def test_config_number_says_the_range(kw, words):
    with pytest.raises(FileFormatError) as e:
        config_number("x", "k", **kw)
    assert str(e.value) == words


def test_config_vector_lengths_and_items():
    assert config_vector([1, 2.5, 3], "v", 3) == [1.0, 2.5, 3.0]
    assert config_vector((1,), "v") == [1.0]
    assert config_vector([1, 2, 3, 4], "v", min_len=2) == [1.0, 2.0, 3.0, 4.0]
    for value, n, min_len, words in [
        ([1, 2], 3, 1, "v: expected a list of 3 numbers, got 2 values"),
        ([], None, 1, "v: expected a list of at least 1 numbers, got 0 values"),
        ([1], None, 2, "v: expected a list of at least 2 numbers, got 1 values"),
        ("1 2 3", 3, 1, "v: expected a list of 3 numbers, got '1 2 3'"),
        ([1, "two", 3], 3, 1, "v[1]: expected a finite number, got 'two'"),
        ([1, 2, math.nan], 3, 1, "v[2]: expected a finite number, got nan"),
    ]:
        with pytest.raises(FileFormatError) as e:
            config_vector(value, "v", n, min_len=min_len)
        assert str(e.value) == words


def test_read_errors_name_the_file_kind(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(FileFormatError, match=r"f/g.yaml: cannot be read \(Not a directory\)$"):
        read_yaml(tmp_path / "f" / "g.yaml")
    with pytest.raises(FileFormatError, match="no such scenario file; check the path"):
        read_override(tmp_path / "none.yaml", "scenario")


def test_config_pose_notation_messages():
    from shiplift_cli.io import POSE_NOTATION, config_pose

    with pytest.raises(FileFormatError) as e:
        config_pose("up", "dock")
    assert str(e.value) == f"dock: write a pose as {POSE_NOTATION}; got 'up'"
    with pytest.raises(FileFormatError, match=r"a list is the old notation: name each part\)$"):
        config_pose([1, 2, 3], "dock")
    with pytest.raises(FileFormatError, match=r"^dock.rpy_deg: expected a list of 3 numbers, got "
                                              "2 values$"):
        config_pose({"rpy_deg": [1, 2]}, "dock")
    with pytest.raises(FileFormatError, match="an upright pose turns about z only"):
        config_pose({"rpy_deg": [5, 0, 0]}, "dock", upright=True)
    with pytest.raises(FileFormatError, match="an upright pose turns about z only"):
        config_pose({"rpy_deg": [0, 5, 0]}, "dock", on_floor=True)


def test_a_key_given_twice_is_an_error_and_merge_keys_still_work():
    from shiplift_cli.errors import FileFormatError
    from shiplift_cli.io import parse_yaml

    with pytest.raises(FileFormatError, match=r"x.yaml: not valid YAML at line 3 \(the key "
                                              r"'a' is given twice \(first at line 1\)\)"):
        parse_yaml("a: 1\nb: 2\na: 3\n", "x.yaml")
    with pytest.raises(FileFormatError, match="'c' is given twice"):
        parse_yaml("b: {c: 2, c: 3}\n", "x.yaml")
    # YAML's merge key, then a key that overrides what it merged: not a duplicate
    d = parse_yaml("base: &b {kp: 5, tau: 1}\ncontrol: {<<: *b, kp: 7}\n", "x.yaml")
    assert d["control"] == {"kp": 7, "tau": 1}


def test_merge_refuses_a_value_of_another_kind():
    from shiplift_cli.errors import FileFormatError
    from shiplift_cli.io import merge_config

    base = {"control": {"kp": 5}, "obstacles": [1], "map": "port", "n": 2, "on": True}
    for key, bad, kind in (("obstacles", 5, "a list"), ("map", 5, "text"), ("n", "two", "a number"),
                           ("on", 1, "true or false")):
        with pytest.raises(FileFormatError, match=f"s.yaml: {key}: expected {kind}"):
            merge_config(base, {key: bad}, "s.yaml")
    assert merge_config(base, {"n": 2.5, "obstacles": None}, "s.yaml")["n"] == 2.5
