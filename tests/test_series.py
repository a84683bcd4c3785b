"""Trajectory and joint-series files read directly (``shiplift_cli.io._series``): every
rotation form a pose file may declare against scipy's Rotation (an independent second
implementation), the meta a converted file keeps, and each refusal's message. The commands
that read these files are tested in test_stewart_fk_cli.py and test_arm_cli.py; these tests
hold the reader itself."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from shiplift_cli import __version__
from shiplift_cli.errors import FileFormatError, InputError
from shiplift_cli.io import (
    JointSeries,
    Trajectory,
    load_npz,
    open_mcap_writer,
    read_joint_series,
    read_trajectory,
    save_npz,
    write_joint_series,
    write_trajectory,
)
from shiplift_cli.io._mcap import header
from shiplift_cli.io._series import ROTATION_COLUMNS, base_meta, output_format

ANGLES = st.tuples(st.floats(-3.0, 3.0), st.floats(-1.4, 1.4), st.floats(-3.0, 3.0))


def _csv(path, cols, rows, meta=None):
    lines = ([f"# meta: {json.dumps(meta)}"] if meta is not None else []) + [",".join(cols)]
    lines += [",".join(repr(float(v)) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def _rpy(R):
    """ZYX roll, pitch, yaw of scipy rotations (the truth the reader must give)."""
    return R.as_euler("ZYX")[:, ::-1]


def _same_rotation(rpy_a, rpy_b):
    Ra, Rb = (Rotation.from_euler("ZYX", np.asarray(x)[:, ::-1]) for x in (rpy_a, rpy_b))
    return np.allclose((Ra.inv() * Rb).magnitude(), 0.0, atol=1e-9)


# ---------------------------------------------------------------- CSV rotation forms

def _forms(R):
    """(columns, values, meta, converted-from label) for every form the CSV reader names.
    The truth of each row is scipy's reading of the same numbers (:func:`_scipy_reads`)."""
    return [
        (("roll", "pitch", "yaw"), _rpy(R), None, None),
        (("roll_deg", "pitch_deg", "yaw_deg"), np.degrees(_rpy(R)), None, "euler ZYX deg"),
        (("qx", "qy", "qz", "qw"), R.as_quat(), None, "quat xyzw"),
        (("rx", "ry", "rz"), R.as_rotvec(), None, "rotvec rad"),
        (("rx_deg", "ry_deg", "rz_deg"), R.as_rotvec(degrees=True), None, "rotvec deg"),
        # an order with three axes: roll, pitch, yaw are still the angles about x, y, z
        (("roll", "pitch", "yaw"), R.as_euler("XYZ"),
         {"rotation": {"form": "euler", "order": "XYZ"}}, "euler XYZ rad"),
        (("roll_deg", "pitch_deg", "yaw_deg"), np.degrees(R.as_euler("zyx")[:, ::-1]),
         {"rotation": {"form": "euler", "order": "zyx"}}, "euler zyx deg"),
        # e1..e3: the order's own sequence (needed where an axis repeats)
        (("e1", "e2", "e3"), R.as_euler("ZXZ"), {"rotation": {"form": "euler", "order": "ZXZ"}},
         "euler ZXZ rad"),
        (("e1_deg", "e2_deg", "e3_deg"), R.as_euler("yzy", degrees=True),
         {"rotation": {"form": "euler", "order": "yzy"}}, "euler yzy deg"),
        (("e1", "e2", "e3"), R.as_euler("YXZ", degrees=True),
         {"rotation": {"form": "euler", "order": "YXZ", "units": "deg"}}, "euler YXZ deg"),
    ]


def _scipy_reads(cols, values, meta):
    rot = (meta or {}).get("rotation", {})
    deg = cols[0].endswith("_deg") or rot.get("units") == "deg"
    if cols[0] == "qx":
        return Rotation.from_quat(values)
    if cols[0].startswith("rx"):
        return Rotation.from_rotvec(values, degrees=deg)
    order = rot.get("order", "ZYX")
    if cols[0].startswith("e1"):
        return Rotation.from_euler(order, values, degrees=deg)
    # roll, pitch, yaw columns: the angles about x, y, z, composed in the declared order
    return Rotation.from_euler(order, values[:, ["xyz".index(a) for a in order.lower()]],
                               degrees=deg)


