"""The parts of the Fig. 12 loop (paper III-E2/3), each small enough to read on its own.

:func:`shiplift_cli.control.compensation.simulate` runs them once per cycle:

* :class:`PlatformEstimator`: Algorithm 3 on the noisy leg feedback, warm-started where the
  platform is heading, and the tool twist from eq. 14 with low-passed leg rates;
* :class:`SegmentRunner`: which segment of the task runs, its start and goal fixed when it
  starts, and its reference: a cubic per axis plus SLERP (III-E3), or a cubic per joint;
* :func:`desired_joints` and :func:`fig12_command`: the desired gripper pose in the arm base,
  IK, and q_dot = J^+ nu_d^0 + K_p (q_d - q) - J^+ nu_t^0;
* :class:`Hand`: the gripper's actions, scored against the truth;
* :class:`Recorder` and :func:`truth_of_run`: what every cycle saw, and afterwards the true
  poses and errors, all at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..arm import fk, ik, jacobian, pinv
from ..errors import LimitError
from ..spatial import (
    H_from_eta,
    H_from_Rp,
    H_inv,
    angle_between,
    matrix_from_rotvec,
    rotvec_from_matrix,
)
from ..stewart import fk_step, leg_lengths, pose_jacobian, twist_from_leg_rates
from .feedforward import base_twist_at_gripper

__all__ = ["PlatformEstimator", "SegmentRunner", "IKJump", "desired_joints", "check_jump",
           "fig12_command", "saturate", "Hand", "Grasp", "Place", "Recorder", "truth_of_run",
           "exact_fk",
           "pinv_solve", "scaling", "reference"]


class IKJump(LimitError):
    """The IK solution jumped between two cycles (a branch change): the arm must stop."""


def scaling(tau: float, T: float) -> tuple[float, float]:
    """Cubic time scaling s = 3 r^2 - 2 r^3 and its rate, r = tau/T clipped to [0, 1] (III-E3)."""
    if T <= 0:
        return 1.0, 0.0
    r = min(max(tau / T, 0.0), 1.0)
    return 3 * r * r - 2 * r**3, (6 * r - 6 * r * r) / T


def reference(H0, H1, rotvec, s, sd):
    """Pose and twist [v; omega] (in the segment frame) at scaling s, s_dot.

    SLERP between R0 and R1 is R0 exp(s [r]) with r the rotation vector of R0^T R1.
    """
    p = H0[:3, 3] + s * (H1[:3, 3] - H0[:3, 3])
    R = H0[:3, :3] @ matrix_from_rotvec(s * rotvec)  # SLERP
    v = sd * (H1[:3, 3] - H0[:3, 3])
    w = sd * (H0[:3, :3] @ rotvec)
    return H_from_Rp(R, p), np.r_[v, w]


def exact_fk(geom, q, eta, tol: float = 1e-10, max_iter: int = 8) -> np.ndarray:
    """Newton's method on q(eta) = q from a close guess: the plant's true pose (scoring only).

    The measured pose goes through Algorithm 3 like on the real platform; the truth only needs
    to be exact, and from the previous cycle's pose two Newton steps reach 1e-10 m.
    """

    eta = np.array(eta, dtype=float)
    for _ in range(max_iter):
        r = q - leg_lengths(geom, eta)
        if float(np.max(np.abs(r))) < tol:
            break
        eta = eta + np.linalg.solve(pose_jacobian(geom, eta), r[..., None])[..., 0]
    return eta


@dataclass
class PlatformEstimator:
    """The tool pose and twist the loop believes, from leg feedback only (eq. 14)."""

    geom: object
    lm: object              # LMOptions of Algorithm 3
    dt: float
    twist_filter: float
    eta_meas: np.ndarray    # pose of {t} in {b}
    legs_prev: np.ndarray
    eta_rate: np.ndarray = field(default_factory=lambda: np.zeros(6))
    twist_f: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def update(self, k: int, legs_meas) -> np.ndarray:
        """One cycle's measurement; returns the measured pose eta of {t} in {b}."""
        dt = self.dt
        # Algorithm 3 warm-started where the platform is heading (the last pose plus the last
        # rate): one LM iteration instead of two on most cycles
        guess = self.eta_meas + self.eta_rate * dt if k > 1 else self.eta_meas
        r_meas = fk_step(self.geom, legs_meas, guess, self.lm)
        if r_meas.converged[0]:
            self.eta_rate = (r_meas.pose[0] - self.eta_meas) / dt
            self.eta_meas = r_meas.pose[0]
        qd_legs = (legs_meas - self.legs_prev) / dt if k else np.zeros(6)
        self.legs_prev = legs_meas
        tw = twist_from_leg_rates(self.geom, self.eta_meas, qd_legs)
        self.twist_f = self.twist_filter * self.twist_f + (1 - self.twist_filter) * tw
        return self.eta_meas


