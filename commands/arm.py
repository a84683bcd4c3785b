"""``shiplift arm``: Interbotix arm kinematics, IK in every branch, trajectories (III-D, III-E3)."""

from __future__ import annotations

import math

import typer

from . import _common
from ._common import console_for

app = typer.Typer(help="WidowX-250 6DOF / ViperX-300 5DOF kinematics (eq. 15-37) and motions. "
                  "Joint names and angles are Interbotix's, so the real arm's JointState "
                  "recordings work as they are; poses are ee_gripper_link in base_link.",
                  no_args_is_help=True)

MODEL = typer.Option("wx250s", "--model", "-m",
                     help="Arm model: wx250s (6DOF), vx300 (5DOF), or a model YAML file.")
QOPT = typer.Option(None, "--q", help="Joint angles [rad] in Interbotix order (waist, shoulder, "
                    "elbow, ...), space- or comma-separated, e.g. --q '0 -0.5 0.4 0 0.6 0'.")
JOINTS = typer.Argument(None, help="Joint series instead of --q: a sensor_msgs/JointState MCAP "
                        "(a recording of the real arm), .npz or .csv; '-' for stdin.")
POSE6 = tuple[float, float, float, float, float, float]
POSE6_METAVAR = "X Y Z ROLL PITCH YAW"
ORIENT = typer.Option("exact", "--orientation",
                      help="exact (default), nearest (5DOF: closest reachable orientation, the "
                      "error is reported) or top (gripper facing down, keeping the yaw).")
OTOL = typer.Option(1e-5, "--orientation-tol", min=0.0,
                    help="With --orientation exact (5DOF): the unreachable part of the orientation "
                    "accepted [rad].")
QREF = typer.Option(None, "--q-ref", help="Reference (current) joint angles [rad] that orders "
                    "the branches; default home (all zero).")


def _say(con, text: str) -> None:
    """Plain text (no rich markup: '[v; omega]' stays as it is), never wrapped."""
    con.print(text, markup=False, soft_wrap=True)


def _model(name: str):
    from shiplift_cli.arm import load_arm

    return load_arm(name)


def _parse_q(text: str, model, opt: str = "--q"):
    import numpy as np

    parts = text.replace(",", " ").split()
    try:
        q = np.array([float(p) for p in parts])
    except ValueError:
        raise typer.BadParameter(f"expected {model.dof} numbers [rad], got {text!r}",
                                 param_hint=opt) from None
    if q.size != model.dof:
        raise typer.BadParameter(f"{model.name} has {model.dof} joints "
                                 f"({', '.join(model.joint_names)}); got {q.size} values",
                                 param_hint=opt)
    if not np.all(np.isfinite(q)):
        raise typer.BadParameter(f"must be finite numbers, got {text!r}", param_hint=opt)
    return q


def _pose(eta, opt: str):
    import numpy as np

    from shiplift_cli.spatial import H_from_eta

    eta = np.asarray(eta, dtype=float)
    if not np.all(np.isfinite(eta)):
        raise typer.BadParameter("x y z roll pitch yaw must be finite", param_hint=opt)
    return H_from_eta(eta)


def _joint_input(model, q: str | None, joints: str | None, topic: str | None):
    """(t, q (N,J), qd or None, single) from --q or a joint-series file."""
    import numpy as np

    if (q is None) == (joints is None):
        raise typer.BadParameter("give joint angles with --q or a JOINTS file (not both)",
                                 param_hint="--q / JOINTS")
    _common.only_with(joints is not None and (joints == "-" or joints.lower().endswith(".mcap")),
                      "with an MCAP JOINTS recording", "topic")
    if q is not None:
        return np.zeros(1), _parse_q(q, model)[None], None, True
    from shiplift_cli.io import read_joint_series

    js = read_joint_series(joints, topic=topic, names=model.joint_names)
    return js.t, js.q, js.qd, False


def _warn_limits(model, q):
    import warnings

    import numpy as np

    from shiplift_cli.errors import ShipliftWarning

    out = (q < model.q_min - 1e-9) | (q > model.q_max + 1e-9)
    if out.any():
        n, j = np.argwhere(out)[0]
        r = np.radians(q)
        hint = ""
        if np.all((r >= model.q_min - 1e-9) & (r <= model.q_max + 1e-9)):
            hint = ("; degrees? every value is within the limits once read as degrees: the "
                    "angles are radians (multiply degrees by pi/180)")
        elif np.abs(q).max() > 2 * np.pi:
            hint = "; degrees? angles beyond 2 pi: the angles are radians"
        warnings.warn(f"{out.any(axis=1).sum()} sample(s) outside the joint limits, first "
                      f"{model.joint_names[j]} = {q[n, j]:.4f} rad (limits "
                      f"[{model.q_min[j]:.4f}, {model.q_max[j]:.4f}]){hint}", ShipliftWarning,
                      stacklevel=2)


