"""``stewart fk`` options (--method, --initial-pose), partial output on failure, hints (legs
given as lengths, a file without a frame), pose files in other rotation forms, and the
geometry warnings; each run as a user would, checking the file and the exit code."""

import json

import numpy as np
import yaml
from _stewart_util import geometry, similar_hexagon, smooth_poses
from conftest import run_cli
from scipy.spatial.transform import Rotation

from shiplift_cli.io import JointSeries, load_npz, read_joint_series, save_npz, write_joint_series
from shiplift_cli.stewart import LEG_NAMES, leg_lengths

G = geometry()


def _similar_yaml(tmp_path, mu=0.8, cond_max=1e4):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = similar_hexagon(mu, cond_max=cond_max)
    p = tmp_path / "similar.yaml"
    d = g.as_dict()
    d["home_height"] = g.home_height
    p.write_text(yaml.safe_dump(d))
    return g, p


def _legs_file(tmp_path, g, eta, name="legs.npz", qd=False):
    q = leg_lengths(g, eta)
    t = np.arange(len(q)) / 100.0
    p = tmp_path / name
    write_joint_series(p, JointSeries(t, q, np.gradient(q, t, axis=0) if qd else None,
                                      LEG_NAMES, {}))
    return p


def _err_line(r):
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert r.code == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_geometry_warning_names_cond_and_similar_hexagons(tmp_path):
    g, geo = _similar_yaml(tmp_path)
    eta = smooth_poses(g, np.random.default_rng(0), 50)
    legs = _legs_file(tmp_path, g, eta)
    out = tmp_path / "poses.npz"
    r = run_cli("stewart", "fk", legs, "-o", out, "--geometry", geo, "--frame", "base")
    assert r.code == 0, r.stderr
    assert "cond(J_inv) =" in r.stderr and "0.8 x the base points" in r.stderr
    arrays, meta = load_npz(out)
    assert np.allclose(arrays["pose"], eta, atol=2e-5)
    assert arrays["start"].shape == (50,) and arrays["converged"].all()


def test_workspace_names_the_limit_that_fails(tmp_path):
    _, geo = _similar_yaml(tmp_path)
    r = run_cli("stewart", "workspace", "--geometry", geo)
    line = _err_line(r)
    assert "cond_max" in line and "home_height" not in line


def test_initial_pose_in_the_output_frame(tmp_path):
    g, geo = _similar_yaml(tmp_path, mu=0.6)
    eta = smooth_poses(g, np.random.default_rng(1), 80)
    legs = _legs_file(tmp_path, g, eta)
    e0 = g.eta_neutral_from_base(eta[0]) + [0.001, 0, 0, 0, 0, 0.01]
    out = tmp_path / "poses.npz"
    r = run_cli("stewart", "fk", legs, "-o", out, "--geometry", geo,
                "--initial-pose", ",".join(f"{v:.9g}" for v in e0))
    assert r.code == 0, r.stderr
    arrays, meta = load_npz(out)
    assert np.allclose(g.eta_base_from_neutral(arrays["pose"]), eta, atol=2e-5)
    assert np.all(arrays["start"] == 0)
    assert np.allclose(meta["initial_pose_b"], g.eta_base_from_neutral(e0))
    bad = run_cli("stewart", "fk", legs, "-o", tmp_path / "x.npz", "--initial-pose", "1,2,3")
    assert bad.code == 2 and "--initial-pose" in bad.stderr
    assert not (tmp_path / "x.npz").exists()


