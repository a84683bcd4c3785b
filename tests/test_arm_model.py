"""Arm models: YAML loading, the Interbotix <-> DH relation, FK at zero against M."""

import numpy as np
import pytest

from shiplift_cli.arm import fk, load_arm
from shiplift_cli.errors import FileFormatError

M = {"wx250s": (0.458325, 0.0, 0.36065), "vx300": (0.536494, 0.0, 0.42705)}


@pytest.mark.parametrize("name", ["wx250s", "vx300"])
def test_fk_at_zero_is_interbotix_home_M(name):
    m = load_arm(name)
    H = fk(m, np.zeros(m.dof))
    np.testing.assert_allclose(H[:3, 3], M[name], atol=1e-12)
    np.testing.assert_allclose(H[:3, :3], np.eye(3), atol=1e-12)


def test_models_carry_the_issue_numbers_and_sign_map():
    wx, vx = load_arm("wx250s"), load_arm("vx300")
    assert wx.joint_names == ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle",
                              "wrist_rotate")
    assert vx.joint_names == ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")
    np.testing.assert_array_equal(wx.sign, [1, -1, -1, 1, -1, 1])
    np.testing.assert_array_equal(vx.sign, [1, -1, -1, -1, 1])
    p = wx.params
    assert abs(p["d1"] - 0.11065) < 1e-12 and abs(p["a2"] - 0.254902) < 1e-6
    assert abs(p["phi"] - 0.196434) < 1e-6 and p["d4"] == 0.25 and abs(p["dg"] - 0.158575) < 1e-12
    p = vx.params
    assert abs(p["a2"] - 0.305853) < 1e-6 and abs(p["phi"] - 0.195953) < 1e-6
    assert abs(p["dg"] - 0.176944) < 1e-12
    np.testing.assert_allclose(wx.q_min[[1, 2, 4]], [-1.88496, -2.14675, -1.74533])
    np.testing.assert_allclose(vx.q_max[[1, 2, 3]], [1.25664, 1.60570, 2.23402])
    np.testing.assert_allclose(wx.qd_max, np.pi)
    assert "mr_descriptions" in open_source(wx)
    with pytest.raises(ValueError):
        wx.q_min[0] = 0.0  # arrays are read-only


def open_source(m):
    from importlib import resources

    return resources.files("shiplift_cli.calib").joinpath("arms", f"{m.name}.yaml").read_text()


def test_user_yaml_path(tmp_path):
    text = open_source(load_arm("wx250s")).replace("name: wx250s", "name: mine")
    p = tmp_path / "mine.yaml"
    p.write_text(text)
    m = load_arm(p)
    assert m.name == "mine" and m.source == str(p)
    np.testing.assert_allclose(fk(m, np.zeros(6))[:3, 3], M["wx250s"], atol=1e-12)


@pytest.mark.parametrize("text,msg", [
    ("name: x\n", "missing key"),
    (": : :", "not valid YAML"),
    ("name: x\njoint_names: [a]\nlinks: [{d: __import__}]\nq_min: [0]\nq_max: [1]\n",
     "unknown name"),
])
def test_bad_yaml_is_a_file_format_error(tmp_path, text, msg):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(FileFormatError, match=msg):
        load_arm(p)


def test_unknown_model_name():
    with pytest.raises(FileFormatError, match="unknown arm model"):
        load_arm("px100")


def test_shipped_models_are_shared_objects():
    assert load_arm("wx250s") is load_arm("WX250S")


def test_docstring_examples_run():
    import doctest

    import shiplift_cli.arm as arm_pkg
    from shiplift_cli.arm import _kinematics

    for mod in (arm_pkg, _kinematics):
        assert doctest.testmod(mod).failed == 0


# ---- each bad arm model and the line its author reads (issue 31: these had no test)

def _wx_doc():
    from importlib import resources

    from shiplift_cli.io import parse_yaml

    text = resources.files("shiplift_cli.calib").joinpath("arms/wx250s.yaml").read_text()
    return parse_yaml(text, "wx250s.yaml")


def _set(doc, key, value, link=None):
    d = {k: (list(v) if isinstance(v, list) else v) for k, v in doc.items()}
    if link is None:
        d[key] = value
    else:
        d["links"] = [dict(x) for x in d["links"]]
        d["links"][link][key] = value
    return d


def _drop(doc, key):
    return {k: v for k, v in doc.items() if k != key}