def _fmt_pose(eta) -> str:
    eta = [0.0 if abs(v) < 5e-10 else float(v) for v in eta]   # no "-0.000000"
    return (f"x {eta[0]:+.6f}  y {eta[1]:+.6f}  z {eta[2]:+.6f} m   roll {eta[3]:+.6f}  "
            f"pitch {eta[4]:+.6f}  yaw {eta[5]:+.6f} rad")


@app.command()
def fk(
    joints: str | None = JOINTS,
    model: str = MODEL,
    q: str | None = QOPT,
    frames: bool = typer.Option(False, "--frames", help="Also list every DH frame's origin."),
    topic: str | None = typer.Option(None, "--topic", help="JointState topic in an MCAP "
                                        "input; default the first one."),
    output: str | None = typer.Option(None, "-o", "--output",
                                         help="Write the gripper poses (and twists, when the "
                                         "input has velocities) as a trajectory: .npz, .mcap "
                                         "or .csv; '-' streams MCAP."),
):
    """Forward kinematics (eq. 15-16): gripper pose from joint angles or a JointState recording.

    Prints x y z [m] and roll pitch yaw [rad] (ZYX) of ee_gripper_link in base_link.
    """
    import numpy as np

    from shiplift_cli import arm
    from shiplift_cli.io import Trajectory, base_meta, write_trajectory
    from shiplift_cli.spatial import eta_from_H

    m = _model(model)
    if output is not None:
        _common.check_series_output("-o", output)
    t, qq, qd, single = _joint_input(m, q, joints, topic)
    _warn_limits(m, qq)
    H = arm.fk(m, qq)
    eta = eta_from_H(H)
    twist = None if qd is None else np.einsum("nij,nj->ni", arm.jacobian(m, qq), qd)
    con = console_for(output)
    if single:
        _say(con, f"{m.name} gripper: {_fmt_pose(eta[0])}")
        if frames:
            Hf = arm.fk_frames(m, qq[0])
            for i, Hi in enumerate(Hf):
                label = "base {0}" if i == 0 else ("gripper {g}" if i == len(Hf) - 1
                                                   else f"DH frame {{{i}}}")
                p = Hi[:3, 3]
                _say(con, f"  {label:12s} at ({p[0]:+.6f}, {p[1]:+.6f}, {p[2]:+.6f}) m")
    else:
        lo, hi = eta[:, :3].min(axis=0), eta[:, :3].max(axis=0)
        _say(con, f"{joints}: {len(t)} samples, {t[-1] - t[0]:.3f} s; gripper x "
                  f"[{lo[0]:.4f}, {hi[0]:.4f}], y [{lo[1]:.4f}, {hi[1]:.4f}], z "
                  f"[{lo[2]:.4f}, {hi[2]:.4f}] m")
        _say(con, f"  first: {_fmt_pose(eta[0])}")
        _say(con, f"  last:  {_fmt_pose(eta[-1])}")
    if output is not None:
        meta = base_meta(stage="arm fk", **m.as_dict(), source_joints=joints or "--q")
        traj = Trajectory(t, eta, twist, meta, frame_id=f"{m.name}/base_link",
                          child_frame_id=f"{m.name}/ee_gripper_link")
        fmt = write_trajectory(output, traj, pose_topic=f"/{m.name}/ee_pose",
                               twist_topic=f"/{m.name}/ee_twist")
        _say(con, f"wrote {output} ({fmt}): {len(t)} pose(s)")