@pytest.mark.filterwarnings("ignore:Gimbal lock")  # scipy's, computing the truth
@given(angles=st.lists(ANGLES, min_size=1, max_size=8))
@settings(max_examples=25, deadline=None)
def test_every_csv_rotation_form_reads_as_scipy_says(angles, tmp_path_factory):
    rpy = np.array(angles)
    R = Rotation.from_euler("ZYX", rpy[:, ::-1])
    n = len(rpy)
    pos = np.arange(3 * n, dtype=float).reshape(n, 3) / 10
    t = np.arange(n) * 0.5
    d = tmp_path_factory.mktemp("f")
    for k, (cols, rot, meta, label) in enumerate(_forms(R)):
        p = _csv(d / f"{k}.csv", ["t", "x", "y", "z", *cols], np.hstack([t[:, None], pos, rot]),
                 meta)
        tr = read_trajectory(p)
        assert np.array_equal(tr.t, t) and np.array_equal(tr.pose[:, :3], pos), cols
        # against scipy's reading of the numbers written (exact, also where a repeated-axis
        # order is degenerate), which is R itself up to that degeneracy
        assert _same_rotation(tr.pose[:, 3:], _rpy(_scipy_reads(cols, rot, meta))), cols
        assert np.allclose((_scipy_reads(cols, rot, meta).inv() * R).magnitude(), 0, atol=1e-6)
        assert np.all((tr.pose[:, 3:] > -np.pi) & (tr.pose[:, 3:] <= np.pi))
        assert "rotation" not in tr.meta                      # the poses are ZYX rad now
        assert tr.meta.get("rotation_converted_from") == label, cols
        assert tr.twist is None


def test_columns_after_t_in_any_order_with_extra_columns_and_a_twist(tmp_path):
    rng = np.random.default_rng(4)
    rpy = rng.uniform(-1, 1, (6, 3))
    pos, tw = rng.normal(size=(6, 3)), rng.normal(size=(6, 6))
    cols = ["t", "yaw", "note", "z", "wz", "vx", "x", "roll", "vy", "wy", "vz", "y", "pitch",
            "wx"]
    src = {"roll": rpy[:, 0], "pitch": rpy[:, 1], "yaw": rpy[:, 2], "x": pos[:, 0],
           "y": pos[:, 1], "z": pos[:, 2], "t": np.arange(6.0), "note": np.full(6, 7.0),
           **{c: tw[:, i] for i, c in enumerate(("vx", "vy", "vz", "wx", "wy", "wz"))}}
    p = _csv(tmp_path / "a.csv", cols, np.column_stack([src[c] for c in cols]))
    tr = read_trajectory(p)
    assert np.array_equal(tr.pose, np.hstack([pos, rpy])) and np.array_equal(tr.twist, tw)
    assert "rotation_converted_from" not in tr.meta and tr.frame_id == "n"
    assert tr.child_frame_id == "t"


def test_meta_rotation_overrides_the_column_names(tmp_path):
    """meta 'rotation' names the form and units: rx,ry,rz in degrees, a quaternion picked
    from a file that also has roll/pitch/yaw columns."""
    rv = np.array([[10.0, -20.0, 30.0], [0.0, 0.0, 90.0]])
    p = _csv(tmp_path / "a.csv", ["t", "x", "y", "z", "rx", "ry", "rz"],
             np.hstack([[[0.0], [1.0]], np.zeros((2, 3)), rv]),
             {"rotation": {"form": "rotvec", "units": "deg"}, "frame_id": "base"})
    tr = read_trajectory(p)
    assert _same_rotation(tr.pose[:, 3:], _rpy(Rotation.from_rotvec(rv, degrees=True)))
    assert tr.frame_id == "base" and tr.meta["rotation_converted_from"] == "rotvec deg"
    # "degrees": true is the older spelling of units: deg; a bare string names the form
    p2 = _csv(tmp_path / "b.csv", ["t", "x", "y", "z", "rx", "ry", "rz"],
              np.hstack([[[0.0], [1.0]], np.zeros((2, 3)), rv]),
              {"rotation": {"form": "rotvec", "degrees": True}})
    assert np.allclose(read_trajectory(p2).pose, tr.pose, atol=1e-12)
    p3 = _csv(tmp_path / "c.csv", ["t", "x", "y", "z", "rx", "ry", "rz"],
              np.hstack([[[0.0], [1.0]], np.zeros((2, 3)), np.radians(rv)]), {"rotation": "rotvec"})
    assert np.allclose(read_trajectory(p3).pose, tr.pose, atol=1e-12)
    # a declared quaternion picks the q columns even with roll/pitch/yaw present
    q = Rotation.from_rotvec(rv, degrees=True).as_quat()
    p4 = _csv(tmp_path / "d.csv", ["t", "x", "y", "z", "roll", "pitch", "yaw", "qx", "qy", "qz",
                                   "qw"], np.hstack([[[0.0], [1.0]], np.zeros((2, 6)), q]),
              {"rotation": {"form": "quat"}})
    assert np.allclose(read_trajectory(p4).pose, tr.pose, atol=1e-12)


