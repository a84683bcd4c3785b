"""Analytic IK (eq. 23-37): round trips over the workspace, branches, and the errors."""

import math

import numpy as np
import pytest

from shiplift_cli.arm import (
    IKResult,
    JointLimitError,
    OrientationError,
    OutOfReachError,
    branch_names,
    fk,
    ik,
    ik_batch,
    ik_path,
    ik_top_grasp,
    load_arm,
    top_grasp_pose,
)
from shiplift_cli.errors import LimitError


def rot_angle(Ra, Rb):
    E = np.swapaxes(Ra, -1, -2) @ Rb
    w = np.stack([E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0],
                  E[..., 1, 0] - E[..., 0, 1]], -1)
    return np.arctan2(0.5 * np.linalg.norm(w, axis=-1), 0.5 * (np.trace(E, axis1=-2, axis2=-1) - 1))


def ang_diff(a, b):
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


@pytest.mark.parametrize("name", ["wx250s", "vx300"])
def test_ik_of_fk_for_10000_random_configurations(name):
    m = load_arm(name)
    q = np.random.default_rng(42).uniform(m.q_min, m.q_max, size=(10_000, m.dof))
    H = fk(m, q)
    res = ik_batch(m, H)
    assert res.success.all()
    assert res.solutions.shape == (10_000, len(branch_names(m)), m.dof)
    v = res.valid
    assert v.sum() >= 10_000
    Hs = fk(m, np.where(v[..., None], res.solutions, 0.0))
    pos_err = np.linalg.norm(Hs[..., :3, 3] - H[:, None, :3, 3], axis=-1)
    rot_err = rot_angle(Hs[..., :3, :3], H[:, None, :3, :3])
    assert pos_err[v].max() < 1e-9                         # every solution reproduces the pose
    assert rot_err[v].max() < 1e-9
    sol = np.where(v[..., None], res.solutions, np.inf)
    assert np.all((sol[v] >= m.q_min - 1e-12) & (sol[v] <= m.q_max + 1e-12))
    match = np.where(v, ang_diff(res.solutions, q[:, None]).max(axis=-1), np.inf).min(axis=1)
    assert match.max() < 1e-8                              # one branch is the original q
    # ordered by distance to the reference (home)
    d = np.where(v, np.sum(res.solutions ** 2, axis=-1), 1e300)
    assert np.all(np.diff(d, axis=1)[v[:, 1:]] >= 0)


def test_single_pose_ik_agrees_with_the_batch():
    m = load_arm("wx250s")
    q = np.random.default_rng(7).uniform(m.q_min, m.q_max, size=(300, 6))
    H = fk(m, q)
    q_ref = np.array([0.2, -0.3, 0.1, 0.0, 0.5, 0.0])
    rb = ik_batch(m, H, q_ref)
    for i in range(len(q)):
        r = ik(m, H[i], q_ref)
        assert isinstance(r, IKResult) and r.success
        k = int(rb.valid[i].sum())
        np.testing.assert_allclose(r.solutions, rb.solutions[i, :k], atol=1e-12)
        assert r.branches == tuple(rb.names[b] for b in rb.branch[i, :k])
        assert r.position_error < 1e-9 and r.orientation_error < 1e-9


def test_all_eight_branches_of_a_pose_and_branch_selection():
    m = load_arm("wx250s")
    q = np.array([0.2, 0.1, -0.3, 0.4, 0.6, -0.2])
    H = fk(m, q)
    assert len(set(branch_names(m))) == 8
    r = ik(m, H, q_ref=q)
    np.testing.assert_allclose(r.q, q, atol=1e-10)        # the nearest branch to q_ref is q
    assert r.branches[0] == "front-up-noflip"
    for b in r.branches:
        rb = ik(m, H, branch=b)
        assert rb.branches == (b,)
        np.testing.assert_allclose(fk(m, rb.q), H, atol=1e-12)
    flip = ik(m, H, branch="front-up-flip").q         # (q4 + pi, -q5, q6 + pi)
    np.testing.assert_allclose(ang_diff(flip, q), [0, 0, 0, np.pi, 2 * q[4], np.pi], atol=1e-9)


def test_just_outside_reach_says_by_how_much():
    m = load_arm("wx250s")
    p = m.params
    reach = p["a2"] + p["d4"]
    H = np.eye(4)
    H[0, 3], H[2, 3] = reach + p["dg"] - 1e-4, p["d1"]      # gripper forward, wrist 0.1 mm in
    assert ik(m, H, raise_on_failure=False).success
    H[0, 3] = reach + p["dg"] + 1e-3                         # 1 mm too far
    with pytest.raises(OutOfReachError, match=r"out of reach by 1\.0 mm") as e:
        ik(m, H)
    assert isinstance(e.value, LimitError) and "\n" not in str(e.value)
    res = ik_batch(m, H[None])
    assert not res.success[0] and res.reasons[0] == "out of reach"
    np.testing.assert_allclose(res.reach_excess[0], 1e-3, atol=1e-12)