@app.command()
def ik(
    poses: str | None = typer.Argument(None, help="Pose trajectory instead of --pose (.npz, "
                                          ".mcap PoseStamped, .csv; '-' for stdin)."),
    model: str = MODEL,
    pose: POSE6 | None = typer.Option(None, "--pose", metavar=POSE6_METAVAR,
                                      help="Target x y z [m] roll pitch yaw [rad] (ZYX) of "
                                      "ee_gripper_link in base_link (spaces or commas)."),
    branch: str | None = typer.Option(None, "--branch", help="Only this branch: e.g. "
                                         "front-up-noflip (shoulder front|back, elbow up|down, "
                                         "wrist noflip|flip; 5DOF: front-up) or its index."),
    all_branches: bool = typer.Option(False, "--all-branches",
                                      help="List every solution inside the limits."),
    q_ref: str | None = QREF,
    orientation: str = ORIENT,
    orientation_tol: float = OTOL,
    output: str | None = typer.Option(None, "-o", "--output",
                                      help="Write the joint angles as a joint series: .npz, "
                                      ".mcap (sensor_msgs/JointState) or .csv."),
    skip_unreachable: bool = typer.Option(False, "--skip-unreachable", help="With a POSES "
                                          "file: leave out the poses without a solution "
                                          "instead of failing; the output holds the solved "
                                          "samples, its meta the indices of the unreachable "
                                          "ones (unreachable_samples) and a reachable mask."),
):
    """Analytic inverse kinematics (Pieper, eq. 23-37), every branch inside the joint limits.

    Solutions are ordered by distance to --q-ref. A pose file is solved in one vectorised
    batch, keeping the branch continuous from sample to sample.
    """
    import numpy as np

    from shiplift_cli import arm
    from shiplift_cli.io import JointSeries, base_meta, write_joint_series

    m = _model(model)
    if orientation not in ("exact", "nearest", "top"):
        raise typer.BadParameter("use exact, nearest or top", param_hint="--orientation")
    if output is not None:
        _common.check_series_output("-o", output)
    if (pose is None) == (poses is None):
        raise typer.BadParameter("give one target with --pose or a POSES file (not both)",
                                 param_hint="--pose / POSES")
    _common.only_with(poses is not None, "with a POSES file", "skip_unreachable")
    _common.only_with(orientation == "exact" and m.dof == 5,
                      "with --orientation exact on a 5-DOF arm (a 6-DOF arm reaches every "
                      "orientation)", "orientation_tol")
    _common.only_with(not all_branches, "without --all-branches (which lists every branch)",
                      "branch")
    qr = None if q_ref is None else _parse_q(q_ref, m, "--q-ref")
    names = arm.branch_names(m)
    if branch is not None and branch not in names and not (
            branch.isdigit() and int(branch) < len(names)):
        raise typer.BadParameter(f"unknown branch {branch!r} for {m.name}: use one of "
                                 f"{', '.join(sorted(names))} or 0-{len(names) - 1}",
                                 param_hint="--branch")
    con = console_for(output)
    meta = base_meta(stage="arm ik", **m.as_dict(), orientation=orientation, branch=branch)
    if pose is not None:
        res = arm.ik(m, _pose(pose, "--pose"), qr, branch=branch, orientation=orientation,
                     orientation_tol=orientation_tol)
        rows = list(zip(res.branches, res.solutions, strict=False)) if all_branches else \
            [(res.branches[0], res.q)]
        _say(con, f"{m.name}: {len(res)} solution(s) inside the limits; position error "
                  f"{res.position_error:.2e} m, orientation error {res.orientation_error:.2e} "
                  f"rad ({math.degrees(res.orientation_error):.3f} deg)")
        _say(con, "  " + " ".join(f"{n:>12s}" for n in ("branch", *m.joint_names)))
        for b, qq in rows:
            _say(con, "  " + f"{b:>12s} " + " ".join(f"{v:+12.6f}" for v in qq))
        if output is not None:
            js = JointSeries(np.zeros(1), res.q[None], None, m.joint_names, meta)
            fmt = write_joint_series(output, js, topic=f"/{m.name}/joint_states")
            _say(con, f"wrote {output} ({fmt})")
        return
    from shiplift_cli.io import read_trajectory
    from shiplift_cli.spatial import H_from_eta

    traj = read_trajectory(poses)
    H = H_from_eta(traj.pose)
    q = arm.ik_path(m, H, qr, branch=branch, orientation=orientation,
                    orientation_tol=orientation_tol, t=traj.t, skip_unreachable=skip_unreachable)
    ok = ~np.isnan(q[:, 0])
    if not ok.any():
        from shiplift_cli.errors import LimitError

        raise LimitError(f"{poses}: none of the {len(ok)} poses is reachable by {m.name}; "
                         "check the frame (poses of ee_gripper_link in base_link) and units")
    t, q = traj.t[ok], q[ok]
    qd = None
    if traj.twist is not None:
        qd = arm.joint_velocities(m, q, traj.twist[ok])
    bad = np.flatnonzero(~ok)
    if bad.size:
        import warnings

        from shiplift_cli.errors import ShipliftWarning
        from shiplift_cli.stewart._fk import sample_ranges

        warnings.warn(f"{poses}: {bad.size} of {len(ok)} poses unreachable, left out (samples "
                      f"{sample_ranges(bad)})", ShipliftWarning, stacklevel=1)
        meta = dict(meta, unreachable_samples=bad.tolist(), reachable=ok.tolist())
    _say(con, f"{poses}: {int(ok.sum())} of {len(traj)} poses solved; joint ranges " + ", ".join(
        f"{n} [{lo:+.3f}, {hi:+.3f}]" for n, lo, hi in
        zip(m.joint_names, q.min(axis=0), q.max(axis=0), strict=False)) + " rad")
    if output is not None:
        js = JointSeries(t, q, qd, m.joint_names, dict(meta, source_poses=poses))
        fmt = write_joint_series(output, js, topic=f"/{m.name}/joint_states")
        _say(con, f"wrote {output} ({fmt}): {len(t)} samples")