@pytest.mark.parametrize("cols,meta,words", [
    (["a", "b", "c"], None, "CSV needs t,x,y,z and rotation columns, one of: roll,pitch,yaw; "
                            "roll_deg,pitch_deg,yaw_deg; qx,qy,qz,qw; rx,ry,rz"),
    (["e1", "e2", "e3"], None, "columns e1,e2,e3 need the Euler order in the meta line"),
    (["roll", "pitch", "yaw"], {"rotation": {"form": "euler", "order": "ZXZ"}},
     "Euler order ZXZ repeats an axis, so roll/pitch/yaw do not name its angles"),
    (["e1", "e2", "e3"], {"rotation": {"form": "euler", "order": "XYY"}},
     "meta rotation: Euler order 'XYY'"),
    (["roll", "pitch", "yaw"], {"rotation": {"form": "matrix"}},
     "meta 'rotation' must be {\"form\": euler | rotvec | quat"),
    (["roll", "pitch", "yaw"], {"rotation": 3}, "meta 'rotation' must be"),
    (["roll", "pitch", "yaw"], {"rotation": {"units": "grad"}},
     "meta rotation units must be rad or deg, got 'grad'"),
    (["qx", "qy", "qz", "qw"], None, "unit"),
])
def test_bad_rotation_columns_are_named(tmp_path, cols, meta, words):
    width = len(cols)
    rows = np.hstack([[[0.0], [1.0]], np.zeros((2, 3)), np.full((2, width), 0.0)])
    p = _csv(tmp_path / "a.csv", ["t", "x", "y", "z", *cols], rows, meta)
    with pytest.raises(FileFormatError) as e:
        read_trajectory(p)
    assert str(e.value).startswith(f"{p}: ") and words in str(e.value)


def test_a_csv_without_position_columns_or_rows_that_do_not_fit(tmp_path):
    p = _csv(tmp_path / "a.csv", ["t", "x", "y", "roll", "pitch", "yaw"], np.zeros((2, 6)))
    with pytest.raises(FileFormatError, match="CSV needs the columns t,x,y,z,roll,pitch,yaw; "
                                              "found t,x,y,roll,pitch,yaw"):
        read_trajectory(p)
    for text, words in [
            ("t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0,9\n1,0,0,0,0,0,0,9\n",
             "rows have 8 values for 7 columns"),
            ("t,x,y,z,roll,pitch,yaw\n0,0,0,zero,0,0,0\n", "malformed CSV"),
            ("# meta: {}\n# only comments\n\n", "CSV has no header line"),
            ("# meta: [1, 2]\nt,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n",
             r"its meta is not a JSON object \(' \[1, 2\]'\)")]:
        _refused(p, text, read_trajectory, words)


def _refused(path, text, read, words):
    path.write_text(text)
    with pytest.raises(FileFormatError, match=words):
        read(path)


