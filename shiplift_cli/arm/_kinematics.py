"""Forward kinematics (eq. 15-16), geometric Jacobian (eq. 17-20), inverses (eq. 21-22).

All functions take Interbotix joint angles ``q`` of shape ``(..., J)`` [rad] and broadcast over
the leading dimensions. Frames: ``{0}`` is the arm base (``base_link``), ``{i}`` the DH frame of
link i, ``{g}`` the gripper (``ee_gripper_link``, x along the gripper).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..spatial import cross3
from ._model import ArmModel

__all__ = ["dh_transforms", "fk", "fk_frames", "jacobian", "manipulability", "pinv", "dls",
           "joint_velocities"]


def _q(model: ArmModel, q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != model.dof:
        raise InputError(f"{model.name} has {model.dof} joints ({', '.join(model.joint_names)}); "
                         f"got joint array of shape {q.shape}")
    return q


def dh_transforms(theta, d, a, alpha) -> np.ndarray:
    """Link transforms H_{i-1}_i = Tz(d) Rz(theta) Tx(a) Rx(alpha) (eq. 15), shape (..., 4, 4).

    All inputs broadcast; theta, alpha [rad], d, a [m].
    """
    theta, d, a, alpha = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                               for x in (theta, d, a, alpha)))
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    H = np.zeros(theta.shape + (4, 4))
    H[..., 0, 0], H[..., 0, 1], H[..., 0, 2], H[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    H[..., 1, 0], H[..., 1, 1], H[..., 1, 2], H[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    H[..., 2, 1], H[..., 2, 2], H[..., 2, 3] = sa, ca, d
    H[..., 3, 3] = 1.0
    return H


def fk_frames(model: ArmModel, q) -> np.ndarray:
    """Every frame of the chain in the base frame: H_0_i for i = 0..J, then H_0_g.

    Parameters
    ----------
    model : ArmModel
    q : array-like, shape (..., J)  Interbotix joint angles [rad].

    Returns
    -------
    H : ndarray, shape (..., J + 2, 4, 4)
        ``H[..., 0]`` is the identity (base {0}), ``H[..., i]`` the DH frame {i} (eq. 16's
        partial products), ``H[..., -1]`` the gripper {g} = {J} @ tool.
    """
    q = _q(model, q)
    A = dh_transforms(model.theta_from_q(q), model.d, model.a, model.alpha)  # eq. 15
    J = model.dof
    out = np.empty(q.shape[:-1] + (J + 2, 4, 4))
    out[..., 0, :, :] = np.eye(4)
    H = A[..., 0, :, :]
    out[..., 1, :, :] = H
    for i in range(1, J):  # eq. 16: product over the J links (loop over links, not samples)
        H = H @ A[..., i, :, :]
        out[..., i + 1, :, :] = H
    out[..., J + 1, :, :] = H @ model.tool
    return out


def fk(model: ArmModel, q) -> np.ndarray:
    """Gripper pose H_0_g (eq. 16 then the tool rotation), shape (..., 4, 4), from q (..., J) [rad].

    Examples
    --------
    >>> from shiplift_cli.arm import load_arm, fk
    >>> fk(load_arm("wx250s"), [0, 0, 0, 0, 0, 0])[:3, 3].round(9) + 0.0   # home pose M
    array([0.458325, 0.      , 0.36065 ])
    """
    q = _q(model, q)
    A = dh_transforms(model.theta_from_q(q), model.d, model.a, model.alpha)
    H = A[..., 0, :, :]
    for i in range(1, model.dof):
        H = H @ A[..., i, :, :]
    return H @ model.tool


def jacobian(model: ArmModel, q, frame: str = "base") -> np.ndarray:
    """Geometric Jacobian of the gripper {g}, rows [v; omega], columns the Interbotix joints.

    Column i is S_i [z_{i-1} x (p_g - p_{i-1}); z_{i-1}] (the standard form of eq. 18-20, whose
    printed version has typos: the axis is z_{i-1} of frame {i-1} expressed in {0}, and the lever
    arm is p_g - p_{i-1}, not p_g^i), with S_i the Interbotix -> DH sign.

    Parameters
    ----------
    q : array-like, shape (..., J)  [rad]
    frame : "base" or "tool"
        ``base``: v (of the gripper origin) and omega expressed in {0} (rtb's ``jacob0``);
        ``tool``: both expressed in {g} (rtb's ``jacobe``).

    Returns
    -------
    J : ndarray, shape (..., 6, J)  [m/rad] (rows 0-2) and [1] (rows 3-5).
    """
    if frame not in ("base", "tool"):
        raise InputError(f"frame must be 'base' or 'tool', got {frame!r}")
    H = fk_frames(model, q)
    z = H[..., :-2, :3, 2]                       # (..., J, 3): z_{i-1}, i = 1..J
    p = H[..., :-2, :3, 3]
    p_g = H[..., -1, :3, 3]
    v = cross3(z, p_g[..., None, :] - p)         # eq. 19 (corrected)
    Jm = np.concatenate([v, z], axis=-1) * model.sign[:, None]   # dq_DH/dq = S
    Jm = np.swapaxes(Jm, -1, -2)                 # (..., 6, J)
    if frame == "tool":
        Rt = np.swapaxes(H[..., -1, :3, :3], -1, -2)
        Jm = np.concatenate([Rt @ Jm[..., :3, :], Rt @ Jm[..., 3:, :]], axis=-2)
    return Jm


def manipulability(Jm) -> np.ndarray:
    """Yoshikawa's measure w = sqrt(det(J^T J)), shape (...,), of Jacobians (..., 6, n), n <= 6.

    Zero at a singularity; for a square J it equals |det J|.
    """
    Jm = np.asarray(Jm, dtype=float)
    g = np.swapaxes(Jm, -1, -2) @ Jm
    return np.sqrt(np.clip(np.linalg.det(g), 0.0, None))


def pinv(Jm, rcond: float = 1e-10) -> np.ndarray:
    """Pseudo-inverse J^+ = (J^T J)^-1 J^T (eq. 22), shape (..., n, 6), for full column rank J.

    Computed by SVD (``numpy.linalg.pinv``) so that it equals eq. 22 where J^T J is invertible
    and stays finite (minimum-norm) where it is not; use :func:`dls` near singularities.
    """
    return np.linalg.pinv(np.asarray(Jm, dtype=float), rcond=rcond)


def dls(Jm, damping: float = 0.02, *, adaptive: bool = True, sigma_min: float = 0.05
        ) -> np.ndarray:
    """Damped least-squares inverse (J^T J + lambda^2 I)^-1 J^T, shape (..., n, 6).

    Parameters
    ----------
    damping : float  lambda_max [m], the damping at a singularity.
    adaptive : bool
        Nakamura-Hanafusa style: lambda^2 = lambda_max^2 (1 - (s / sigma_min)^2) where the
        smallest singular value s < sigma_min, else 0 (so away from singularities it equals eq. 22).
    sigma_min : float  Size of the singular region in singular-value units.
    """
    Jm = np.asarray(Jm, dtype=float)
    n = Jm.shape[-1]
    lam2 = np.full(Jm.shape[:-2], float(damping) ** 2)
    if adaptive:
        s = np.linalg.svd(Jm, compute_uv=False)[..., -1]
        lam2 = np.where(s < sigma_min, lam2 * (1.0 - (s / sigma_min) ** 2), 0.0)
    JT = np.swapaxes(Jm, -1, -2)
    A = JT @ Jm + lam2[..., None, None] * np.eye(n)
    return np.linalg.solve(A, JT)


def joint_velocities(model: ArmModel, q, twist, *, method: str = "pinv",
                     frame: str = "base", damping: float = 0.02) -> np.ndarray:
    """Joint velocities qd (..., J) [rad/s] for a gripper twist [v; omega] (..., 6) (eq. 21-22).

    ``method``: ``pinv`` (eq. 22; least squares for the 5-DOF arm) or ``dls`` (damped).
    """
    Jm = jacobian(model, q, frame)
    if method == "pinv":
        Ji = pinv(Jm)
    elif method == "dls":
        Ji = dls(Jm, damping)
    else:
        raise InputError(f"method must be 'pinv' or 'dls', got {method!r}")
    return np.einsum("...ij,...j->...i", Ji, np.asarray(twist, dtype=float))