@app.command()
def jacobian(
    joints: str | None = JOINTS,
    model: str = MODEL,
    q: str | None = QOPT,
    frame: str = typer.Option("base", "--frame", help="base: v, omega in base_link (jacob0); "
                              "tool: in ee_gripper_link (jacobe)."),
    topic: str | None = typer.Option(None, "--topic", help="JointState topic in an MCAP."),
    output: str | None = typer.Option(None, "-o", "--output",
                                         help="Write J (N,6,J), manipulability and q to .npz."),
):
    """Geometric Jacobian [v; omega] (eq. 17-20), manipulability and conditioning.

    Rows vx vy vz [m/rad] and wx wy wz [1]; columns the joints.
    """
    import numpy as np

    from shiplift_cli import arm
    from shiplift_cli.io import base_meta, save_npz

    m = _model(model)
    if frame not in ("base", "tool"):
        raise typer.BadParameter("use base or tool", param_hint="--frame")
    if output is not None and not (output == "-" or output.lower().endswith(".npz")):
        raise typer.BadParameter("use a .npz file", param_hint="-o")
    _common.check_outputs(("-o", output, "binary"))
    t, qq, _, single = _joint_input(m, q, joints, topic)
    Jm = arm.jacobian(m, qq, frame)
    w = arm.manipulability(Jm)
    sv = np.linalg.svd(Jm, compute_uv=False)
    cond = np.where(sv[:, -1] > 0, sv[:, 0] / np.maximum(sv[:, -1], 1e-300), np.inf)
    con = console_for(output)
    if single:
        _say(con, f"{m.name} Jacobian ({frame} frame), rows [v; omega]:")
        _say(con, "      " + " ".join(f"{n[:12]:>12s}" for n in m.joint_names))
        for lab, row in zip(("vx", "vy", "vz", "wx", "wy", "wz"), Jm[0], strict=False):
            _say(con, f"  {lab:3s} " + " ".join(f"{v:+12.6f}" for v in row))
        _say(con, f"manipulability sqrt(det(J^T J)) = {w[0]:.6g}, condition number "
                  f"{cond[0]:.4g}" + ("  (singular)" if w[0] < 1e-9 else ""))
    else:
        _say(con, f"{joints}: {len(t)} samples; manipulability min {w.min():.4g}, max "
                  f"{w.max():.4g}; worst condition number {cond.max():.4g}")
    if output is not None:
        save_npz(output, {"t": t, "q": qq, "J": Jm, "manipulability": w, "cond": cond,
                          "names": np.array(m.joint_names)},
                 base_meta(stage="arm jacobian", **m.as_dict(), frame=frame,
                           rows="[vx, vy, vz, wx, wy, wz]"))
        _say(con, f"wrote {output}")


def write_arm_trajectory(dest, tr, model, meta: dict) -> str:
    """Task and joint series in one file: .npz (t, pose, twist, q, qd, names) or .mcap."""
    import numpy as np

    from shiplift_cli.io import header, open_mcap_writer, output_format, save_npz
    from shiplift_cli.spatial import quat_from_euler

    fmt = output_format(dest)
    if fmt == "npz":
        save_npz(dest, {"t": tr.t, "pose": tr.pose, "twist": tr.twist, "q": tr.q, "qd": tr.qd,
                        "names": np.array(tr.joint_names)}, meta)
        return fmt
    if fmt != "mcap":
        raise typer.BadParameter("use .npz or .mcap (they hold the task and joint series)",
                                 param_hint="-o")
    base, tool = f"{model.name}/base_link", f"{model.name}/ee_gripper_link"
    quat = quat_from_euler(tr.pose[:, 3:])
    names = list(tr.joint_names)
    with open_mcap_writer(dest) as w:
        w.add_meta(dict(meta, frame_id=base, child_frame_id=tool))
        for i in range(len(tr)):
            t, p, v = float(tr.t[i]), tr.pose[i], tr.twist[i]
            w.write(f"/{model.name}/ee_pose", "geometry_msgs/PoseStamped", {
                "header": header(t, base),
                "pose": {"position": dict(zip("xyz", p[:3], strict=False)),
                         "orientation": dict(zip("xyzw", quat[i], strict=False))}}, t)
            w.write(f"/{model.name}/ee_twist", "geometry_msgs/TwistStamped", {
                "header": header(t, base),
                "twist": {"linear": dict(zip("xyz", v[:3], strict=True)),
                          "angular": dict(zip("xyz", v[3:], strict=True))}}, t)
            w.write(f"/{model.name}/joint_states", "sensor_msgs/JointState", {
                "header": header(t, ""), "name": names, "position": tr.q[i].tolist(),
                "velocity": tr.qd[i].tolist(), "effort": []}, t)
    return fmt