class SegmentRunner:
    """The task's segments in turn; each one's start and goal are fixed when it starts."""

    def __init__(self, segs, rig, q_start):
        self.segs, self.rig, self.q_start = segs, rig, q_start
        self.i, self.t0, self.seg = 0, 0.0, segs[0]
        self.H0 = self.goal = self.rotvec = None
        self.q0 = self.q1 = None

    def advance(self, t: float) -> float:
        """Time into the running segment [s], after moving on when the last one is over."""
        seg = self.seg
        tau = t - self.t0
        seg_len = seg.duration + (self.rig.gripper_time if seg.action else 0.0)
        if tau >= seg_len - 1e-9 and self.i + 1 < len(self.segs):
            self.i += 1
            self.t0, tau = t, 0.0
            self.seg = self.segs[self.i]
            self.H0 = None
        return tau

    def begin(self, t, q_d_prev, H_n_t_meas, H_0_g_meas, events) -> None:
        """Fix start and goal of a segment that starts now (LimitError: no IK for its goal)."""
        seg, rig, arm = self.seg, self.rig, self.rig.arm
        if self.H0 is None and seg.joint:  # a joint-space move: from the last goal to the IK
            self.q0 = q_d_prev.copy()
            self.q1 = (self.q_start.copy() if seg.H_to is None
                       else ik(arm, H_inv(rig.H_t_0) @ seg.H_to, self.q0).q)
            self.H0 = rig.H_t_0 @ fk(arm, self.q0)
            events.append((t, f"segment {seg.name} (ship, joint space)"))
        if self.H0 is None:
            if seg.H_from is not None:
                self.H0 = seg.H_from
            elif seg.frame == "n":
                self.H0 = H_n_t_meas @ rig.H_t_0 @ H_0_g_meas
            else:
                self.H0 = rig.H_t_0 @ H_0_g_meas
            self.goal = seg.H_to if seg.H_to is not None else rig.H_t_0 @ fk(arm, self.q_start)
            self.rotvec = rotvec_from_matrix(self.H0[:3, :3].T @ self.goal[:3, :3])
            events.append((t, f"segment {seg.name} ({'shore' if seg.frame == 'n' else 'ship'})"))

    def joint_reference(self, tau: float):
        """(q_d, its rate) of a joint-space segment: a cubic per joint (III-E3's scaling)."""
        s, sd = scaling(tau, self.seg.duration)
        return self.q0 + s * (self.q1 - self.q0), sd * (self.q1 - self.q0)

    def pose_reference(self, tau: float):
        """(H_f_gd, nu_f): desired gripper pose and twist in the segment's frame."""
        s, sd = scaling(tau, self.seg.duration)
        return reference(self.H0, self.goal, self.rotvec, s, sd)


def desired_joints(rig, mode: str, shore: bool, H_f_gd, q_d_prev, H_n_t_meas, H_n_0_home,
                   H_0_t):
    """(q_d, R_0_f): IK of the desired gripper pose mapped into the arm base {0} through the
    measured platform pose (``feedback``, ``full``) or the home pose (``none``); LimitError
    when it has no solution."""
    if shore:
        H_0_n = H_inv(H_n_0_home if mode == "none" else H_n_t_meas @ rig.H_t_0)
        H_0_gd = H_0_n @ H_f_gd
        R_0_f = H_0_n[:3, :3]
    else:
        H_0_gd = H_0_t @ H_f_gd
        R_0_f = H_0_t[:3, :3]
    return ik(rig.arm, H_0_gd, q_d_prev).q, R_0_f