@pytest.mark.parametrize("joint,side", [("elbow", "max"), ("wrist_angle", "max"),
                                        ("shoulder", "max")])
def test_just_past_a_joint_limit_names_the_joint(joint, side):
    m = load_arm("wx250s")
    j = m.joint_names.index(joint)
    q = np.array([0.0, 0.0, 0.0, 0.3, 0.4, 0.0])
    q[j] = m.q_max[j] - 0.01
    r = ik(m, fk(m, q))
    assert np.min(ang_diff(r.solutions, q).max(axis=1)) < 1e-9
    q[j] = m.q_max[j] + 0.01
    with pytest.raises(JointLimitError, match=joint) as e:
        ik(m, fk(m, q))
    assert f"{m.q_max[j]:.4f}" in str(e.value)
    res = ik_batch(m, fk(m, q)[None])
    assert res.reasons[0] == "joint limit" and m.joint_names[res.limit_joint[0]] == joint


def test_5dof_exact_nearest_and_top_grasp():
    m = load_arm("vx300")
    q = np.array([0.4, 0.1, 0.3, -0.4, 0.7])                # q2 + q3 + q4 = 0: gripper level
    H = fk(m, q)
    np.testing.assert_allclose(ik(m, H).q, q, atol=1e-10)
    delta = 0.05
    c, s = math.cos(delta), math.sin(delta)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    Ht = H.copy()
    Ht[:3, :3] = Rz @ H[:3, :3]                             # turn the gripper out of its plane
    with pytest.raises(OrientationError, match=r"2\.86 deg"):
        ik(m, Ht)
    r = ik(m, Ht, orientation="nearest")
    assert r.position_error < 1e-12
    assert abs(r.orientation_error - delta) < 1e-9        # what it could not achieve
    # top grasp: facing down, any yaw, position exact
    for yaw in (-2.0, 0.0, 0.7):
        r = ik_top_grasp(m, [0.3, 0.1, 0.05], yaw)
        Hq = fk(m, r.q)
        np.testing.assert_allclose(Hq[:3, 0], [0, 0, -1], atol=1e-12)
        np.testing.assert_allclose(Hq, top_grasp_pose([0.3, 0.1, 0.05], yaw), atol=1e-12)
    assert len(branch_names(m)) == 4


def test_batch_flags_bad_poses_without_raising_and_path_raises_with_index():
    m = load_arm("wx250s")
    H = fk(m, np.zeros((3, 6)))
    H[1, 0, 3] = 5.0
    H[2, 0, 0] = np.nan
    res = ik_batch(m, H)
    assert res.success.tolist() == [True, False, False]
    assert res.reasons[1] == "out of reach" and res.reason_code[2] == 4
    assert np.isnan(res.q[1]).all()
    with pytest.raises(OutOfReachError, match=r"pose 1 \(t = 0\.010 s\)"):
        ik_path(m, H[:2], t=np.array([0.0, 0.01]))


@pytest.mark.parametrize("mode", ["exact", "nearest", "top", "exact-turned"])
def test_5dof_single_pose_agrees_with_the_batch(mode):
    """The scalar fast path and the batch agree; with orientations a 5-DOF arm cannot reach
    (exact-turned: turned by 1e-7 to 1e-3 rad, about the tolerance) both refuse the same ones."""
    from scipy.spatial.transform import Rotation

    m = load_arm("vx300")
    rng = np.random.default_rng(5)
    H = fk(m, rng.uniform(m.q_min, m.q_max, size=(200, 5)))
    if mode == "exact-turned":
        turn = rng.normal(0, 1, (200, 3)) * np.exp(rng.uniform(np.log(1e-7), np.log(1e-3),
                                                               (200, 1)))
        H[:, :3, :3] = Rotation.from_rotvec(turn).as_matrix() @ H[:, :3, :3]
    elif mode != "exact":
        H[:, :3, :3] = Rotation.from_rotvec(rng.normal(0, 0.2, (200, 3))).as_matrix() @ H[:, :3, :3]
    turned, mode = mode == "exact-turned", mode.split("-")[0]
    rb = ik_batch(m, H, orientation=mode)
    assert 0.1 < rb.success.mean() < 0.9 if turned else rb.success.mean() > 0.3
    for i in range(len(H)):
        r = ik(m, H[i], orientation=mode, raise_on_failure=False)
        assert r.success == rb.success[i]
        if r.success:
            k = int(rb.valid[i].sum())
            np.testing.assert_allclose(r.solutions, rb.solutions[i, :k], atol=1e-12)
            assert r.branches == tuple(rb.names[b] for b in rb.branch[i, :k])
            if mode == "nearest":
                assert abs(r.orientation_error - rb.orientation_error[i]) < 1e-9
        else:
            assert r.reason.startswith("vx300")