def test_comment_lines_after_the_meta_are_skipped(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text('# meta: {"frame_id": "base"}\n# made by hand\nt,x,y,z,roll,pitch,yaw\n'
                 "0,1,2,3,0.1,0.2,0.3\n\n# a note\n1,1,2,3,0.1,0.2,0.3\n")
    tr = read_trajectory(p)
    assert tr.frame_id == "base" and tr.pose.shape == (2, 6)
    assert np.array_equal(tr.pose[1], [1, 2, 3, 0.1, 0.2, 0.3])


# ---------------------------------------------------------------- npz poses

@pytest.mark.filterwarnings("ignore:Gimbal lock")
@given(angles=st.lists(ANGLES, min_size=1, max_size=6))
@settings(max_examples=20, deadline=None)
def test_npz_pose_forms_read_as_scipy_says(angles, tmp_path_factory):
    rpy = np.array(angles)
    R = Rotation.from_euler("ZYX", rpy[:, ::-1])
    n = len(rpy)
    pos = np.full((n, 3), 0.25)
    t = np.arange(n, dtype=float)
    d = tmp_path_factory.mktemp("n")
    cases = [
        (np.hstack([pos, R.as_quat()]), {}, "quat xyzw"),                     # (N, 7): xyzw
        (np.hstack([pos, R.as_quat()]), {"rotation": {"form": "quat"}}, "quat xyzw"),
        (np.hstack([pos, R.as_rotvec()]), {"rotation": "rotvec"}, "rotvec rad"),
        (np.hstack([pos, R.as_rotvec(degrees=True)]),
         {"rotation": {"form": "rotvec", "units": "DEG"}}, "rotvec deg"),
        (np.hstack([pos, R.as_euler("xyz")]), {"rotation": {"form": "euler", "order": "xyz"}},
         "euler xyz rad"),
        (np.hstack([pos, np.degrees(rpy)]), {"rotation": {"units": "deg"}}, "euler ZYX deg"),
    ]
    for k, (pose, meta, label) in enumerate(cases):
        p = d / f"{k}.npz"
        save_npz(p, {"t": t, "pose": pose}, meta)
        tr = read_trajectory(p)
        assert np.array_equal(tr.pose[:, :3], pos) and _same_rotation(tr.pose[:, 3:], rpy), meta
        assert tr.meta.get("rotation_converted_from") == label and "rotation" not in tr.meta
    # an order that repeats an axis: its own sequence; the truth is scipy's reading of the
    # numbers (near identity ZYZ is degenerate, and as_euler drops what it cannot split)
    zyz = R.as_euler("ZYZ")
    for k, (pose, meta, label) in enumerate([
            (np.hstack([pos, zyz]), {"rotation": {"form": "euler", "order": "ZYZ"}},
             "euler ZYZ rad"),
            (np.hstack([pos, np.degrees(zyz)]), {"rotation": {"form": "euler", "order": "ZYZ",
                                                              "units": "deg"}}, "euler ZYZ deg")]):
        p = d / f"z{k}.npz"
        save_npz(p, {"t": t, "pose": pose}, meta)
        tr = read_trajectory(p)
        assert _same_rotation(tr.pose[:, 3:], _rpy(Rotation.from_euler("ZYZ", zyz)))
        assert tr.meta.get("rotation_converted_from") == label and "rotation" not in tr.meta
    p = d / "plain.npz"
    save_npz(p, {"t": t, "pose": np.hstack([pos, rpy])}, {})
    tr = read_trajectory(p)
    assert np.array_equal(tr.pose[:, 3:], rpy) and "rotation_converted_from" not in tr.meta


@pytest.mark.parametrize("pose,meta,words", [
    (np.zeros((3, 6)), {"rotation": {"form": "quat"}},
     "pose with quat rotations must have shape (N, 7), got (3, 6)"),
    (np.zeros((3, 7)), {"rotation": {"form": "rotvec"}},
     "pose with rotvec rotations must have shape (N, 6), got (3, 7)"),
    (np.zeros(6), {"rotation": "euler"}, "must have shape (N, 6), got (6,)"),
    (np.zeros((3, 5)), {}, "expected t (N,) and pose (N, 6), got (3,) and (3, 5)"),
    (np.array([["a"] * 6] * 3), {}, "array 'pose' holds <U1 values, not numbers"),
])
def test_bad_npz_poses_are_named(tmp_path, pose, meta, words):
    p = tmp_path / "a.npz"
    save_npz(p, {"t": np.arange(3.0), "pose": pose}, meta)
    with pytest.raises(FileFormatError) as e:
        read_trajectory(p)
    assert str(e.value).startswith(f"{p}: ") and words in str(e.value)


@pytest.mark.parametrize("t,pose,words", [
    ([], np.zeros((0, 6)), "holds no samples (t and pose are empty)"),
    ([0.0, np.nan], np.zeros((2, 6)), "contains NaN or infinite values"),
    ([0.0, 1.0], np.full((2, 6), np.inf), "contains NaN or infinite values"),
    ([0.0, 1.0, 1.0], np.zeros((3, 6)), "time does not increase at sample 2 (t = 1 s after 1 s)"),
    ([0.0, 2.0, 1.5], np.zeros((3, 6)), "time does not increase at sample 2 (t = 1.5 s after 2 s)"),
])
def test_bad_samples_are_named(tmp_path, t, pose, words):
    p = tmp_path / "a.npz"
    save_npz(p, {"t": np.array(t), "pose": pose}, {})
    with pytest.raises(FileFormatError) as e:
        read_trajectory(p)
    assert words in str(e.value)


def test_npz_twist_of_the_wrong_shape_and_missing_arrays(tmp_path):
    p = tmp_path / "a.npz"
    save_npz(p, {"t": np.arange(3.0), "pose": np.zeros((3, 6)), "twist": np.zeros((3, 3))}, {})
    with pytest.raises(FileFormatError, match=r"twist has shape \(3, 3\), expected \(3, 6\)"):
        read_trajectory(p)
    save_npz(p, {"t": np.arange(3.0), "legs": np.zeros((3, 6))}, {})
    with pytest.raises(FileFormatError, match=r"a.npz: missing array\(s\) pose; found legs, t$"):
        read_trajectory(p)
    save_npz(p, {}, {})
    with pytest.raises(FileFormatError, match=r"missing array\(s\) t, q; found none$"):
        read_joint_series(p)


def test_npz_files_keep_their_meta_sorted_and_refuse_other_kinds(tmp_path):
    p = tmp_path / "a.npz"
    save_npz(p, {"a": np.arange(3)}, {"z": 1, "b": [1, 2]})
    arrays, meta = load_npz(p)
    assert list(arrays) == ["a"] and meta == {"b": [1, 2], "z": 1}
    with np.load(p) as z:
        assert str(z["meta"]) == json.dumps({"b": [1, 2], "z": 1})  # sorted keys, one string
    c = tmp_path / "a.csv"
    c.write_text("t,x\n0,1\n")
    with pytest.raises(FileFormatError, match=r"a.csv: expected a NumPy .npz file, found csv"):
        load_npz(c)
    np.save(tmp_path / "b.npy", np.zeros(3))
    with pytest.raises(FileFormatError, match="a bare .npy array is not a trajectory"):
        read_trajectory(tmp_path / "b.npy")
    with pytest.raises(FileFormatError, match="a bare .npy is not a joint series"):
        read_joint_series(tmp_path / "b.npy")


def test_base_meta_and_write_keeps_the_frames(tmp_path):
    m = base_meta(seed=3, units="mm")
    assert m["tool"] == f"shiplift {__version__}" and m["units"] == "mm" and m["seed"] == 3
    assert m["euler"] == "ZYX: R = Rz(yaw) Ry(pitch) Rx(roll)"
    assert base_meta()["units"] == "SI (m, rad, s)"
    tr = Trajectory(np.arange(3.0), np.ones((3, 6)), None, {"k": 1}, "base", "tool")
    for suffix in ("npz", "csv", "mcap"):
        p = tmp_path / f"a.{suffix}"
        write_trajectory(p, tr)
        back = read_trajectory(p)
        assert (back.frame_id, back.meta["child_frame_id"], back.meta["k"]) == ("base", "tool", 1)
        assert back.twist is None


def test_output_format_rules(tmp_path):
    assert output_format(tmp_path / "a.CSV") == "csv"
    assert output_format("-") == "mcap" and output_format("-", default_stdout="npz") == "npz"
    assert output_format("-", "csv") == "csv" and output_format(tmp_path / "a.bin", "npz") == "npz"
    with pytest.raises(InputError, match="--format 'json': choose one of npz, mcap, csv"):
        output_format(tmp_path / "a.npz", "json")
    with pytest.raises(InputError, match="--format csv with .*a.npz: the name says .npz"):
        output_format(tmp_path / "a.npz", "csv")
    with pytest.raises(InputError, match=r"unknown output suffix \(none\); use .npz, .mcap or .csv"):
        output_format(tmp_path / "a")
    with pytest.raises(InputError, match="unknown output suffix .txt"):
        output_format(tmp_path / "a.txt")
    with pytest.raises(InputError, match="is a folder; give a file name inside it"):
        output_format(tmp_path)


# ---------------------------------------------------------------- MCAP trajectories

def _pose_msg(t, frame, p, q):
    return {"header": header(t, frame), "pose": {"position": dict(zip("xyz", p)),
                                                 "orientation": dict(zip("xyzw", q))}}


def test_mcap_pose_topic_choice_and_twist_paired_by_time(tmp_path):
    p = tmp_path / "a.mcap"
    R = Rotation.from_euler("ZYX", [[0.3, 0.2, 0.1], [0.1, 0.0, -0.2], [0.0, 0.4, 0.0]])
    with open_mcap_writer(p) as w:
        w.add_meta({"frame_id": "world", "seed": 5})
        for i, t in enumerate((0.0, 0.1, 0.2)):
            w.write("/other/pose", "geometry_msgs/PoseStamped",
                    _pose_msg(t, "odom", [9, 9, 9], [0, 0, 0, 1]), t)
            w.write("/ship/deck_pose", "geometry_msgs/PoseStamped",
                    _pose_msg(t, "n", [i, 2 * i, 3 * i], R[i].as_quat()), t)
        w.write("/other/twist", "geometry_msgs/TwistStamped",
                {"header": header(0.0, "n"), "twist": {"linear": {"x": 7, "y": 7, "z": 7},
                                                      "angular": {"x": 7, "y": 7, "z": 7}}}, 0.0)
        for t, v in ((0.0, 0.0), (0.2, 2.0)):    # a twist at other times: paired by stamp
            w.write("/ship/deck_twist", "geometry_msgs/TwistStamped",
                    {"header": header(t, "n"), "twist": {"linear": {"x": v, "y": 0, "z": 0},
                                                          "angular": {"x": 0, "y": 0, "z": v}}}, t)
    tr = read_trajectory(p)
    assert np.allclose(tr.pose[:, :3], [[0, 0, 0], [1, 2, 3], [2, 4, 6]])
    assert _same_rotation(tr.pose[:, 3:], _rpy(R))
    assert tr.frame_id == "world" and tr.meta["seed"] == 5     # the file's meta wins
    assert np.allclose(tr.twist[:, 0], [0.0, 1.0, 2.0]) and np.allclose(tr.twist[:, 5], tr.twist[:, 0])
    other = read_trajectory(p, pose_topic="/other/pose")
    assert np.allclose(other.pose[:, :3], 9) and np.allclose(other.pose[:, 3:], 0)
    with pytest.raises(FileFormatError, match="no topic /nope found .*/ship/deck_pose "
                                              r"\(geometry_msgs/PoseStamped\)"):
        read_trajectory(p, pose_topic="/nope")


def test_mcap_without_poses_says_what_it_has(tmp_path):
    p = tmp_path / "j.mcap"
    write_joint_series(p, JointSeries([0.0, 1.0], [[0.0], [1.0]], None, ("a",), {}))
    with pytest.raises(FileFormatError, match=r"no geometry_msgs/PoseStamped topic found \(has "
                                              r"/joint_states \(sensor_msgs/JointState\)\); "
                                              "is it a trajectory\\?"):
        read_trajectory(p)
    with pytest.raises(FileFormatError, match=r"no sensor_msgs/JointState messages found "
                                              r"\(/ship/deck_pose"):
        write_trajectory(tmp_path / "t.mcap", Trajectory([0.0], np.zeros((1, 6))))
        read_joint_series(tmp_path / "t.mcap")


def test_mcap_frame_comes_from_the_header_without_meta(tmp_path):
    p = tmp_path / "a.mcap"
    with open_mcap_writer(p) as w:
        w.write("/p", "geometry_msgs/PoseStamped", _pose_msg(1.5, "base_link", [1, 2, 3],
                                                            [0, 0, 0, 1]), 1.5)
    tr = read_trajectory(p)
    assert tr.frame_id == "base_link" and tr.t.tolist() == [1.5] and tr.twist is None


# ---------------------------------------------------------------- joint series

def test_joint_series_checks_its_arrays():
    js = JointSeries([0, 1], [[1, 2, 3], [4, 5, 6]])
    assert js.names == ("j1", "j2", "j3") and js.t.dtype == float and js.q.dtype == float
    assert js.qd is None and len(js) == 2 and js.meta == {}
    assert JointSeries([0], [[1]], [[2]], [7]).names == ("7",)
    for args, words in [
        (([0, 1], [1, 2]), r"needs t \(N,\) and q \(N, J\); got \(2,\), \(2,\)"),
        (([[0, 1]], [[1], [2]]), r"got \(1, 2\), \(2, 1\)"),
        (([0, 1, 2], [[1], [2]]), r"got \(3,\), \(2, 1\)"),
        (([0, 1], [[1], [2]], None, ("a", "b")), "2 joint names for 1 joints"),
        (([0, 1], [[1], [2]], [1, 2]), r"qd must have shape \(2, 1\), got \(2,\)"),
    ]:
        with pytest.raises(InputError, match=words):
            JointSeries(*args)


def test_trajectory_checks_its_arrays():
    tr = Trajectory([0, 1], np.zeros((2, 6)), np.ones((2, 6)))
    assert tr.t.dtype == float and tr.twist.dtype == float and len(tr) == 2
    assert (tr.frame_id, tr.child_frame_id) == ("n", "t")
    with pytest.raises(InputError, match=r"needs t \(N,\) and pose \(N, 6\); got \(2,\), \(2, 5\)"):
        Trajectory([0, 1], np.zeros((2, 5)))
    with pytest.raises(InputError, match=r"got \(1, 2\), \(2, 6\)"):
        Trajectory([[0, 1]], np.zeros((2, 6)))
    with pytest.raises(InputError, match=r"twist must have shape \(2, 6\), got \(2, 3\)"):
        Trajectory([0, 1], np.zeros((2, 6)), np.zeros((2, 3)))


@pytest.mark.parametrize("suffix", ["npz", "csv", "mcap"])
def test_joint_series_files_keep_names_meta_and_velocities(tmp_path, suffix):
    js = JointSeries([0.0, 0.5, 1.0], [[1.0, 2.0], [3.0, 4.0], [5.0, 6.5]],
                     [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]], ("waist", "elbow"), {"model": "wx"})
    p = tmp_path / f"j.{suffix}"
    assert write_joint_series(p, js) == suffix
    back = read_joint_series(p)
    assert back.names == ("waist", "elbow") and back.meta["model"] == "wx"
    assert np.array_equal(back.t, js.t) and np.array_equal(back.q, js.q)
    assert np.array_equal(back.qd, js.qd)
    sel = read_joint_series(p, names=("elbow",))
    assert sel.names == ("elbow",) and np.array_equal(sel.q, js.q[:, [1]])
    assert np.array_equal(sel.qd, js.qd[:, [1]]) and sel.meta["model"] == "wx"
    with pytest.raises(FileFormatError, match="joints wrist, hand not found "
                                              r"\(has waist, elbow\)"):
        read_joint_series(p, names=["wrist", "elbow", "hand"])
    bare = JointSeries(js.t, js.q, None, js.names, {})
    write_joint_series(p, bare)
    assert read_joint_series(p).qd is None