def check_jump(arm, q_d, q_d_prev, dt: float) -> None:
    """IKJump when a joint of q_d moved more than 10 x its speed limit in one cycle."""
    if np.any(np.abs(q_d - q_d_prev) > 10 * arm.qd_max * dt):
        j = int(np.argmax(np.abs(q_d - q_d_prev)))
        raise IKJump(f"the IK solution jumps {abs(q_d[j] - q_d_prev[j]):.2f} rad on "
                     f"{arm.joint_names[j]} (branch change)")


def fig12_command(rig, comp: bool, nu_f, R_0_f, q_meas, q_d, H_n_t_meas, twist_f,
                  H_0_g_meas) -> np.ndarray:
    """q_dot = J^+ nu_d^0 + K_p (q_d - q), minus J^+ nu_t^0 when compensating (Fig. 12)."""
    nu_d0 = np.concatenate([R_0_f @ nu_f[:3], R_0_f @ nu_f[3:]])
    rhs = np.column_stack([nu_d0, base_twist_at_gripper(
        H_n_t_meas, twist_f, rig.H_t_0, H_0_g_meas) if comp else np.zeros(6)])
    qd_ff = pinv_solve(jacobian(rig.arm, q_meas), rhs, pinv)  # eq. 22 for both twists
    u = qd_ff[:, 0] + rig.kp * (q_d - q_meas)
    if comp:  # subtract J^+ nu_t^0 (Fig. 12)
        u = u - qd_ff[:, 1]
    return u


def saturate(u, qd_max) -> np.ndarray:
    """u scaled down so that no joint exceeds its speed limit, keeping the direction."""
    over = np.max(np.abs(u) / qd_max)
    return u / over if over > 1 else u


def pinv_solve(J, rhs, pinv) -> np.ndarray:
    """J^+ rhs (eq. 22): for a square, well-conditioned J that is J^-1 rhs, which an LU solve
    gives 5x faster than an SVD; near a singularity (or for a 5-DOF arm) the pseudo-inverse."""
    if J.shape[0] == J.shape[1]:
        try:
            x = np.linalg.solve(J, rhs)
            if np.all(np.abs(x) < 1e3):
                return x
        except np.linalg.LinAlgError:
            pass
    return pinv(J) @ rhs


@dataclass(frozen=True)
class Grasp:
    """The gripper's close, scored against where the brick really is (the truth)."""

    attempted: bool = False
    success: bool = False       # within the rig's grasp tolerances
    error_m: float = math.nan   # gripper vs the grasp pose on the brick [m]
    error_deg: float = math.nan


@dataclass(frozen=True)
class Place:
    """The gripper's open: where the brick was put."""

    done: bool = False
    error_m: float = math.nan   # brick vs its slot on the deck [m]; NaN when nothing was held


