"""Point-to-point arm motions (paper III-E3): cubic polynomials, SLERP, joint-space cubics.

* Task space: a third-order polynomial per axis for the gripper position with zero end
  velocities, and SLERP (:func:`shiplift_cli.spatial.slerp`) for the orientation,
  driven by the same cubic time scaling s(t) = 3 tau^2 - 2 tau^3 (tau = t / T), so both start and
  stop at rest. Each sample is mapped to joints by the analytic IK, keeping the branch
  continuous, and to joint velocities by the pseudo-inverse of the Jacobian (eq. 22).
* Joint space: the same cubic per joint.
* 5-DOF top grasp: position cubic with the gripper facing down, and the cubic on q5 (wrist
  rotate), the one joint that turns the gripper about its axis (the paper's method).

Every function returns an :class:`ArmTrajectory`: the task series (pose of ee_gripper_link in
the base frame, and its twist [v; omega] in the base frame) and the joint series (q, qd) of the
same samples. The pose is the FK of q (what the arm does), the twist is J(q) qd.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, LimitError
from ..spatial import eta_from_H, rotvec_from_matrix, slerp
from ._ik import ik_batch, ik_path, top_grasp_pose
from ._kinematics import fk, jacobian, pinv
from ._model import ArmModel

__all__ = ["ArmTrajectory", "cubic_time_scaling", "task_trajectory", "joint_trajectory",
           "top_grasp_trajectory", "sample_times"]


@dataclass(frozen=True, eq=False)
class ArmTrajectory:
    """Task and joint series of one arm motion, sampled at times t.

    Attributes
    ----------
    t : ndarray, shape (N,)  [s]
    H : ndarray, shape (N, 4, 4)  H_0_g, gripper in the base frame.
    pose : ndarray, shape (N, 6)  eta = [x, y, z, roll, pitch, yaw] of H [m, rad] (ZYX).
    twist : ndarray, shape (N, 6)  [v; omega] of the gripper in the base frame [m/s, rad/s].
    q, qd : ndarray, shape (N, J)  Joint angles [rad] and velocities [rad/s], Interbotix names.
    joint_names : tuple of str
    meta : dict  Parameters of the motion.
    """

    t: np.ndarray
    H: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    joint_names: tuple
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return self.t.size


def sample_times(duration: float, rate: float) -> np.ndarray:
    """Sample times 0, 1/rate, ..., duration [s] (the end point included)."""
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a finite number > 0 s, got {duration}")
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"rate must be a finite number > 0 Hz, got {rate}")
    n = max(int(round(duration * rate)), 1) + 1
    return np.linspace(0.0, duration, n)


def cubic_time_scaling(t, duration: float):
    """Cubic with zero end velocities: s = 3 tau^2 - 2 tau^3, tau = t / T in [0, 1].

    Returns s (...,) in [0, 1] and ds/dt (...,) [1/s]. A third-order polynomial per axis from
    x0 to x1 at rest at both ends is x0 + s (x1 - x0) (III-E3).
    """
    tau = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)
    return tau * tau * (3.0 - 2.0 * tau), 6.0 * tau * (1.0 - tau) / duration


def _check_speed(model: ArmModel, qd: np.ndarray, duration: float):
    ratio = np.max(np.abs(qd), axis=0) / model.qd_max
    j = int(np.argmax(ratio))
    if ratio[j] > 1.0:
        raise LimitError(
            f"{model.name}: {model.joint_names[j]} would turn at {ratio[j] * model.qd_max[j]:.3f} "
            f"rad/s, over its {model.qd_max[j]:.3f} rad/s limit; make the duration at least "
            f"{duration * ratio[j]:.2f} s")


def _finish(model, t, q, qd, meta, duration, check_speed) -> ArmTrajectory:
    if check_speed:
        _check_speed(model, qd, duration)
        if t.size > 1:   # a jump between samples (a path through a singularity)
            step = np.abs(np.diff(q, axis=0)) / (np.diff(t)[:, None] * model.qd_max)
            i, j = np.unravel_index(int(np.argmax(step)), step.shape)
            if step[i, j] > 1.5:
                raise LimitError(
                    f"{model.name}: {model.joint_names[j]} jumps by "
                    f"{abs(q[i + 1, j] - q[i, j]):.3f} rad between t = {t[i]:.3f} and "
                    f"{t[i + 1]:.3f} s (the path passes through or near a singularity); "
                    "change the start or goal orientation, or move in joint space")
    Hq = fk(model, q)
    twist = np.einsum("nij,nj->ni", jacobian(model, q), qd)
    meta = dict(meta, model=model.name, duration=duration, frame_id="base_link",
                child_frame_id="ee_gripper_link")
    return ArmTrajectory(t, Hq, eta_from_H(Hq), twist, q, qd, model.joint_names, meta)


def task_trajectory(model: ArmModel, H_from, H_to, duration: float, rate: float = 100.0, *,
                    q_ref=None, orientation: str = "exact", orientation_tol: float = 1e-5,
                    check_speed: bool = True) -> ArmTrajectory:
    """Straight-line Cartesian motion: cubic per position axis + SLERP with the cubic scaling.

    Parameters
    ----------
    H_from, H_to : array-like, shape (4, 4)  Start and goal gripper poses H_0_g.
    duration : float  [s]
    rate : float  [Hz]
    q_ref : array-like, shape (J,), optional  Configuration the start branch is chosen near
        (e.g. the arm's current one); default home.
    orientation, orientation_tol : As in :func:`~shiplift_cli.arm.ik_batch` (``exact``,
        ``nearest`` or ``top``; [rad]).
        For the 5-DOF arm ``top`` uses :func:`top_grasp_trajectory` (the cubic on q5).
    check_speed : bool  Raise :class:`LimitError` if a joint would exceed ``qd_max``.

    Raises
    ------
    OutOfReachError, JointLimitError, OrientationError  For the first sample without a solution.
    LimitError  A joint speed over its limit (with the duration that would do).
    """
    H0, H1 = np.asarray(H_from, dtype=float), np.asarray(H_to, dtype=float)
    if H0.shape != (4, 4) or H1.shape != (4, 4):
        raise InputError(f"start and goal must be (4, 4) poses, got {H0.shape}, {H1.shape}")
    if model.dof == 5 and orientation == "top":
        yaw = lambda H: math.atan2(-H[0, 1], H[1, 1])  # noqa: E731  (see top_grasp_pose)
        return top_grasp_trajectory(model, H0[:3, 3], yaw(H0), H1[:3, 3], yaw(H1), duration,
                                    rate, q_ref=q_ref, check_speed=check_speed)
    t = sample_times(duration, rate)
    s, sd = cubic_time_scaling(t, duration)
    p0, p1 = H0[:3, 3], H1[:3, 3]
    p = p0 + s[:, None] * (p1 - p0)                       # cubic per axis, zero end velocity
    v = sd[:, None] * (p1 - p0)
    R = slerp(H0[:3, :3], H1[:3, :3], s)                  # SLERP at the cubic scaling
    axis_angle = rotvec_from_matrix(H0[:3, :3].T @ H1[:3, :3])  # in the start frame
    w = sd[:, None] * (H0[:3, :3] @ axis_angle)           # omega in the base frame (constant axis)
    H = np.zeros((t.size, 4, 4))
    H[:, :3, :3], H[:, :3, 3], H[:, 3, 3] = R, p, 1.0
    q_start = model.q_home if q_ref is None else np.asarray(q_ref, dtype=float)
    q = ik_path(model, H, q_start, orientation=orientation, orientation_tol=orientation_tol, t=t)
    if model.dof == 6:
        # at a wrist singularity (sin theta5 = 0, e.g. Interbotix home) only q4 +/- q6 is fixed;
        # take q4 from the neighbouring sample so the path does not jump there
        th5 = model.theta_from_q(q)[:, 4]
        sing = np.flatnonzero(np.abs(np.sin(th5)) < 1e-9)
        if sing.size and t.size > 1:
            nb = np.where(sing + 1 < t.size, sing + 1, sing - 1)
            r2 = ik_batch(model, H[sing], q[nb], orientation=orientation)
            if r2.success.all():
                q[sing] = r2.q
    qd = np.einsum("nij,nj->ni", pinv(jacobian(model, q)), np.hstack([v, w]))  # eq. 22
    qd[[0, -1]] = 0.0
    meta = {"kind": "task", "orientation": orientation,
            "interpolation": "cubic per position axis, SLERP at cubic time scaling",
            "rate": rate}
    return _finish(model, t, q, qd, meta, duration, check_speed)


def joint_trajectory(model: ArmModel, q_from, q_to, duration: float, rate: float = 100.0, *,
                     check_speed: bool = True) -> ArmTrajectory:
    """Cubic per joint from q_from to q_to (J,) [rad], at rest at both ends."""
    q0, q1 = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    for name, qq in (("start", q0), ("goal", q1)):
        if qq.shape != (model.dof,):
            raise InputError(f"{name} needs {model.dof} joint angles, got shape {qq.shape}")
        out = (qq < model.q_min - 1e-9) | (qq > model.q_max + 1e-9)
        if out.any():
            j = int(np.argmax(out))
            raise LimitError(f"{model.name}: {name} {model.joint_names[j]} = {qq[j]:.4f} rad is "
                             f"outside [{model.q_min[j]:.4f}, {model.q_max[j]:.4f}]")
    t = sample_times(duration, rate)
    s, sd = cubic_time_scaling(t, duration)
    q = q0 + s[:, None] * (q1 - q0)
    qd = sd[:, None] * (q1 - q0)
    return _finish(model, t, q, qd, {"kind": "joint", "interpolation": "cubic per joint",
                                      "rate": rate}, duration, check_speed)


def top_grasp_trajectory(model: ArmModel, p_from, yaw_from: float, p_to, yaw_to: float,
                         duration: float, rate: float = 100.0, *, q_ref=None,
                         check_speed: bool = True) -> ArmTrajectory:
    """The paper's 5-DOF motion: gripper facing down, cubic per position axis, cubic on q5.

    Parameters
    ----------
    p_from, p_to : array-like, shape (3,)  Gripper positions [m].
    yaw_from, yaw_to : float  Gripper yaw at the ends [rad] (R = Rz(yaw) Ry(pi/2)); they fix q5
        at the ends, which then follows a cubic. (Also works for the 6-DOF arm, where the
        wrist-rotate joint takes the cubic.)
    """
    p0, p1 = np.asarray(p_from, dtype=float), np.asarray(p_to, dtype=float)
    t = sample_times(duration, rate)
    s, sd = cubic_time_scaling(t, duration)
    p = p0 + s[:, None] * (p1 - p0)
    v = sd[:, None] * (p1 - p0)
    q_start = model.q_home if q_ref is None else np.asarray(q_ref, dtype=float)
    ends = np.stack([top_grasp_pose(p0, yaw_from), top_grasp_pose(p1, yaw_to)])
    q_ends = ik_path(model, ends, q_start, orientation="top", t=np.array([0.0, duration]))
    H = top_grasp_pose(p, yaw_from)
    q = ik_path(model, H, q_ends[0], orientation="top", t=t)
    j = model.dof - 1                                     # wrist_rotate: the cubic on q5
    q[:, j] = q_ends[0, j] + s * (q_ends[1, j] - q_ends[0, j])
    qd_j = sd * (q_ends[1, j] - q_ends[0, j])
    if np.any((q[:, j] < model.q_min[j]) | (q[:, j] > model.q_max[j])):
        raise LimitError(f"{model.name}: {model.joint_names[j]} leaves its limits on the way")
    # the other joints: from the gripper velocity, with the wrist-rotate rate known
    Jm = jacobian(model, q)
    nu = np.hstack([v, np.zeros_like(v)])
    nu[:, 3:] = 0.0
    # orientation rate: rotation about the vertical from waist and wrist rotate only
    r2 = np.maximum(p[:, 0] ** 2 + p[:, 1] ** 2, 1e-12)
    q1d = (p[:, 0] * v[:, 1] - p[:, 1] * v[:, 0]) / r2
    nu[:, 3:] = Jm[:, 3:, 0] * q1d[:, None] + Jm[:, 3:, j] * qd_j[:, None]
    qd = np.einsum("nij,nj->ni", pinv(Jm), nu)
    qd[:, j] = qd_j
    qd[[0, -1]] = 0.0
    meta = {"kind": "top-grasp", "interpolation": "cubic per position axis, cubic on "
            f"{model.joint_names[j]}", "rate": rate}
    return _finish(model, t, q, qd, meta, duration, check_speed)
