"""The one pose notation of the config files (issue 29, build 4): ``{xyz, rpy_deg}`` read by
``io.config_pose`` against scipy's ZYX Euler (a second implementation), and every shipped file
that holds a pose reads it the same way."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from shiplift_cli.errors import FileFormatError
from shiplift_cli.io import config_pose
from shiplift_cli.spatial import H_from_eta

angle = st.floats(-179.0, 179.0)
coord = st.floats(-5.0, 5.0)


@settings(max_examples=60, deadline=None)
@given(st.tuples(coord, coord, coord), st.tuples(angle, st.floats(-89.0, 89.0), angle))
def test_pose_is_zyx_roll_pitch_yaw_in_degrees(xyz, rpy_deg):
    H = H_from_eta(config_pose({"xyz": list(xyz), "rpy_deg": list(rpy_deg)}, "f.yaml: p"))
    r, p, y = rpy_deg
    R = Rotation.from_euler("ZYX", [y, p, r], degrees=True).as_matrix()
    np.testing.assert_allclose(H[:3, :3], R, atol=1e-14)
    np.testing.assert_array_equal(H[:3, 3], xyz)


def test_pose_defaults_and_exact_right_angles():
    assert config_pose({}, "p") == (0, 0, 0, 0, 0, 0)
    eta = config_pose({"rpy_deg": [0, -90, 180]}, "p")
    assert eta[4] == -math.pi / 2 and eta[5] == math.pi  # the shipped tools and poses, exactly


@pytest.mark.parametrize("value, kw, match", [
    ([1, 2, 3], {}, r"^f: p: write a pose as \{xyz: .*; got \[1, 2, 3\] \(a list is the old "),
    ({"xyz": [1, 2, 3], "yaw_deg": 9}, {}, r"^f: p: unknown key 'yaw_deg'; did you mean "
     r"'rpy_deg'\?$"),
    ({"xyz": [1, 2]}, {}, r"^f: p\.xyz: expected a list of 3 numbers, got 2 values$"),
    ({"rpy_deg": [0, 0, ".nan"]}, {}, r"^f: p\.rpy_deg\[2\]: expected a finite number"),
    ({"rpy_deg": [0, 1, 0]}, {"upright": True}, r"^f: p: an upright pose turns about z only"),
    ({"xyz": [0, 0, 0.1]}, {"upright": True}, None),
    ({"xyz": [0, 0, 0.1]}, {"on_floor": True}, r"^f: p: a pose on the floor has z = 0"),
])
def test_bad_pose_says_what_to_write(value, kw, match):
    if match is None:
        assert config_pose(value, "f: p", **kw)[2] == 0.1
        return
    with pytest.raises(FileFormatError, match=match):
        config_pose(value, "f: p", **kw)


def test_shipped_poses_read_as_before():
    """The shipped files' poses, written in degrees now, are the radian values they had."""
    from shiplift_cli.control.compensation import load_rig
    from shiplift_cli.demo.run import load_scenario
    from shiplift_cli.nav import load_uiabot

    bot = load_uiabot()
    np.testing.assert_array_equal(bot.H_base_camera, H_from_eta([0.20, 0, 0.38, 0, 0.60, 0]))
    np.testing.assert_array_equal(bot.H_base_slots[2], H_from_eta([-0.17, -0.06, 0.20, 0, 0, 0]))
    sc = load_scenario()
    assert (sc.start.x, sc.start.y, sc.start.yaw) == (7.0, 4.8, math.pi)
    assert sc.drop_targets[1].yaw == math.radians(90)
    assert sc.dock_camera == (6.8, 0.95, 0.62, 0.0, math.radians(60), math.radians(90))
    rig = load_rig()
    np.testing.assert_array_equal(rig.H_t_slot, H_from_eta([0, 0.42, 0.0146, 0, 0,
                                                             math.radians(90)]))


@settings(max_examples=40, deadline=None)
@given(st.floats(0.1, 3.0), st.floats(-80, 80), angle, angle)
def test_a_fixed_camera_pose_is_its_camera_link(z, tilt_deg, yaw_deg, roll_deg):
    """demo.yaml's dock_camera is camera_link (x forward) like uiabot.yaml's base_to_camera:
    ``look_down_pose`` of its (roll, pitch = tilt, yaw) is that link turned to the optical frame."""
    from shiplift_cli.nav._robot import R_CAMERA_LINK_OPTICAL
    from shiplift_cli.vision import look_down_pose

    eta = config_pose({"xyz": [1.0, 2.0, z], "rpy_deg": [roll_deg, tilt_deg, yaw_deg]}, "p")
    H_link_optical = np.eye(4)
    H_link_optical[:3, :3] = R_CAMERA_LINK_OPTICAL
    want = H_from_eta(eta) @ H_link_optical
    got = look_down_pose(z, eta[4], eta[5], eta[3], xy=[1.0, 2.0])
    np.testing.assert_allclose(got, want, atol=1e-12)