@dataclass
class Hand:
    """The gripper: closes and opens at the end of a segment's motion; the truth decides
    whether it grasped and where the brick was put."""

    rig: object
    H_brick0: np.ndarray        # where the brick really is, in {n}
    events: list
    grasp: Grasp = Grasp()
    place: Place = Place()
    holding: bool = False
    H_g_brick: np.ndarray | None = None
    attach: dict = field(default_factory=dict)  # sample -> ("grasp", H_g_b) | ("place", H_t_b)

    def act(self, k: int, t: float, seg, tau: float, plant, truth) -> None:
        """The action due at cycle k; ``truth()`` gives the true (H_n_t, H_n_g) now."""
        rig = self.rig
        if seg.action == "close" and tau >= seg.duration and not self.grasp.attempted:
            plant.gripper("close")
            _, H_n_g = truth()
            H_err = H_inv(self.H_brick0 @ rig.H_brick_g) @ H_n_g
            e_m = float(np.linalg.norm(H_err[:3, 3]))
            e_r = float(angle_between(np.eye(3), H_err[:3, :3]))
            ok = bool(e_m <= rig.grasp_tol_m and e_r <= rig.grasp_tol_rad)
            self.grasp = Grasp(True, ok, e_m, math.degrees(e_r))
            if ok:
                self.holding, self.H_g_brick = True, H_inv(H_n_g) @ self.H_brick0
                self.attach[k] = ("grasp", self.H_g_brick)
            self.events.append((t, f"gripper closes {e_m * 1e3:.1f} mm / "
                                   f"{math.degrees(e_r):.1f} deg from the grasp pose: "
                                   f"{'grasped' if ok else 'missed'}"))
        if seg.action == "open" and tau >= seg.duration and not self.place.done:
            plant.gripper("open")
            self.place = Place(True)
            if not self.holding:
                self.events.append((t, "gripper opens with nothing in it"))
                return
            H_n_t, H_n_g = truth()
            H_t_brick = H_inv(H_n_t) @ H_n_g @ self.H_g_brick
            e = float(np.linalg.norm(H_t_brick[:3, 3] - rig.H_t_slot[:3, 3]))
            self.place = Place(True, e)
            self.holding = False
            self.attach[k] = ("place", H_t_brick)
            self.events.append((t, f"gripper opens: brick on the deck {e * 1e3:.1f} mm from "
                                   "the slot"))


class Recorder:
    """Per-cycle arrays of what the loop did and measured, for n cycles at most."""

    def __init__(self, n: int, dof: int):
        self.legs, self.eta_meas = np.empty((n, 6)), np.empty((n, 6))
        self.q, self.v, self.u = np.empty((n, dof)), np.empty((n, dof)), np.empty((n, dof))
        self.H_f_gd = np.empty((n, 4, 4))
        self.phase = np.empty(n, dtype=int)
        self.comp = np.zeros(n, dtype=bool)

    def put(self, k, legs, q, v, u, eta_meas, H_f_gd, phase, comp) -> None:
        self.legs[k], self.q[k], self.v[k], self.u[k] = legs, q, v, u
        self.eta_meas[k], self.H_f_gd[k], self.phase[k], self.comp[k] = eta_meas, H_f_gd, \
            phase, comp


def truth_of_run(rig, segs, rec: Recorder, m: int, eta_guess, H_brick0, attach) -> dict:
    """The first m cycles' truth, all at once: exact FK of the true legs, FK of the true joints,
    the gripper's errors against the desired pose (in {n}) and the brick's path."""
    H_n_b = rig.H_n_b
    eta_true = exact_fk(rig.geom, rec.legs[:m], eta_guess[:m])
    H_n_t = H_n_b @ H_from_eta(eta_true)
    H_n_t_meas = H_n_b @ H_from_eta(rec.eta_meas[:m])
    H_n_g = H_n_t @ rig.H_t_0 @ fk(rig.arm, rec.q[:m])
    ship = np.array([segs[i].frame == "t" for i in rec.phase[:m]], dtype=bool)
    H_n_gd = rec.H_f_gd[:m].copy()
    H_n_gd[ship] = H_n_t[ship] @ rec.H_f_gd[:m][ship]
    pe = np.linalg.norm(H_n_g[:, :3, 3] - H_n_gd[:, :3, 3], axis=1)
    re = angle_between(H_n_g[:, :3, :3], H_n_gd[:, :3, :3])
    # the brick: on the shore, then in the gripper, then on the deck
    H_n_brick = np.broadcast_to(H_brick0, (m, 4, 4)).copy()
    for i, (kind, H) in sorted(attach.items()):
        if kind == "grasp":
            H_n_brick[i:] = H_n_g[i:] @ H
        else:
            H_n_brick[i:] = H_n_t[i:] @ H
    return {"H_n_t": H_n_t, "H_n_t_meas": H_n_t_meas, "H_n_g": H_n_g, "H_n_gd": H_n_gd,
            "H_n_brick": H_n_brick, "pos_err": pe, "rot_err": re}