def test_joint_series_csv_layout(tmp_path):
    p = tmp_path / "j.csv"
    write_joint_series(p, JointSeries([0.0, 0.1], [[1.0, 2.0], [3.0, 0.1 + 0.2]], [[0.0, 1.0],
                                                                                  [2.0, 3.0]],
                                      ("a", "b"), {"k": 2}))
    lines = p.read_text().splitlines()
    assert lines[0] == '# meta: {"k": 2}' and lines[1] == "t,a,b,a_vel,b_vel"
    assert lines[3] == "0.1,3.0,0.30000000000000004,2.0,3.0"   # repr: exact float64
    for text, words in [("time,a\n0,1\n", "CSV's first column must be t"),
                        ("t,a,b\n0,1\n", "rows have 2 values for 3 columns"),
                        ("t,a\n0,one\n", "malformed CSV")]:
        _refused(p, text, read_joint_series, words)
    p.write_text("t,a,b,a_vel\n0,1,2,3\n1,1,2,3\n")     # b has no velocity: none kept
    js = read_joint_series(p)
    assert js.names == ("a", "b") and js.qd is None and np.array_equal(js.q, [[1, 2], [1, 2]])


@pytest.mark.parametrize("q,t,words", [
    ([[0.0], [np.nan]], [0.0, 1.0], "joint positions contain NaN or infinite values"),
    ([[0.0], [np.inf]], [0.0, 1.0], "joint positions contain NaN or infinite values"),
    ([[0.0], [1.0]], [1.0, 1.0], "time does not increase at sample 1"),
    (np.zeros((0, 2)), [], "holds no samples (t and q are empty)"),
])
def test_bad_joint_series_files_are_named(tmp_path, q, t, words):
    p = tmp_path / "j.npz"
    save_npz(p, {"t": np.array(t), "q": np.array(q)}, {})
    with pytest.raises(FileFormatError) as e:
        read_joint_series(p)
    assert str(e.value).startswith(f"{p}: ") and words in str(e.value)