def test_limits_wider_than_a_turn_pick_the_representative_nearest_q_ref(tmp_path):
    from importlib import resources

    text = resources.files("shiplift_cli.calib").joinpath("arms", "wx250s.yaml").read_text()
    text = text.replace("q_min: [-3.14158,", "q_min: [-4.0,").replace("q_max: [3.14158,",
                                                                      "q_max: [4.0,")
    p = tmp_path / "wide.yaml"
    p.write_text(text)
    m = load_arm(p)
    q = np.array([3.5, 0.1, 0.2, 0.3, 0.4, 0.5])
    H = fk(m, q)
    np.testing.assert_allclose(ik(m, H, q_ref=q).q, q, atol=1e-9)           # not 3.5 - 2 pi
    q2 = q.copy()
    q2[0] -= 2 * np.pi
    np.testing.assert_allclose(ik(m, H, q_ref=q2).q, q2, atol=1e-9)


def test_branch_names_mean_what_they_say():
    m = load_arm("wx250s")
    H = fk(m, np.random.default_rng(9).uniform(m.q_min, m.q_max, size=(500, 6)))
    res = ik_batch(m, H)
    from shiplift_cli.arm import fk_frames

    for b, name in enumerate(res.names):
        sel = (res.branch == b) & res.valid
        S = res.solutions[sel]
        F = fk_frames(m, S)
        d = F[:, 4, :3, 3] - F[:, 1, :3, 3]                 # shoulder -> wrist centre
        e = F[:, 2, :3, 3] - F[:, 1, :3, 3]                 # shoulder -> elbow
        dh = np.hypot(d[:, 0], d[:, 1])
        eh = (e[:, 0] * d[:, 0] + e[:, 1] * d[:, 1]) / dh
        above = dh * e[:, 2] - d[:, 2] * eh > 0             # elbow above the shoulder-wrist line
        assert np.all(above == ("-up-" in name)), name
        assert np.all((S[:, 4] >= 0) == name.endswith("noflip")), name
        front = np.cos(S[:, 0]) * d[:, 0] + np.sin(S[:, 0]) * d[:, 1] > 0
        assert np.all(front == name.startswith("front")), name


# ---- why a pose has no solution, in the words a user reads (issue 31: these mutants lived)

def _ik_error(model, eta, **kw):
    from shiplift_cli.spatial import H_from_eta

    with pytest.raises(Exception) as err:
        ik(model, H_from_eta(eta), **kw)
    return err.value


def test_out_of_reach_says_by_how_much_and_which_side():
    """The excess is the wrist centre's distance from the shoulder outside [|a2 - d4|, a2 + d4],
    computed here from the target by hand (the gripper x axis points along base x)."""
    wx = load_arm("wx250s")
    a2, d4, d1, dg = (wx.params[k] for k in ("a2", "d4", "d1", "dg"))
    far = _ik_error(wx, [1.0, 0, 0.2, 0, 0, 0])
    excess = math.hypot(1.0 - dg, 0.2 - d1) - (a2 + d4)
    assert isinstance(far, OutOfReachError)
    assert str(far) == (
        f"wx250s: target (1.0000, 0.0000, 0.2000) m is out of reach by {excess * 1e3:.1f} mm (the "
        f"wrist centre must lie {abs(a2 - d4):.4f}-{a2 + d4:.4f} m from the shoulder; it is beyond "
        "that shell); move the target closer to the shoulder or change the approach direction")
    near = _ik_error(wx, [dg, 0, d1, 0, 0, 0])  # the wrist centre on the shoulder itself
    assert f"out of reach by {abs(a2 - d4) * 1e3:.1f} mm" in str(near)
    assert "it is inside that shell" in str(near)


