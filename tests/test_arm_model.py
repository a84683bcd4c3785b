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
