"""Servo layouts (calib/dynamixel) and the ticks <-> radians maps with the sign map."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.errors import FileFormatError, InputError
from shiplift_cli.hw.dynamixel.config import (
    JointLimits,
    as_joint_limits,
    limits_from_config,
    load_dxl_config,
    rad_from_ticks,
    rad_s_from_units,
    ticks_from_rad,
    units_from_rad_s,
)


def test_layouts_match_the_interbotix_facts():
    wx = load_dxl_config("wx250s")
    assert wx.names == ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle",
                        "wrist_rotate")
    assert wx.all_ids == tuple(range(1, 10))
    assert {j.name: (j.tick_min, j.tick_max) for j in wx.joints if j.tick_min} == {
        "shoulder": (819, 3345), "elbow": (648, 3094), "wrist_angle": (910, 3447)}
    assert [(s.dxl_id, s.master) for s in wx.shadows] == [(3, 2), (5, 4)]
    assert wx.servo_model(8) == wx.servo_model(9) == "XL430-W250"
    assert wx.gripper.mode == "pwm" and wx.arm_mode == "velocity"
    vx = load_dxl_config("vx300")
    assert vx.names == ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")
    assert vx.joints[1].tick_min == 841 and vx.joints[1].tick_max == 2867
    assert vx.servo_model(1) == "XM540-W270" and vx.servo_model(7) == "XM430-W350"
    assert vx.arm_mode == "position"


def test_tick_limits_follow_the_urdf_limits():
    # every published tick limit is floor(2048 + q 4096 / 2 pi) of the URDF limit
    for model in ("wx250s", "vx300"):
        for j in load_dxl_config(model).joints:
            if j.tick_min > 0:
                assert j.tick_min == math.floor(2048 + j.q_min * 4096 / (2 * math.pi))
                assert j.tick_max == math.floor(2048 + j.q_max * 4096 / (2 * math.pi))


def test_limits_are_the_tighter_of_urdf_and_firmware():
    cfg = load_dxl_config("wx250s")
    lim = limits_from_config(cfg)
    assert np.allclose(lim.qd_max, math.pi, atol=1e-5)
    sign, offset, tmin, tmax = cfg.arrays()
    assert np.all(ticks_from_rad(lim.q_max, sign, offset) <= tmax)
    assert np.all(ticks_from_rad(lim.q_min, sign, offset) >= tmin)


def test_duck_typed_limits_like_the_arm_model():
    cfg = load_dxl_config("vx300")

    class ArmModelLike:  # shiplift_cli.arm.ArmModel's fields
        joint_names = cfg.names
        q_min = np.full(5, -1.0)
        q_max = np.full(5, 1.0)
        qd_max = np.full(5, 1.5)

    lim = as_joint_limits(ArmModelLike(), cfg)
    assert np.all(lim.q_max == 1.0) and np.all(lim.qd_max == 1.5)
    with pytest.raises(InputError, match="joint limits are for"):
        as_joint_limits(JointLimits(("a",) * 5, lim.q_min, lim.q_max, lim.qd_max), cfg)


def test_bad_layout_names_the_field(tmp_path):
    p = tmp_path / "arm.yaml"
    p.write_text("joints:\n  - {name: a, id: 1, servo: XM999, q_min: -1, q_max: 1}\n")
    with pytest.raises(FileFormatError, match="unknown servo 'XM999'"):
        load_dxl_config(p)
    with pytest.raises(FileFormatError, match="no Dynamixel layout for 'px100'"):
        load_dxl_config("px100")


def test_known_values():
    assert rad_from_ticks(2048) == 0
    assert rad_from_ticks(3072) == pytest.approx(math.pi / 2)
    assert rad_from_ticks(3072, sign=-1, offset=0.1) == pytest.approx(0.1 - math.pi / 2)
    assert units_from_rad_s(math.pi) == 131  # the firmware Velocity_Limit
    assert rad_s_from_units(1) == pytest.approx(0.229 * 2 * math.pi / 60)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 4095), st.sampled_from([1, -1]), st.floats(-0.5, 0.5))
def test_ticks_radians_ticks_exact(t, sign, offset):
    assert int(ticks_from_rad(rad_from_ticks(t, sign, offset), sign, offset)) == t


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
       st.lists(st.sampled_from([1, -1]), min_size=6, max_size=6),
       st.lists(st.floats(-0.1, 0.1), min_size=6, max_size=6))
def test_radians_ticks_radians_within_half_a_tick(q, sign, offset):
    q, sign, offset = np.array(q), np.array(sign), np.array(offset)
    t = ticks_from_rad(q, sign, offset)
    back = rad_from_ticks(t, sign, offset)
    assert np.all(np.abs(back - q) <= math.pi / 4096 + 1e-12)
    # the sign map mirrors about 2048 ticks
    assert np.all(ticks_from_rad(q, -sign, offset) - 2048 == -(t - 2048))


@settings(max_examples=100, deadline=None)
@given(st.integers(-131, 131), st.sampled_from([1, -1]))
def test_velocity_units_round_trip(u, sign):
    assert int(units_from_rad_s(rad_s_from_units(u, sign), sign)) == u