def test_joint_limit_failure_names_the_branch_the_joint_and_its_limits():
    import re

    wx = load_arm("wx250s")
    for kw, what, branch in (({}, "every IK branch", "front-up-flip"),
                             ({"branch": "front-up-noflip"}, "the requested branch",
                              "front-up-noflip")):
        e = _ik_error(wx, [0.16, 0, 0.12, 0, 0, 0], **kw)
        assert isinstance(e, JointLimitError)
        m = re.fullmatch(
            r"wx250s: target \(0\.1600, 0\.0000, 0\.1200\) m is reachable, but " + what +
            r" breaks a joint limit: the nearest to feasible \(" + branch + r"\) needs elbow = "
            r"(-?\d+\.\d{4}) rad, outside \[-2\.1467, 1\.6057\]", str(e))
        assert m, str(e)
        assert float(m[1]) > wx.q_max[2]  # the value it names is outside those limits
    assert f"[{wx.q_min[2]:.4f}, {wx.q_max[2]:.4f}]" == "[-2.1467, 1.6057]"


def test_orientation_and_bad_input_failures():
    vx = load_arm("vx300")
    e = _ik_error(vx, [0.3, 0.1, 0.2, 0, 0, 0])
    # the gripper axis (base x) out of the vertical plane through (0.3, 0.1): asin(0.1 / |p|)
    off = math.asin(0.1 / math.hypot(0.3, 0.1))
    assert isinstance(e, OrientationError)
    assert str(e) == (
        f"vx300: target (0.3000, 0.1000, 0.2000) m orientation is not achievable with 5 DOF: the "
        f"closest reachable one is {math.degrees(off):.3g} deg ({off:.2e} rad) off (the gripper "
        "axis must lie in the vertical plane through the gripper point); use orientation "
        "'nearest' or 'top'")
    from shiplift_cli.errors import InputError

    bad = _ik_error(load_arm("wx250s"), [np.nan, 0, 0.12, 0, 0, 0])
    assert isinstance(bad, InputError) and str(bad) == (
        "wx250s: target (nan, 0.0000, 0.1200) m pose is not a finite rigid transform (NaN or "
        "infinite values)")


def test_joint_limits_wider_than_a_turn_pick_the_representative_nearest_q_ref():
    """A waist that turns +/- (2 pi - 0.1): of the angles 2 pi apart the IK takes the one inside
    the limits nearest q_ref; on the Interbotix limits, a joint exactly on its limit is in."""
    import dataclasses

    wx = load_arm("wx250s")
    q_min, q_max = np.array(wx.q_min), np.array(wx.q_max)
    q_min[0], q_max[0] = -2 * np.pi + 0.1, 2 * np.pi - 0.1
    wide = dataclasses.replace(wx, q_min=q_min, q_max=q_max)
    rest = np.array([-0.3, 0.5, 0.0, 0.4, 0.0])
    for waist, ref, want in ((-2.0, 4.0, -2.0 + 2 * np.pi), (-2.0, -4.0, -2.0),
                             (2.0, -4.0, 2.0 - 2 * np.pi), (2.0, 8.0, 2.0)):  # 2 + 2 pi > limit
        r = ik(wide, fk(wx, np.r_[waist, rest]), np.r_[ref, rest])
        assert r.success
        np.testing.assert_allclose(r.q, np.r_[want, rest], atol=1e-9)
    for edge in (wx.q_min[0], wx.q_max[0]):
        r = ik(wx, fk(wx, np.r_[edge, rest]), np.r_[edge, rest])
        assert r.success and abs(r.q[0] - edge) < 1e-9 and wx.q_min[0] <= r.q[0] <= wx.q_max[0]


def test_the_scalar_ik_itself_matches_the_batch():
    """ik() answers through the scalar transcription (``_ik_scalar``) and falls back to the
    batch when it returns None, so comparing ik() with ik_batch() cannot see a broken scalar
    path: here the scalar functions answer themselves, on random reachable poses of both arms
    (5-DOF also in 'nearest' mode, on orientations out of its reach), and give up only where
    the batch has no solution either."""
    from shiplift_cli.arm._ik_scalar import _ik_one, _ik_one5
    from shiplift_cli.spatial import H_from_eta

    rng = np.random.default_rng(7)
    wx, vx = load_arm("wx250s"), load_arm("vx300")
    cases = [(wx, "exact", lambda H, q: _ik_one(wx, H, q)),
             (vx, "exact", lambda H, q: _ik_one5(vx, H, q, True, 1e-5)),
             (vx, "nearest", lambda H, q: _ik_one5(vx, H, q, False, 1e-5))]
    for m, mode, scalar in cases:
        solved = 0
        for _ in range(60):
            q = rng.uniform(0.8 * m.q_min, 0.8 * m.q_max)
            H = fk(m, q)
            if mode == "nearest":  # turn the gripper out of the arm's vertical plane
                H = H @ H_from_eta([0, 0, 0, 0, 0, rng.uniform(0.05, 0.3)])
            q_ref = q + rng.normal(0, 0.05, m.dof)
            out = scalar(H, q_ref)
            res = ik_batch(m, H[None], q_ref, orientation=mode)
            assert (out is None) == (not res.success[0])  # a turned grip may leave the limits
            if out is None:
                continue
            solved += 1
            k = int(res.valid[0].sum())
            np.testing.assert_allclose(out[0], res.solutions[0, :k], atol=1e-9)
            assert tuple(out[1]) == tuple(res.names[b] for b in res.branch[0, :k])
        assert solved >= 50, (m.name, mode, solved)
    far = H_from_eta([2.0, 0, 0.2, 0, 0, 0])
    assert _ik_one(wx, far, None) is None and _ik_one5(vx, far, None, True, 1e-5) is None
    nan = H_from_eta([np.nan, 0, 0.2, 0, 0, 0])
    assert _ik_one(wx, nan, None) is None and _ik_one5(vx, nan, None, True, 1e-5) is None