def test_method_paper_failure_writes_the_converged_part(tmp_path):
    """The paper's damping on similar hexagons: samples fail; the converged ones are written,
    the failed ones named, exit 2, and no LinAlgError even with leg rates (twist, eq. 14)."""
    g, geo = _similar_yaml(tmp_path, mu=0.6)
    eta = smooth_poses(g, np.random.default_rng(1), 300)
    legs = _legs_file(tmp_path, g, eta, qd=True)
    out = tmp_path / "poses.npz"
    r = run_cli("stewart", "fk", legs, "-o", out, "--geometry", geo, "--frame", "base",
                "--method", "paper")
    line = _err_line(r)
    assert "samples did not converge (samples " in line and "converged samples to" in line
    assert "LinAlgError" not in r.stderr
    arrays, meta = load_npz(out)
    assert arrays["converged"].all() and meta["lm"]["method"] == "paper"
    assert 0 < len(arrays["sample"]) < 300
    assert np.allclose(leg_lengths(g, arrays["pose"]), leg_lengths(g, eta[arrays["sample"]]),
                       atol=1.1e-4)
    assert np.all(np.isfinite(arrays["twist"]))
    # the default method on the same file: every sample, exit 0
    r = run_cli("stewart", "fk", legs, "-o", out, "--geometry", geo, "--frame", "base")
    assert r.code == 0, r.stderr
    arrays, _ = load_npz(out)
    assert "sample" not in arrays and np.allclose(arrays["pose"], eta, atol=2e-5)
    # --allow-unconverged: every sample with the mask, exit 0
    r = run_cli("stewart", "fk", legs, "-o", out, "--geometry", geo, "--method", "paper",
                "--allow-unconverged")
    assert r.code == 0 and "did not converge" in r.stderr
    arrays, _ = load_npz(out)
    assert len(arrays["t"]) == 300 and not arrays["converged"].all()
    assert run_cli("stewart", "fk", legs, "-o", out, "--method", "newton").code == 2


def test_csv_output_of_a_partial_run_has_only_converged_rows(tmp_path):
    g, geo = _similar_yaml(tmp_path, mu=0.6)
    eta = smooth_poses(g, np.random.default_rng(1), 200)
    legs = _legs_file(tmp_path, g, eta, qd=True)
    out = tmp_path / "poses.csv"
    r = run_cli("stewart", "fk", legs, "-o", out, "--geometry", geo, "--method", "paper")
    assert r.code == 2
    from shiplift_cli.io import read_trajectory

    tr = read_trajectory(out)
    assert 0 < len(tr) < 200 and np.all(np.isfinite(tr.pose))


def test_legs_given_as_lengths_get_a_hint(tmp_path):
    eta = G.home + np.array([0.002, 0.0, 0.001, 0.0, 0.02, 0.0]) * np.ones((5, 1))
    q = leg_lengths(G, eta)
    p = tmp_path / "lengths.npz"
    write_joint_series(p, JointSeries(np.arange(5) * 0.01, q + G.leg_min, None, LEG_NAMES, {}))
    r = run_cli("stewart", "fk", p, "-o", tmp_path / "poses.npz")
    assert "look like leg lengths" in r.stderr and "subtract leg_min" in r.stderr


def test_out_of_stroke_poses_without_a_frame_suggest_frame_base(tmp_path):
    eta_b = G.home + np.zeros((20, 6))
    eta_b[:, 5] = np.linspace(0, 0.05, 20)
    p = tmp_path / "in_base.npz"
    save_npz(p, {"t": np.arange(20) * 0.01, "pose": eta_b}, {})  # no frame_id
    r = run_cli("stewart", "ik", p, "-o", tmp_path / "legs.npz")
    assert "--frame base" in _err_line(r)
    assert not (tmp_path / "legs.npz").exists()
    r = run_cli("stewart", "ik", p, "-o", tmp_path / "legs.npz", "--frame", "base")
    assert r.code == 0, r.stderr
    js = read_joint_series(tmp_path / "legs.npz")
    assert np.allclose(js.q, leg_lengths(G, eta_b))