@app.command()
def trajectory(
    from_: POSE6 = typer.Option(..., "--from", metavar=POSE6_METAVAR,
                                help="Start pose x y z [m] roll pitch yaw [rad] (spaces or "
                                "commas)."),
    to: POSE6 = typer.Option(..., "--to", metavar=POSE6_METAVAR,
                             help="Goal pose x y z [m] roll pitch yaw [rad]."),
    duration: float = typer.Option(..., "--duration", help="Length of the motion T [s]."),
    output: str = typer.Option(..., "-o", "--output", help="Task + joint series: .npz or "
                               ".mcap (PoseStamped, TwistStamped, JointState); '-' streams MCAP."),
    model: str = MODEL,
    rate: float = typer.Option(100.0, "--rate", help="Sample rate [Hz]."),
    space: str = typer.Option("task", "--space", help="task: cubic per axis + SLERP (III-E3); "
                              "joint: cubic per joint between the IK solutions of the ends."),
    orientation: str = ORIENT,
    orientation_tol: float = OTOL,
    q_ref: str | None = QREF,
):
    """Point-to-point gripper motion, at rest at both ends, as task and joint series.

    task: cubic per position axis and SLERP with the cubic time scaling, solved by IK sample by
    sample (branch kept continuous). For the 5DOF arm, --orientation top gives the paper's
    top grasp with the cubic on wrist_rotate (q5).
    """
    import numpy as np

    from shiplift_cli import arm
    from shiplift_cli.io import base_meta

    from ._common import positive

    m = _model(model)
    positive("--duration", duration)
    positive("--rate", rate)
    if space not in ("task", "joint"):
        raise typer.BadParameter("use task or joint", param_hint="--space")
    if orientation not in ("exact", "nearest", "top"):
        raise typer.BadParameter("use exact, nearest or top", param_hint="--orientation")
    _common.only_with(orientation == "exact" and m.dof == 5,
                      "with --orientation exact on a 5-DOF arm (a 6-DOF arm reaches every "
                      "orientation)", "orientation_tol")
    if _common.check_series_output("-o", output) not in ("npz", "mcap"):
        raise typer.BadParameter("use .npz or .mcap (they hold the task and joint series)",
                                 param_hint="-o")
    if duration * rate > 1e6:
        raise typer.BadParameter("more than a million samples; lower --rate or --duration",
                                 param_hint="--rate")
    _common.check_samples(max(int(round(duration * rate)), 1) + 1, duration, rate, 3)
    qr = None if q_ref is None else _parse_q(q_ref, m, "--q-ref")
    H0, H1 = _pose(from_, "--from"), _pose(to, "--to")
    if space == "task":
        tr = arm.task_trajectory(m, H0, H1, duration, rate, q_ref=qr, orientation=orientation,
                                 orientation_tol=orientation_tol)
    else:
        q0 = arm.ik(m, H0, qr, orientation=orientation, orientation_tol=orientation_tol).q
        q1 = arm.ik(m, H1, q0, orientation=orientation, orientation_tol=orientation_tol).q
        tr = arm.joint_trajectory(m, q0, q1, duration, rate)
    meta = base_meta(stage="arm trajectory", **{**m.as_dict(), **tr.meta}, space=space,
                     start=list(from_), goal=list(to))
    fmt = write_arm_trajectory(output, tr, m, meta)
    con = console_for(output)
    peak = np.abs(tr.qd).max(axis=0)
    j = int(np.argmax(peak / m.qd_max))
    _say(con, f"wrote {output} ({fmt}): {len(tr)} samples at {rate:g} Hz over {duration:g} s; "
              f"peak gripper speed {np.linalg.norm(tr.twist[:, :3], axis=1).max():.4f} m/s, "
              f"fastest joint {m.joint_names[j]} {peak[j]:.3f} rad/s")