def test_ik_result_fields_and_refusals():
    from shiplift_cli.errors import InputError
    from shiplift_cli.spatial import H_from_eta

    wx = load_arm("wx250s")
    H = fk(wx, np.array([0.3, -0.4, 0.6, 0.1, 0.5, -0.2]))
    r = ik(wx, H)
    assert r.success and r.reason == "" and r.model is wx and r.q.shape == (6,)
    np.testing.assert_array_equal(r.target, H)
    np.testing.assert_array_equal(r.solutions[0], r.q)
    far = H_from_eta([1.0, 0, 0.2, 0, 0, 0])
    bad = ik(wx, far, raise_on_failure=False)
    assert not bad.success and np.isnan(bad.q).all() and bad.q.shape == (6,)
    assert bad.solutions.shape == (0, 6) and bad.branches == () and "out of reach" in bad.reason
    np.testing.assert_array_equal(bad.target, far)
    assert bad.reason.startswith("wx250s: target (1.0000, 0.0000, 0.2000) m is out of reach")
    with pytest.raises(InputError) as e:
        ik(wx, np.stack([H, H]))
    assert str(e.value) == "ik takes one (4, 4) pose; use ik_batch for (2, 4, 4)"
    with pytest.raises(InputError) as e:
        ik(wx, H, orientation="bogus")
    assert str(e.value) == "orientation must be one of exact, nearest, top, got 'bogus'"
    # a named branch still honours the orientation mode (5 DOF, nearest)
    vx = load_arm("vx300")
    turned = fk(vx, np.array([0.2, -0.3, 0.5, 0.4, 0.1])) @ H_from_eta([0, 0, 0, 0, 0, 0.2])
    rb = ik(vx, turned, branch="front-up", orientation="nearest")
    assert rb.success and rb.branches == ("front-up",)


def test_q_ref_and_q_start_choose_the_branch():
    wx = load_arm("wx250s")
    q = np.array([0.3, 0.6, -0.5, 0.2, 0.4, 0.1])  # four branches inside the limits
    H = fk(wx, q)
    sols = ik(wx, H).solutions
    assert len(sols) == 4
    for s in sols:  # each solution is the answer when q_ref sits near it
        np.testing.assert_allclose(ik(wx, H, s + 1e-3).q, s, atol=1e-9)
    # a path follows the branch its start is nearest, and fails naming pose and time
    Hs = np.stack([fk(wx, q + k * 0.01) for k in range(5)])
    for s in sols:
        np.testing.assert_allclose(ik_path(wx, Hs, s)[0], s, atol=1e-9)
    np.testing.assert_allclose(ik_path(wx, Hs, q), [q + k * 0.01 for k in range(5)], atol=1e-9)
    Hs = np.stack([fk(wx, np.r_[0.3, -0.4, 0.6, 0.2, 0.5, 0.1])] * 3)
    Hs[2, 0, 3] = 1.0
    with pytest.raises(OutOfReachError) as e:
        ik_path(wx, Hs, t=np.array([0.0, 0.01, 0.02]))
    assert str(e.value).startswith("pose 2 (t = 0.020 s): wx250s: target (1.0000, ")
    with pytest.raises(OutOfReachError) as e:
        ik_path(wx, Hs)
    assert str(e.value).startswith("pose 2: wx250s: target (1.0000, ")
    front = ik_path(wx, Hs[:2], branch="front-up-flip")  # not the one nearest home
    only = ik(wx, Hs[0], branch="front-up-flip").q
    np.testing.assert_allclose(front, [only, only], atol=1e-9)