def test_joint_state_topics_partial_messages_and_velocities(tmp_path):
    """A recording with two JointState topics and gripper-only messages between the arm's (as
    the Interbotix driver publishes): the first topic unless one is named, the partial
    messages skipped, velocities kept only when every message has them."""
    p = tmp_path / "j.mcap"

    def js(t, names, pos, vel=()):
        return {"header": header(t, ""), "name": list(names), "position": list(pos),
                "velocity": list(vel), "effort": []}

    with open_mcap_writer(p) as w:
        w.add_meta({"robot": "wx250s"})
        for i in range(3):
            t = 0.1 * i
            w.write("/wx/joint_states", "sensor_msgs/JointState",
                    js(t, ("waist", "elbow"), (i, -i), (1.0, 2.0)), t)
            w.write("/wx/joint_states", "sensor_msgs/JointState", js(t + 0.05, ("gripper",), (9,)),
                    t + 0.05)
            w.write("/vx/joint_states", "sensor_msgs/JointState",
                    js(t, ("elbow", "waist"), (10 + i, 20 + i)), t)
    a = read_joint_series(p)
    assert a.names == ("waist", "elbow") and a.t.tolist() == [0.0, 0.1, 0.2]
    assert np.array_equal(a.q, [[0, 0], [1, -1], [2, -2]]) and np.array_equal(a.qd, [[1, 2]] * 3)
    assert a.meta == {"robot": "wx250s"}
    b = read_joint_series(p, topic="/vx/joint_states", names=("waist", "elbow"))
    assert np.array_equal(b.q, [[20, 10], [21, 11], [22, 12]]) and b.qd is None


