"""Trajectories and joint series on disk: ``.npz``, ``.mcap`` (ROS 2) and ``.csv``.

* NumPy: named arrays plus a ``meta`` JSON string. Trajectory: ``t (N,)``, ``pose (N,6)``,
  ``twist (N,6)``; joint series: ``t``, ``q (N,J)``, ``qd (N,J)``, ``names``.
* MCAP: trajectory as ``geometry_msgs/PoseStamped`` + ``geometry_msgs/TwistStamped``
  (frame ``n``, the body is ``t``), joint series as ``sensor_msgs/JointState``; ``meta`` is an
  MCAP Metadata record named ``shiplift``.
* CSV (export for spreadsheets): a ``# meta: {json}`` line, a header line, one row per sample.

``pose`` rows are eta = [x, y, z, roll, pitch, yaw] [m, rad] (ZYX); ``twist`` rows are
[v; omega]: the linear velocity of the body origin and its angular velocity, both expressed in the
parent frame [m/s, rad/s]. omega is *not* the Euler-angle rates (see
:func:`shiplift_cli.spatial.omega_from_euler_rates`).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import FileFormatError, InputError
from ..spatial import ROTATION_FORMS, check_euler_order, euler_from_quat, quat_from_euler, rpy_from_rotation
from ._atomic import atomic_output, is_stdio, open_input
from ._mcap import MCAP_MAGIC, McapContents, header, iter_mcap, open_mcap_writer, stamp_to_s

FORMATS = ("npz", "mcap", "csv")
POSE_TOPIC = "/ship/deck_pose"
TWIST_TOPIC = "/ship/deck_twist"
JOINT_TOPIC = "/joint_states"
POSE_COLUMNS = ("x", "y", "z", "roll", "pitch", "yaw")
TWIST_COLUMNS = ("vx", "vy", "vz", "wx", "wy", "wz")


@dataclass(frozen=True)
class Trajectory:
    """A 6-DOF pose series of frame ``child_frame_id`` in frame ``frame_id``.

    Attributes
    ----------
    t : ndarray, shape (N,)  Time [s].
    pose : ndarray, shape (N, 6)  eta = [x, y, z, roll, pitch, yaw] [m, rad].
    twist : ndarray, shape (N, 6) or None  [v; omega] in the parent frame [m/s, rad/s].
    meta : dict  Units, frames, generator parameters, tool version.
    """

    t: np.ndarray
    pose: np.ndarray
    twist: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    frame_id: str = "n"
    child_frame_id: str = "t"

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        pose = np.asarray(self.pose, dtype=float)
        if t.ndim != 1 or pose.shape != (t.size, 6):
            raise InputError(f"trajectory needs t (N,) and pose (N, 6); got {t.shape}, {pose.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "pose", pose)
        if self.twist is not None:
            tw = np.asarray(self.twist, dtype=float)
            if tw.shape != pose.shape:
                raise InputError(f"twist must have shape {pose.shape}, got {tw.shape}")
            object.__setattr__(self, "twist", tw)

    def __len__(self) -> int:
        return self.t.size


@dataclass(frozen=True)
class JointSeries:
    """Joint positions (and velocities) over time, with joint names.

    Attributes
    ----------
    t : ndarray, shape (N,)  Time [s].
    q : ndarray, shape (N, J)  Positions [rad] or [m] (prismatic).
    qd : ndarray, shape (N, J) or None  Velocities [rad/s] or [m/s].
    names : tuple of str, length J
    meta : dict
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None = None
    names: tuple = ()
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        q = np.asarray(self.q, dtype=float)
        if t.ndim != 1 or q.ndim != 2 or q.shape[0] != t.size:
            raise InputError(f"joint series needs t (N,) and q (N, J); got {t.shape}, {q.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)
        names = tuple(str(n) for n in self.names) or tuple(f"j{i + 1}" for i in range(q.shape[1]))
        if len(names) != q.shape[1]:
            raise InputError(f"{len(names)} joint names for {q.shape[1]} joints")
        object.__setattr__(self, "names", names)
        if self.qd is not None:
            qd = np.asarray(self.qd, dtype=float)
            if qd.shape != q.shape:
                raise InputError(f"qd must have shape {q.shape}, got {qd.shape}")
            object.__setattr__(self, "qd", qd)

    def __len__(self) -> int:
        return self.t.size


def base_meta(**kw) -> dict:
    """The ``meta`` every shiplift file carries: tool version, units and frames, plus ``kw``."""
    m = {"tool": f"shiplift {__version__}", "units": "SI (m, rad, s)",
         "euler": "ZYX: R = Rz(yaw) Ry(pitch) Rx(roll)"}
    m.update(kw)
    return m


# ---------------------------------------------------------------- format detection

def sniff(head: bytes) -> str | None:
    """The format of a file from its first bytes: 'mcap', 'npz', 'npy', 'csv' or None."""
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(b"PK\x03\x04") or head.startswith(b"PK\x05\x06"):
        return "npz"
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    lines = head[:256].lstrip().split(b"\n")
    if lines[0].startswith((b"t,", b"time,")):
        return "csv"
    if lines[0].startswith(b"#"):
        try:
            lines[0].decode("utf-8")
            return "csv"
        except UnicodeDecodeError as exc:
            if len(lines) == 1 and exc.start >= len(lines[0]) - 3:
                return "csv"  # a long first line, cut inside a character
        # a comment with a stray Latin-1 byte (a logger's name): the header line decides
        if any(ln.startswith((b"t,", b"time,")) for ln in lines[1:]):
            return "csv"
    return None


def output_format(path, fmt: str | None = None, default_stdout: str = "mcap") -> str:
    """Format for an output path: an explicit ``fmt``, the suffix, or ``default_stdout`` for ``-``."""
    if str(path) == "":
        raise InputError("the output name is empty; give a file name (e.g. -o out.npz) or - "
                         "for stdout")
    suffix = "" if is_stdio(path) else Path(path).suffix.lower().lstrip(".")
    if fmt:
        if fmt not in FORMATS:
            raise InputError(f"--format {fmt!r}: choose one of {', '.join(FORMATS)}")
        if suffix in FORMATS and suffix != fmt:
            raise InputError(f"--format {fmt} with {path}: the name says .{suffix}; make them "
                             "agree (or drop --format)")
        return fmt
    if is_stdio(path):
        return default_stdout
    if Path(path).is_dir():
        raise InputError(f"{path}: is a folder; give a file name inside it")
    if suffix not in FORMATS:
        raise InputError(f"{path}: unknown output suffix {'.' + suffix if suffix else '(none)'}; "
                         "use .npz, .mcap or .csv")
    return suffix


def _open_sniffed(src):
    f = open_input(src)
    head = f.peek(512)[:512]
    kind = sniff(head)
    name = "stdin" if is_stdio(src) else str(src)
    if kind is None:
        if not is_stdio(src):
            f.close()
        if not head:
            raise FileFormatError(f"{name}: empty input; expected an MCAP, NumPy .npz or CSV file")
        raise FileFormatError(f"{name}: not an MCAP, NumPy .npz or CSV file (unrecognised first "
                              "bytes); check the path or regenerate it")
    return f, kind, name


def _load_npz(f, name) -> tuple[dict, dict]:
    data = f.read()
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:
        raise FileFormatError(f"{name}: damaged .npz ({type(exc).__name__}: {exc})") from exc
    meta = _parse_meta(str(arrays.pop("meta")), name) if "meta" in arrays else {}
    return arrays, meta


def _parse_meta(text: str, name) -> dict:
    """The JSON object of a file's meta (units, scale, sea state). Damaged meta is refused: read
    as empty, a paper-scaled deck would be measured 100 times too small without a word."""
    try:
        meta = json.loads(text)
    except ValueError:
        meta = None
    if not isinstance(meta, dict):
        raise FileFormatError(f"{name}: its meta is not a JSON object ({text[:40]!r}); repair "
                              "it or rewrite the file with the command that made it")
    return meta


def save_npz(dest, arrays: dict, meta: dict) -> None:
    """Write named arrays and a ``meta`` JSON string to ``dest`` (path or ``-``), atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    with atomic_output(dest) as f:
        f.write(buf.getvalue())


def load_npz(src) -> tuple[dict, dict]:
    """Read named arrays and the ``meta`` dict from an ``.npz`` path or ``-``."""
    f, kind, name = _open_sniffed(src)
    try:
        if kind != "npz":
            raise FileFormatError(f"{name}: expected a NumPy .npz file, found {kind}")
        return _load_npz(f, name)
    finally:
        if not is_stdio(src):
            f.close()


def _need(arrays: dict, keys, name):
    missing = [k for k in keys if k not in arrays]
    if missing:
        raise FileFormatError(f"{name}: missing array(s) {', '.join(missing)}; "
                              f"found {', '.join(sorted(arrays)) or 'none'}")


def _write_csv(dest, meta: dict, cols, data) -> None:
    """A ``# meta`` line, the header and one row per sample, each float in its shortest form
    that reads back to the same float64 (Python's ``repr``): a series checked against a limit
    before writing passes the same check after reading (``%.10g`` could move a clipped leg a
    float past its speed limit)."""
    rows = np.hstack(data).tolist()
    text = "\n".join(["# meta: " + json.dumps(meta, sort_keys=True), ",".join(cols),
                      *(",".join(map(repr, r)) for r in rows)])
    with atomic_output(dest) as f:
        f.write((text + "\n").encode())


# ---------------------------------------------------------------- trajectories

def write_trajectory(dest, traj: Trajectory, fmt: str | None = None, *,
                     pose_topic: str = POSE_TOPIC, twist_topic: str = TWIST_TOPIC) -> str:
    """Write ``traj`` to ``dest`` (path or ``-``) as npz, mcap or csv; returns the format used."""
    fmt = output_format(dest, fmt)
    meta = dict(traj.meta, frame_id=traj.frame_id, child_frame_id=traj.child_frame_id)
    if fmt == "npz":
        arrays = {"t": traj.t, "pose": traj.pose}
        if traj.twist is not None:
            arrays["twist"] = traj.twist
        save_npz(dest, arrays, meta)
    elif fmt == "csv":
        cols = ["t", *POSE_COLUMNS] + (list(TWIST_COLUMNS) if traj.twist is not None else [])
        data = [traj.t[:, None], traj.pose] + ([traj.twist] if traj.twist is not None else [])
        _write_csv(dest, meta, cols, data)
    else:
        q = quat_from_euler(traj.pose[:, 3:])
        with open_mcap_writer(dest) as w:
            w.add_meta(meta)
            for i in range(len(traj)):
                t = traj.t[i]
                p = traj.pose[i]
                hdr = header(t, traj.frame_id)
                w.write(pose_topic, "geometry_msgs/PoseStamped", {
                    "header": hdr,
                    "pose": {"position": {"x": p[0], "y": p[1], "z": p[2]},
                             "orientation": dict(zip("xyzw", q[i]))}}, t)
                if traj.twist is not None:
                    v = traj.twist[i]
                    w.write(twist_topic, "geometry_msgs/TwistStamped", {
                        "header": hdr,
                        "twist": {"linear": dict(zip("xyz", v[:3])),
                                  "angular": dict(zip("xyz", v[3:]))}}, t)
    return fmt


def read_trajectory(src, *, pose_topic: str | None = None,
                    twist_topic: str | None = None) -> Trajectory:
    """Read a trajectory from an npz, mcap or csv file, or ``-`` (format from the first bytes).

    For MCAP, ``pose_topic`` defaults to ``/ship/deck_pose`` or else the first PoseStamped topic,
    ``twist_topic`` to the matching TwistStamped topic, if any.
    """
    f, kind, name = _open_sniffed(src)
    try:
        if kind == "npz":
            arrays, meta = _load_npz(f, name)
            _need(arrays, ("t", "pose"), name)
            tw = arrays.get("twist")
            return _traj(name, arrays["t"], _npz_pose(name, arrays["pose"], meta), tw, meta)
        if kind == "csv":
            return _read_traj_csv(f, name)
        if kind == "mcap":
            return _read_traj_mcap(f, src, name, pose_topic, twist_topic)
        raise FileFormatError(f"{name}: a bare .npy array is not a trajectory; save t, pose "
                              "(and twist) together in an .npz")
    finally:
        if not is_stdio(src):
            f.close()


def _numbers(name, **arrays) -> list:
    """The arrays as float64; a string, object or complex array is a FileFormatError naming
    it (numpy would drop a complex array's imaginary part with only a warning)."""
    out = []
    for key, a in arrays.items():
        if a is not None and np.iscomplexobj(a):
            raise FileFormatError(f"{name}: array {key!r} holds complex numbers; give real "
                                  "values (positions in m, angles in rad)")
        try:
            out.append(None if a is None else np.asarray(a, dtype=float))
        except (TypeError, ValueError):
            raise FileFormatError(f"{name}: array {key!r} holds {np.asarray(a).dtype} values, "
                                  "not numbers") from None
    return out


def _check_time(name, t: np.ndarray) -> None:
    """Samples of a series must come at strictly increasing times (rates, twists and
    resampling divide by the steps)."""
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        k = int(back[0]) + 1
        raise FileFormatError(f"{name}: time does not increase at sample {k} (t = {t[k]:.9g} s "
                              f"after {t[k - 1]:.9g} s); sort the samples and drop repeated "
                              "times")


def _traj(name, t, pose, twist, meta) -> Trajectory:
    t, pose = _numbers(name, t=t, pose=pose)
    if t.ndim != 1 or pose.ndim != 2 or pose.shape != (t.size, 6):
        raise FileFormatError(f"{name}: expected t (N,) and pose (N, 6), got {t.shape} and "
                              f"{pose.shape}")
    if t.size == 0:
        raise FileFormatError(f"{name}: holds no samples (t and pose are empty)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(pose))):
        raise FileFormatError(f"{name}: contains NaN or infinite values")
    _check_time(name, t)
    if twist is not None and np.shape(twist) != pose.shape:
        raise FileFormatError(f"{name}: twist has shape {np.shape(twist)}, expected {pose.shape}")
    return Trajectory(t, pose, twist, meta, meta.get("frame_id", "n"),
                      meta.get("child_frame_id", "t"))


# Rotation columns a CSV may give, by name (rad unless _deg); see :func:`_rotation_columns`.
ROTATION_COLUMNS = {
    ("roll", "pitch", "yaw"): ("euler", "ZYX", False),
    ("roll_deg", "pitch_deg", "yaw_deg"): ("euler", "ZYX", True),
    ("qx", "qy", "qz", "qw"): ("quat", None, False),
    ("rx", "ry", "rz"): ("rotvec", None, False),
    ("rx_deg", "ry_deg", "rz_deg"): ("rotvec", None, True),
    ("e1", "e2", "e3"): ("euler", None, False),
    ("e1_deg", "e2_deg", "e3_deg"): ("euler", None, True),
}


def _meta_rotation(name, meta):
    """(form, order, degrees) declared by meta['rotation'] ({"form": "euler" | "rotvec" |
    "quat", "order": "XYZ" (scipy's: upper case intrinsic, lower case extrinsic), "units":
    "rad" | "deg"}), or None."""

    r = meta.get("rotation") if isinstance(meta, dict) else None
    if r is None:
        return None
    if isinstance(r, str):
        r = {"form": r}
    if not isinstance(r, dict) or r.get("form", "euler") not in ROTATION_FORMS:
        raise FileFormatError(f"{name}: meta 'rotation' must be {{\"form\": "
                              f"{' | '.join(ROTATION_FORMS)}, \"order\": \"XYZ\", \"units\": "
                              f"\"rad\" | \"deg\"}}, got {r!r}")
    units = str(r.get("units", "deg" if r.get("degrees") else "rad")).lower()
    if units not in ("rad", "deg"):
        raise FileFormatError(f"{name}: meta rotation units must be rad or deg, got {units!r}")
    seq = r.get("order")
    if seq is not None:
        try:
            check_euler_order(seq)
        except ValueError as exc:
            raise FileFormatError(f"{name}: meta rotation: {exc}") from None
    return r.get("form", "euler"), seq, units == "deg"


def _rotation_columns(name, cols, meta):
    """The CSV's rotation columns and their form: (columns, form, Euler order, degrees).

    By name: roll,pitch,yaw (the angles about x, y, z; composed ZYX unless meta 'rotation'
    declares another order; rad, _deg for degrees), qx,qy,qz,qw (unit quaternion), rx,ry,rz
    (rotation vector, axis * angle), e1,e2,e3 (Euler angles in the sequence of the order that
    meta 'rotation' declares, needed for orders that repeat an axis). meta 'rotation'
    overrides the form, order and units.
    """
    declared = _meta_rotation(name, meta)
    found = [k for k in ROTATION_COLUMNS if all(c in cols for c in k)]
    if declared is not None:
        form = declared[0]
        match = [k for k in found if ROTATION_COLUMNS[k][0] == form] or (
            [k for k in found if ROTATION_COLUMNS[k][0] == "euler"] if form == "euler" else [])
        k = match[0] if match else next(iter(k for k in ROTATION_COLUMNS
                                            if ROTATION_COLUMNS[k][0] == form))
        deg = declared[2] or k[0].endswith("_deg")
        return list(k), form, declared[1] or "ZYX", deg
    if not found:
        sets = "; ".join(",".join(k) for k in ROTATION_COLUMNS)
        raise FileFormatError(f"{name}: CSV needs t,x,y,z and rotation columns, one of: {sets} "
                              f"(e1..e3 with meta rotation order); found {','.join(cols)}")
    k = found[0]
    form, seq, deg = ROTATION_COLUMNS[k]
    if form == "euler" and seq is None:
        raise FileFormatError(f"{name}: columns e1,e2,e3 need the Euler order in the meta line: "
                              '# meta: {"rotation": {"form": "euler", "order": "XYZ"}}')
    return list(k), form, seq, deg


def _xyz_to_sequence(name, values, form, seq):
    """Euler angles given as (about x, about y, about z) = (roll, pitch, yaw), put in the order
    of ``seq``'s axes (what scipy takes); other forms unchanged."""
    if form != "euler":
        return values
    axes = seq.lower()
    if len(set(axes)) != 3:
        raise FileFormatError(f"{name}: Euler order {seq} repeats an axis, so roll/pitch/yaw "
                              "do not name its angles: give them as e1,e2,e3 (CSV) in the "
                              "order's sequence")
    return values[:, ["xyz".index(a) for a in axes]]


def _to_rpy(name, values, form, seq, deg, meta):
    """ZYX [roll, pitch, yaw] [rad] from the file's rotation values (converted once here)."""

    try:
        rpy = rpy_from_rotation(values, form, seq, deg)
    except ValueError as exc:
        raise FileFormatError(f"{name}: {exc}") from None
    if isinstance(meta, dict):  # the poses are ZYX rad now: a copied meta must not say else
        meta.pop("rotation", None)
    if (form, seq or "ZYX", deg) != ("euler", "ZYX", False) and isinstance(meta, dict):
        meta["rotation_converted_from"] = (f"{form}" + (f" {seq}" if form == "euler" else "")
                                           + (" deg" if deg else " rad" if form != "quat"
                                              else " xyzw"))
    return rpy


def _npz_pose(name, pose, meta):
    """An npz 'pose': (N, 6) [x, y, z, 3 angles] or (N, 7) [x, y, z, qx, qy, qz, qw], in the
    form meta 'rotation' declares (default ZYX roll, pitch, yaw in rad), as eta (N, 6).

    Euler angles of an order with three distinct axes are given as roll, pitch, yaw (about
    x, y, z, as in eta; the order says how they compose); of an order that repeats an axis
    ("ZXZ"), in the order's sequence."""
    declared = _meta_rotation(name, meta)
    (pose,) = _numbers(name, pose=pose)
    if declared is None:
        if pose.ndim == 2 and pose.shape[1] == 7:
            declared = ("quat", None, False)
        else:
            return pose
    form, seq, deg = declared
    seq = seq or "ZYX"
    width = 4 if form == "quat" else 3
    if pose.ndim != 2 or pose.shape[1] != 3 + width:
        raise FileFormatError(f"{name}: pose with {form} rotations must have shape (N, "
                              f"{3 + width}), got {pose.shape}")
    rot = pose[:, 3:]
    if form == "euler" and len(set(seq.lower())) == 3:
        rot = _xyz_to_sequence(name, rot, form, seq)  # columns roll, pitch, yaw as in eta
    return np.hstack([pose[:, :3], _to_rpy(name, rot, form, seq, deg, meta)])


def _read_traj_csv(f, name) -> Trajectory:
    text = f.read().decode("utf-8", errors="replace")
    lines = text.splitlines()
    meta = {}
    if lines and lines[0].startswith("# meta:"):
        meta = _parse_meta(lines[0][len("# meta:"):], name)
        lines = lines[1:]
    lines = [ln for ln in lines if ln.strip() and not ln.startswith("#")]
    if not lines:
        raise FileFormatError(f"{name}: CSV has no header line")
    cols = [c.strip() for c in lines[0].split(",")]
    rot_cols, form, seq, deg = _rotation_columns(name, cols, meta)
    need = ["t", "x", "y", "z", *rot_cols]
    if any(c not in cols for c in need):
        raise FileFormatError(f"{name}: CSV needs the columns {','.join(need)}; found "
                              f"{','.join(cols)}")
    try:
        data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    except ValueError as exc:
        raise FileFormatError(f"{name}: malformed CSV ({exc})") from exc
    if data.shape[1] != len(cols):
        raise FileFormatError(f"{name}: rows have {data.shape[1]} values for {len(cols)} columns")
    ix = {c: i for i, c in enumerate(cols)}
    vals = data[:, [ix[c] for c in rot_cols]]
    if not rot_cols[0].startswith("e1"):
        vals = _xyz_to_sequence(name, vals, form, seq)
    rpy = _to_rpy(name, vals, form, seq, deg, meta)
    pose = np.hstack([data[:, [ix["x"], ix["y"], ix["z"]]], rpy])
    twist = data[:, [ix[c] for c in TWIST_COLUMNS]] if all(c in ix for c in TWIST_COLUMNS) else None
    return _traj(name, data[:, ix["t"]], pose, twist, meta)


def _wanted(topic: str, named: str | None, preferred: str, kept: dict) -> bool:
    """Whether to keep a message of ``topic``: the named topic only; else the preferred one, and
    any other until the preferred one has appeared (whose arrival drops the others kept)."""
    if named is not None:
        return topic == named
    if topic == preferred:
        for k in [k for k in kept if k != preferred]:
            del kept[k]
        return True
    return preferred not in kept


def _read_traj_mcap(f, src, name, pose_topic, twist_topic) -> Trajectory:
    """The named topics, or /ship/deck_pose (/ship/deck_twist) wherever its first message
    comes, else the first PoseStamped (TwistStamped) topic. A recording announces a channel
    with its first message, so until the preferred topic shows up every candidate is kept
    (7 and 6 floats a message)."""
    contents = McapContents({}, {})
    poses: dict[str, list] = {}
    twists: dict[str, list] = {}
    for m in iter_mcap(src, contents=contents, stream=f):
        if m.msgtype == "geometry_msgs/PoseStamped" and _wanted(m.topic, pose_topic, POSE_TOPIC,
                                                                poses):
            p, o = m.msg.pose.position, m.msg.pose.orientation
            poses.setdefault(m.topic, []).append((stamp_to_s(m.msg.header.stamp), p.x, p.y, p.z,
                                                  o.x, o.y, o.z, o.w, m.msg.header.frame_id))
        elif m.msgtype == "geometry_msgs/TwistStamped" and _wanted(m.topic, twist_topic,
                                                                   TWIST_TOPIC, twists):
            a, b = m.msg.twist.linear, m.msg.twist.angular
            twists.setdefault(m.topic, []).append((stamp_to_s(m.msg.header.stamp), a.x, a.y,
                                                   a.z, b.x, b.y, b.z))
    if not poses:
        found = ", ".join(f"{k} ({v})" for k, v in contents.topics.items()) or "no topics"
        want = f"topic {pose_topic}" if pose_topic else "geometry_msgs/PoseStamped topic"
        raise FileFormatError(f"{name}: no {want} found (has {found}); is it a trajectory?")
    rows = poses.get(POSE_TOPIC) or next(iter(poses.values()))
    tw = twists.get(TWIST_TOPIC) or next(iter(twists.values()), None)
    meta = dict(contents.meta)
    meta.setdefault("frame_id", rows[-1][8])
    arr = np.array([r[:8] for r in rows], dtype=float)
    t_p = arr[:, 0]
    pose = np.hstack([arr[:, 1:4], euler_from_quat(arr[:, 4:8])])
    twist = None
    if tw is not None:
        v = np.array(tw, dtype=float)
        t_v, twist = v[:, 0], v[:, 1:]
        if len(twist) != len(t_p) or not np.allclose(t_v, t_p):  # pair by time stamp
            twist = np.column_stack([np.interp(t_p, t_v, twist[:, k]) for k in range(6)])
    return _traj(name, t_p, pose, twist, meta)


# ---------------------------------------------------------------- joint series

def write_joint_series(dest, js: JointSeries, fmt: str | None = None, *,
                       topic: str = JOINT_TOPIC, frame_id: str = "") -> str:
    """Write a joint series as npz, mcap (``sensor_msgs/JointState``) or csv."""
    fmt = output_format(dest, fmt)
    meta = dict(js.meta)
    if fmt == "npz":
        arrays = {"t": js.t, "q": js.q, "names": np.array(js.names)}
        if js.qd is not None:
            arrays["qd"] = js.qd
        save_npz(dest, arrays, meta)
    elif fmt == "csv":
        cols = ["t", *js.names] + ([f"{n}_vel" for n in js.names] if js.qd is not None else [])
        data = [js.t[:, None], js.q] + ([js.qd] if js.qd is not None else [])
        _write_csv(dest, meta, cols, data)
    else:
        names = list(js.names)
        with open_mcap_writer(dest) as w:
            w.add_meta(meta)
            for i in range(len(js)):
                w.write(topic, "sensor_msgs/JointState", {
                    "header": header(js.t[i], frame_id), "name": names,
                    "position": js.q[i].tolist(),
                    "velocity": js.qd[i].tolist() if js.qd is not None else [],
                    "effort": []}, js.t[i])
    return fmt


def read_joint_series(src, *, topic: str | None = None, names=None) -> JointSeries:
    """Read a joint series from npz, csv or mcap (JointState; ``names`` selects and orders joints)."""
    f, kind, name = _open_sniffed(src)
    try:
        if kind == "npz":
            arrays, meta = _load_npz(f, name)
            _need(arrays, ("t", "q"), name)
            nm = tuple(str(n) for n in arrays.get("names", ()))
            js = JointSeries(*_numbers(name, t=arrays["t"], q=arrays["q"], qd=arrays.get("qd")),
                             nm, meta)
        elif kind == "mcap":
            js = _read_joints_mcap(f, src, name, topic)
        elif kind == "csv":
            js = _read_joints_csv(f, name)
        else:
            raise FileFormatError(f"{name}: a bare .npy is not a joint series; use .npz")
    finally:
        if not is_stdio(src):
            f.close()
    if len(js) == 0:
        raise FileFormatError(f"{name}: holds no samples (t and q are empty)")
    if not np.all(np.isfinite(js.q)):
        raise FileFormatError(f"{name}: joint positions contain NaN or infinite values")
    _check_time(name, np.asarray(js.t, dtype=float))
    if names is not None:
        names = tuple(names)
        missing = [n for n in names if n not in js.names]
        if missing:
            raise FileFormatError(f"{name}: joints {', '.join(missing)} not found (has "
                                  f"{', '.join(js.names)})")
        ix = [js.names.index(n) for n in names]
        js = JointSeries(js.t, js.q[:, ix], None if js.qd is None else js.qd[:, ix], names, js.meta)
    return js


def _read_joints_mcap(f, src, name, topic) -> JointSeries:
    contents = McapContents({}, {})
    T, Q, QD, names = [], [], [], None
    chosen = topic
    for m in iter_mcap(src, contents=contents, stream=f):
        if m.msgtype != "sensor_msgs/JointState":
            continue
        if chosen is None:
            chosen = m.topic
        if m.topic != chosen:
            continue
        n = tuple(m.msg.name)
        if names is None:
            names = n
        pos = dict(zip(n, m.msg.position))
        if not all(k in pos for k in names):
            continue  # a partial message (e.g. gripper only); skip
        vel = dict(zip(n, m.msg.velocity)) if len(m.msg.velocity) == len(n) else None
        T.append(stamp_to_s(m.msg.header.stamp))
        Q.append([pos[k] for k in names])
        QD.append([vel[k] for k in names] if vel else [np.nan] * len(names))
    if not T:
        found = ", ".join(f"{k} ({v})" for k, v in contents.topics.items()) or "no topics"
        if topic is not None:
            raise FileFormatError(f"{name}: no sensor_msgs/JointState messages on --topic "
                                  f"{topic}; the file has {found}")
        raise FileFormatError(f"{name}: no sensor_msgs/JointState messages found ({found})")
    QD = np.array(QD)
    return JointSeries(np.array(T), np.array(Q), None if np.isnan(QD).any() else QD, names,
                       dict(contents.meta))


def _read_joints_csv(f, name) -> JointSeries:
    text = f.read().decode("utf-8", errors="replace").splitlines()
    meta = {}
    if text and text[0].startswith("# meta:"):
        meta = _parse_meta(text[0][len("# meta:"):], name)
        text = text[1:]
    cols = [c.strip() for c in text[0].split(",")]
    if cols[0] != "t":
        raise FileFormatError(f"{name}: CSV's first column must be t")
    try:
        data = np.loadtxt(io.StringIO("\n".join(text[1:])), delimiter=",", ndmin=2)
    except ValueError as exc:
        raise FileFormatError(f"{name}: malformed CSV ({exc})") from exc
    if data.shape[1] != len(cols):
        raise FileFormatError(f"{name}: rows have {data.shape[1]} values for {len(cols)} columns")
    jn = [c for c in cols[1:] if not c.endswith("_vel")]
    ix = {c: i for i, c in enumerate(cols)}
    q = data[:, [ix[c] for c in jn]]
    qd = data[:, [ix[c + "_vel"] for c in jn]] if all(c + "_vel" in ix for c in jn) else None
    return JointSeries(data[:, 0], q, qd, tuple(jn), meta)

