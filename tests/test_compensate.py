"""Motion compensation on the simulated ship (Fig. 12): physics-level checks and the CLI."""

import math

import numpy as np
import pytest
from conftest import run_cli

from shiplift_cli.control.compensation import load_rig, simulate
from shiplift_cli.io import Trajectory, iter_mcap
from shiplift_cli.waves import SeaState, discretize, synthesize


@pytest.fixture(scope="module")
def rig():
    return load_rig()


@pytest.fixture(scope="module")
def waves():
    """The paper's case: JONSWAP Hs 4 m, Tp 8 s, heading 25 deg, translations x 1e-2."""
    comp = discretize(SeaState("jonswap", 4.0, 8.0), 200, seed=0)
    m = synthesize(comp, 1501, 100.0, heading=math.radians(25), scale_xyz=1e-2)
    return Trajectory(m.t, m.pose, m.twist)


@pytest.fixture(scope="module")
def hold_runs(rig, waves):
    return {m: simulate(rig, waves, m, "hold", 10.0, seed=1) for m in ("none", "feedback", "full")}


def test_still_platform_all_modes_agree(rig):
    runs = [simulate(rig, None, m, "hold", 2.0, seed=0) for m in ("none", "feedback", "full")]
    for r in runs[1:]:  # they differ only by the leg-feedback noise seen through the FK
        np.testing.assert_allclose(r.H_n_g[:, :3, 3], runs[0].H_n_g[:, :3, 3], atol=5e-4)
        assert abs(r.summary.rms_pos_mm - runs[0].summary.rms_pos_mm) < 0.3
    assert runs[0].summary.rms_pos_mm < 0.5


def test_full_beats_feedback_beats_none(hold_runs):
    e = {m: r.summary.rms_pos_mm for m, r in hold_runs.items()}
    assert e["full"] < e["feedback"] < e["none"]
    assert e["full"] <= 2.0
    assert e["full"] <= 0.05 * e["none"]
    assert e["full"] * 5 <= e["feedback"]


def test_truth_is_consistent(hold_runs, rig):
    """The recorded gripper pose is the FK chain of the recorded true joints and platform."""
    from shiplift_cli.arm import fk
    from shiplift_cli.spatial import H_inv, eta_from_H
    from shiplift_cli.stewart import leg_lengths

    r = hold_runs["full"]
    i = 500
    H = r.H_n_t[i] @ rig.H_t_0 @ fk(rig.arm, r.q[i])
    np.testing.assert_allclose(r.H_n_g[i], H, atol=1e-12)
    eta_b = eta_from_H(H_inv(rig.H_n_b) @ r.H_n_t[i])
    np.testing.assert_allclose(leg_lengths(rig.geom, eta_b), r.legs[i], atol=1e-9)


def test_joint_speeds_within_limits(hold_runs, rig):
    for r in hold_runs.values():
        assert np.all(np.abs(r.qd) <= rig.arm.qd_max + 1e-9)


def test_pick_and_place_succeeds_with_full(rig, waves):
    r = simulate(rig, waves, "full", "pick-place", seed=3)
    assert r.summary.grasp.success and r.summary.success
    # the brick ends on the deck slot and rides with the ship
    from shiplift_cli.spatial import H_inv

    H_t_brick = H_inv(r.H_n_t[-1]) @ r.H_n_brick[-1]
    assert np.linalg.norm(H_t_brick[:3, 3] - rig.H_t_slot[:3, 3]) < 0.005


def test_pick_fails_without_compensation(rig, waves):
    r = simulate(rig, waves, "none", "pick-place", seed=3)
    assert not r.summary.grasp.success and not r.summary.success


def test_target_out_of_reach_stops_the_arm(tmp_path, waves):
    """A brick at the edge of reach leaves it as the ship rolls: a clear stop, no jump."""
    from importlib import resources

    text = resources.files("shiplift_cli.calib").joinpath("ship.yaml").read_text()
    far = tmp_path / "far.yaml"
    far.write_text(text.replace("xyz: [0.45, 0.0, 0.0146]", "xyz: [0.74, 0.0, 0.0146]"))
    r = simulate(load_rig(far), waves, "full", "hold", 10.0)
    assert "arm stopped" in r.summary.stopped
    assert np.max(np.abs(np.diff(r.q, axis=0))) < 0.1  # no jump before the stop
    out = tmp_path / "far.mcap"
    cli = run_cli("compensate", "--scene", far, "-o", out)
    assert cli.code == 2 and "arm stopped" in cli.stderr and not out.exists()


def test_cli_writes_recording_and_plot(tmp_path):
    out, fig = tmp_path / "run.mcap", tmp_path / "err.png"
    r = run_cli("compensate", "--duration", 3, "-o", out, "--plot", fig)
    assert r.code == 0, r.stderr
    assert "RMS pos" in r.out and "[mm]" in r.out and "feedback" in r.out
    assert fig.stat().st_size > 10_000
    topics = {}
    for m in iter_mcap(out):
        topics.setdefault(m.topic, m.msg)
    assert {"/tf", "/tf_static", "/wx250s/joint_states", "/stewart/joint_states",
            "/gripper/error", "/gripper/target"} <= set(topics)
    assert list(topics["/wx250s/joint_states"].name)[:3] == ["waist", "shoulder", "elbow"]
    frames = {t.child_frame_id for t in topics["/tf"].transforms}
    assert {"t", "wx250s/ee_gripper_link", "brick", "gripper_target"} <= frames