def test_a_joint_series_whose_velocities_stop_halfway_keeps_none(tmp_path):
    p = tmp_path / "j.mcap"
    with open_mcap_writer(p) as w:
        for i, vel in enumerate(([1.0], [])):
            w.write("/joint_states", "sensor_msgs/JointState",
                    {"header": header(float(i), ""), "name": ["a"], "position": [float(i)],
                     "velocity": vel, "effort": []}, float(i))
    js = read_joint_series(p)
    assert js.qd is None and js.q.ravel().tolist() == [0.0, 1.0]


def test_rotation_columns_table_is_what_the_docs_list():
    assert ROTATION_COLUMNS[("qx", "qy", "qz", "qw")] == ("quat", None, False)
    assert ROTATION_COLUMNS[("roll_deg", "pitch_deg", "yaw_deg")] == ("euler", "ZYX", True)
    assert ROTATION_COLUMNS[("e1", "e2", "e3")] == ("euler", None, False)


# ---------------------------------------------------------------- details a user meets

def test_csv_readers_take_non_utf8_bytes_in_comments(tmp_path):
    p = tmp_path / "a.csv"
    p.write_bytes(b"# made by Jos\xe9's logger\nt,x,y,z,roll,pitch,yaw\n0,1,2,3,0,0,0\n")
    assert read_trajectory(p).pose[0, :3].tolist() == [1, 2, 3]
    p.write_bytes(b"t,a\n# caf\xe9\n0,1\n1,2\n")
    assert read_joint_series(p).q.ravel().tolist() == [1, 2]