def _pose_csv(path, cols, rot, meta=None, t=None, p=None):
    n = len(rot)
    t = np.arange(n) * 1.0 if t is None else t  # slow: random poses within the speed limit
    lines = ([f"# meta: {json.dumps(meta)}"] if meta else []) + [",".join(["t", "x", "y", "z",
                                                                        *cols])]
    lines += [",".join(f"{v:.17g}" for v in [t[k], *p[k], *rot[k]]) for k in range(n)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_pose_csv_in_other_rotation_forms_gives_the_same_legs(tmp_path):
    rng = np.random.default_rng(2)
    n = 30
    rpy = rng.uniform(-1, 1, (n, 3)) * [0.05, 0.05, 0.1]
    pos = rng.uniform(-1, 1, (n, 3)) * 0.005
    R = Rotation.from_euler("ZYX", rpy[:, ::-1])
    ref = leg_lengths(G, G.eta_base_from_neutral(np.hstack([pos, rpy])))
    cases = [
        (["roll", "pitch", "yaw"], rpy, None),
        (["roll_deg", "pitch_deg", "yaw_deg"], np.degrees(rpy), None),
        (["qx", "qy", "qz", "qw"], R.as_quat(), None),
        (["rx", "ry", "rz"], R.as_rotvec(), None),
        (["rx_deg", "ry_deg", "rz_deg"], R.as_rotvec(degrees=True), None),
        (["roll_deg", "pitch_deg", "yaw_deg"], np.degrees(R.as_euler("XYZ")),
         {"rotation": {"form": "euler", "order": "XYZ"}}),
        (["e1", "e2", "e3"], R.as_euler("xyz"), {"rotation": {"form": "euler", "order": "xyz"}}),
        (["e1", "e2", "e3"], R.as_euler("ZXZ"), {"rotation": {"form": "euler", "order": "ZXZ"}}),
    ]
    for k, (cols, rot, meta) in enumerate(cases):
        src = _pose_csv(tmp_path / f"p{k}.csv", cols, rot, meta, p=pos)
        out = tmp_path / f"legs{k}.npz"
        r = run_cli("stewart", "ik", src, "-o", out)
        assert r.code == 0, (cols, r.stderr)
        assert np.allclose(read_joint_series(out).q, ref, atol=1e-12), cols


def test_pose_npz_with_declared_rotation(tmp_path):
    rng = np.random.default_rng(3)
    rpy = rng.uniform(-1, 1, (10, 3)) * 0.05
    pos = np.zeros((10, 3))
    R = Rotation.from_euler("ZYX", rpy[:, ::-1])
    ref = leg_lengths(G, G.eta_base_from_neutral(np.hstack([pos, rpy])))
    t = np.arange(10) * 1.0
    for k, (pose, meta) in enumerate([
            (np.hstack([pos, R.as_quat()]), {}),
            (np.hstack([pos, R.as_rotvec(degrees=True)]), {"rotation": {"form": "rotvec",
                                                                        "units": "deg"}}),
            (np.hstack([pos, np.degrees(R.as_euler("xyz"))]),
             {"rotation": {"form": "euler", "order": "xyz", "units": "deg"}})]):
        src = tmp_path / f"p{k}.npz"
        save_npz(src, {"t": t, "pose": pose}, dict(meta, frame_id="n"))
        r = run_cli("stewart", "ik", src, "-o", tmp_path / "legs.npz")
        assert r.code == 0, r.stderr
        assert np.allclose(read_joint_series(tmp_path / "legs.npz").q, ref, atol=1e-12)


def test_bad_rotation_declarations_are_one_line(tmp_path):
    pos = np.zeros((3, 3))
    bad_q = _pose_csv(tmp_path / "q.csv", ["qx", "qy", "qz", "qw"], np.ones((3, 4)), p=pos)
    assert "unit" in _err_line(run_cli("stewart", "ik", bad_q, "-o", tmp_path / "l.npz"))
    no_order = _pose_csv(tmp_path / "e.csv", ["e1", "e2", "e3"], np.zeros((3, 3)), p=pos)
    assert "order" in _err_line(run_cli("stewart", "ik", no_order, "-o", tmp_path / "l.npz"))
    bad_order = _pose_csv(tmp_path / "o.csv", ["e1", "e2", "e3"], np.zeros((3, 3)),
                          {"rotation": {"form": "euler", "order": "XYY"}}, p=pos)
    assert "Euler order" in _err_line(run_cli("stewart", "ik", bad_order, "-o",
                                              tmp_path / "l.npz"))
    none = _pose_csv(tmp_path / "n.csv", ["a", "b", "c"], np.zeros((3, 3)), p=pos)
    assert "qx,qy,qz,qw" in _err_line(run_cli("stewart", "ik", none, "-o", tmp_path / "l.npz"))