@pytest.mark.parametrize("args,needle", [(["--mode", "best"], "--mode"),
                                         (["--task", "dance"], "--task"),
                                         (["--duration", "0"], "--duration"),
                                         (["-o", "x.npz"], "-o")])
def test_cli_bad_input(tmp_path, args, needle):
    r = run_cli("compensate", *args)
    assert r.code == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("x, y, yaw_deg, slot", [(0.51, -0.15, 0.4, (-0.07, 0.42, 90)),
                                                 (0.52, -0.13, 2.0, (-0.07, 0.42, 90)),
                                                 (0.51, 0.15, 5.0, (0.07, 0.42, 90))])
def test_carry_to_a_slot_beside_the_arm_is_smooth(rig, waves, x, y, yaw_deg, slot):
    """The long ship-frame moves are joint cubics: no wrist branch flip on the way to a slot
    beside the arm. The first two cases stopped with a 3.5 rad wrist_angle jump when the carry
    was a straight line (its chord passes 0.25 m from the base); here: success, each joint
    moving one way, the slot reached."""
    import dataclasses

    from shiplift_cli.arm import fk
    from shiplift_cli.demo.run import H_planar

    rig_k = dataclasses.replace(rig, H_n_brick=H_planar(x, y, math.radians(yaw_deg), 0.0146),
                                H_t_slot=H_planar(slot[0], slot[1], math.radians(slot[2]), 0.0146))
    r = simulate(rig_k, waves, "full", "pick-place", seed=1)
    assert not r.summary.stopped and r.summary.success, r.summary
    carry = r.phase == r.segment_names.index("carry")
    q = r.q[carry]
    # each joint moves one way (a cubic from start to goal, followed with lag): no reversal
    # larger than the tracking noise
    d = np.diff(q, axis=0)
    back = np.where(d.sum(axis=0) >= 0, -np.minimum(d, 0).sum(axis=0), np.maximum(d, 0).sum(axis=0))
    assert np.all(back < 0.02), back
    # at the end of the carry the gripper is above the slot in the ship frame
    H_t_g = rig.H_t_0 @ fk(rig.arm, r.q[np.flatnonzero(carry)[-1]])
    above = rig_k.H_t_slot @ rig.H_brick_g
    assert np.linalg.norm(H_t_g[:3, 3] - above[:3, 3] - [0, 0, rig.lift]) < 0.01



def test_the_simulated_plant_is_deterministic_and_its_record_consistent(waves):
    """In place of a snapshot of sums of the loop's own earlier output: the same seed gives the
    same run bit for bit, another seed other sensor noise; every sample of the record is the
    FK chain of the recorded truth (arm FK, Stewart IK of the tool pose, the error it scores);
    and the pick and place meets the paper's 2 mm."""
    from shiplift_cli.arm import fk
    from shiplift_cli.spatial import H_inv, eta_from_H
    from shiplift_cli.stewart import leg_lengths

    rig = load_rig()
    r = simulate(rig, waves, "full", "pick-place", 5.0, seed=3)
    again = simulate(rig, waves, "full", "pick-place", 5.0, seed=3)
    for k in ("q", "qd", "legs", "H_n_g", "pos_err"):
        np.testing.assert_array_equal(getattr(again, k), getattr(r, k), err_msg=k)
    other = simulate(rig, waves, "full", "pick-place", 5.0, seed=4)
    assert np.abs(other.H_n_t_meas - r.H_n_t_meas).max() > 1e-6      # other leg noise
    assert r.q.shape == (1651, 6) and r.summary.success and not r.summary.stopped
    assert r.summary.rms_pos_mm <= 2.0 and r.summary.scored_against == "truth"
    np.testing.assert_allclose(r.H_n_g, r.H_n_t @ rig.H_t_0 @ fk(rig.arm, r.q), atol=1e-12)
    eta_b = eta_from_H(H_inv(rig.H_n_b) @ r.H_n_t)
    np.testing.assert_allclose(leg_lengths(rig.geom, eta_b), r.legs, atol=1e-9)
    track = r.compensating
    np.testing.assert_allclose(r.pos_err[track], np.linalg.norm(
        r.H_n_g[track, :3, 3] - r.H_n_gd[track, :3, 3], axis=-1), atol=1e-12)
    h = simulate(rig, waves, "feedback", "hold", 5.0, seed=3)
    assert 2 * r.summary.rms_pos_mm < h.summary.rms_pos_mm


def test_waves_shorter_than_the_run_are_named(tmp_path):
    """A 2 s wave file under a 3 s hold: the run goes on (the deck held still at its last pose,
    as documented) and says so in one warning naming both lengths."""
    assert run_cli("wave", "generate", "--duration", "2", "--rate", "20", "-o",
                   tmp_path / "w.npz").code == 0
    r = run_cli("compensate", "--waves", tmp_path / "w.npz", "--duration", "3")
    assert r.code == 0, r.stderr
    assert "the waves last 2 s" in r.stderr and "held still" in r.stderr, r.stderr
    long = run_cli("compensate", "--duration", "3")  # inline waves cover the run
    assert long.code == 0 and "held still" not in long.stderr, long.stderr