def test_csv_meta_is_written_with_sorted_keys(tmp_path):
    p = tmp_path / "a.csv"
    write_trajectory(p, Trajectory([0.0], np.zeros((1, 6)), None, {"z": 1, "a": 2}))
    meta = json.loads(p.read_text().splitlines()[0][len("# meta: "):])
    assert list(meta) == sorted(meta) and meta["a"] == 2
    write_joint_series(p, JointSeries([0.0], [[1.0]], None, ("j",), {"z": 1, "a": 2}))
    assert p.read_text().splitlines()[0] == '# meta: {"a": 2, "z": 1}'


def test_damaged_npz_files_are_named(tmp_path):
    p = tmp_path / "o.npz"
    np.savez(p, t=np.arange(2.0), pose=np.array([object(), 1], dtype=object))
    with pytest.raises(FileFormatError, match=rf"^{p}: damaged .npz \(ValueError: .*allow_pickle"):
        read_trajectory(p)
    z = tmp_path / "z.npz"
    z.write_bytes(b"PK\x03\x04" + b"\0" * 40)
    with pytest.raises(FileFormatError, match=rf"^{z}: damaged .npz \(BadZipFile: "):
        load_npz(z)
    m = tmp_path / "m.npz"
    long = "not json " * 10
    np.savez(m, t=np.arange(2.0), pose=np.zeros((2, 6)), meta=np.array(long))
    with pytest.raises(FileFormatError) as e:
        read_trajectory(m)
    assert str(e.value) == (f"{m}: its meta is not a JSON object ({long[:40]!r}); repair it or "
                            "rewrite the file with the command that made it")


def test_joint_series_velocities_become_floats():
    js = JointSeries([0], [[1]], [[2]])
    assert js.qd.dtype == float and js.q.dtype == float


def test_declared_forms_without_their_columns_and_degrees_without_an_order(tmp_path):
    p = _csv(tmp_path / "a.csv", ["t", "x", "y", "z", "roll", "pitch", "yaw"],
             np.zeros((2, 7)) + [[0], [1]], {"rotation": {"form": "quat"}})
    with pytest.raises(FileFormatError, match="CSV needs the columns t,x,y,z,qx,qy,qz,qw; found "
                                              "t,x,y,z,roll,pitch,yaw"):
        read_trajectory(p)
    # units declared, no order: the ZYX of eta (not extrinsic zyx)
    rpy = np.array([[20.0, -30.0, 40.0]])
    p = _csv(tmp_path / "b.csv", ["t", "x", "y", "z", "roll", "pitch", "yaw"],
             np.hstack([[[0.0]], np.zeros((1, 3)), rpy]), {"rotation": {"units": "deg"}})
    tr = read_trajectory(p)
    assert np.allclose(tr.pose[0, 3:], np.radians(rpy[0]), atol=1e-12)
    assert tr.meta["rotation_converted_from"] == "euler ZYX deg"


def test_joint_states_among_other_messages_and_the_written_stamps(tmp_path):
    from shiplift_cli.io import iter_mcap
    from shiplift_cli.io._ros import tf_msg

    p = tmp_path / "j.mcap"
    with open_mcap_writer(p) as w:
        w.write("/tf", "tf2_msgs/TFMessage", tf_msg(0.0, [("a", "b", np.eye(4))]), 0.0)
        w.write("/joint_states", "sensor_msgs/JointState",
                {"header": header(0.5, ""), "name": ["a"], "position": [1.0], "velocity": [],
                 "effort": []}, 0.5)
    assert read_joint_series(p).q.tolist() == [[1.0]]
    out = tmp_path / "w.mcap"
    write_joint_series(out, JointSeries([1.25, 2.5], [[1.0], [2.0]], None, ("a",)))
    msgs = list(iter_mcap(out))
    assert [m.log_time_ns for m in msgs] == [1_250_000_000, 2_500_000_000]
    assert [m.msg.header.frame_id for m in msgs] == ["", ""]
    assert [list(m.msg.effort) for m in msgs] == [[], []]
    odd = tmp_path / "legs.bin"
    assert write_joint_series(odd, JointSeries([0.0], [[1.0]]), "npz") == "npz"
    assert read_joint_series(odd).q.tolist() == [[1.0]]


def test_joint_states_on_a_missing_topic_name_the_topic_option(tmp_path):
    p = tmp_path / "j.mcap"
    write_joint_series(p, JointSeries([0.0, 1.0], [[0.0], [1.0]], None, ("a",), {}))
    with pytest.raises(FileFormatError, match=r"no sensor_msgs/JointState messages on --topic "
                                              r"/nope; the file has /joint_states"):
        read_joint_series(p, topic="/nope")
    assert read_joint_series(p, topic="/joint_states").names == ("a",)