BAD_ARMS = [
    (lambda d: [1], r"^m\.yaml: expected a YAML mapping with name, joint_names, links$"),
    (lambda d: _set(d, "tooll", {}), r"^m\.yaml: unknown key 'tooll'; did you mean 'tool'\?$"),
    (lambda d: _drop(d, "q_max"), r"^m\.yaml: missing key 'q_max'$"),
    (lambda d: _drop(d, "links") | {"links": "none"}, r"^m\.yaml: 6 joint_names but no links$"),
    (lambda d: _set(d, "links", d["links"][:5]), r"^m\.yaml: 6 joint_names but 5 links$"),
    (lambda d: _set(d, "links", [7] + d["links"][1:]), r"^m\.yaml: links\[0\] must be a mapping$"),
    (lambda d: _set(d, "dd", 0.1, link=2), r"^m\.yaml: links\[2\]: unknown key 'dd'; did you "
     r"mean 'd'\?$"),
    (lambda d: _set(d, "a", True, link=1), r"^m\.yaml: links\[1\]\.a: expected a number, got "
     r"True$"),
    (lambda d: _set(d, "a", [1], link=1), r"^m\.yaml: links\[1\]\.a: expected a number or "
     r"expression, got \[1\]$"),
    (lambda d: _set(d, "d", "L9 + 1", link=0), r"^m\.yaml: links\[0\]\.d: unknown name 'L9' in "
     r"'L9 \+ 1'$"),
    (lambda d: _set(d, "d", "open('x')", link=0), r"^m\.yaml: links\[0\]\.d: unsupported "
     r"expression \"open\('x'\)\"$"),
    (lambda d: _set(d, "d", "1 +", link=0), r"^m\.yaml: links\[0\]\.d: cannot parse '1 \+'$"),
    (lambda d: _set(d, "d", "1 / 0", link=0), r"^m\.yaml: links\[0\]\.d: '1 / 0': float "
     r"division by zero$"),
    (lambda d: _set(d, "q_min", [0] * 5), r"^m\.yaml: q_min needs a list of 6 values$"),
    (lambda d: _set(d, "qd_max", "fast"), r"^m\.yaml: qd_max needs a list of 6 values$"),
    (lambda d: _set(d, "tool", {"rpy_deg": [0, 0]}), r"^m\.yaml: tool\.rpy_deg: expected a list "
     r"of 3 numbers, got 2 values$"),
    (lambda d: _set(d, "tool", {"xyz": "here"}), r"^m\.yaml: tool\.xyz: expected a list of 3 "
     r"numbers, got 'here'$"),
    (lambda d: _set(d, "tool", {"rpy": [0, 0, 0]}), r"^m\.yaml: tool: unknown key 'rpy'; did you "
     r"mean 'rpy_deg'\?$"),
    (lambda d: _set(d, "tool", [0, 0, 0]), r"^m\.yaml: tool: write a pose as \{xyz: \[x, y, z\], "
     r"rpy_deg: \[roll, pitch, yaw\]\} \(metres, degrees\); got \[0, 0, 0\] \(a list is the old "
     r"notation: name each part\)$"),
    (lambda d: _set(d, "tool_rpy", [0, "-pi/2", 0]), r"^m\.yaml: tool_rpy and tool_xyz are now "
     r"one pose, tool: \{xyz: .*; e\.g\. tool: \{rpy_deg: \[0, -90, 0\]\}$"),
    (lambda d: _set(d, "sign", 2, link=3), r"^m\.yaml: arm model wx250s: sign entries must be "
     r"\+1 or -1$"),
    (lambda d: _set(d, "q_min", d["q_max"]), r"^m\.yaml: arm model wx250s: q_min >= q_max for "
     r"joint waist$"),
]


@pytest.mark.parametrize("make, match", BAD_ARMS)
def test_each_bad_arm_model_says_what_to_fix(make, match):
    from shiplift_cli.arm._model import _model_from_dict

    with pytest.raises(FileFormatError, match=match):
        _model_from_dict(make(_wx_doc()), "m.yaml")


def test_arm_model_defaults_are_documented():
    from shiplift_cli.arm._model import _model_from_dict

    doc = _wx_doc()
    bare = {k: v for k, v in doc.items() if k not in ("qd_max", "q_home", "tool", "description")}
    bare["links"] = [{k: v for k, v in x.items() if k != "sign"} for x in doc["links"]]
    m = _model_from_dict(bare, "m.yaml")
    np.testing.assert_array_equal(m.qd_max, np.full(6, np.pi))
    np.testing.assert_array_equal(m.q_home, np.zeros(6))
    np.testing.assert_array_equal(m.sign, np.ones(6))
    np.testing.assert_array_equal(m.tool, np.eye(4))
    assert m.description == "" and m.source == "m.yaml"
    assert m.params == _model_from_dict(doc, "m.yaml").params


def test_arm_tool_is_one_pose_in_degrees_with_expressions():
    """``tool`` is the config files' one pose notation (issue 29): the shipped Ry(-90 deg) is the
    hand-written matrix, and each number may be an expression over the parameters."""
    from shiplift_cli.arm._model import _model_from_dict

    Ry_m90 = np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float)
    np.testing.assert_allclose(_model_from_dict(_wx_doc(), "m.yaml").tool[:3, :3], Ry_m90,
                               atol=1e-16)
    doc = _set(_wx_doc(), "tool", {"xyz": ["dg / 2", 0, "-d1"], "rpy_deg": [0, 0, "45 + 45"]})
    m = _model_from_dict(doc, "m.yaml")
    Rz90 = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float)
    np.testing.assert_allclose(m.tool[:3, :3], Rz90, atol=1e-16)
    np.testing.assert_allclose(m.tool[:3, 3], [0.158575 / 2, 0, -0.11065], atol=1e-15)
