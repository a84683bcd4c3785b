"""Orientations a 5-DOF (Table II) arm can take, the top grasp, rotation-angle errors."""

from __future__ import annotations

import math

import numpy as np

from ..spatial import angle_between, rot_x, rot_y, rot_z

__all__ = ["reachable_orientation", "top_grasp_pose"]


def top_grasp_pose(p, yaw=0.0) -> np.ndarray:
    """The paper's top grasp: gripper at p (..., 3) [m] facing down, turned by yaw (...,) [rad].

    R = Rz(yaw) Ry(pi/2) (the gripper x axis points along -z of the base), i.e. the pose
    eta = [x, y, z, 0, pi/2, yaw]. Returns H_0_g, shape (..., 4, 4).
    """
    p = np.asarray(p, dtype=float)
    yaw = np.asarray(yaw, dtype=float)
    lead = np.broadcast_shapes(p.shape[:-1], yaw.shape)
    H = np.zeros(lead + (4, 4))
    H[..., :3, :3] = rot_z(np.broadcast_to(yaw, lead)) @ rot_y(np.full(lead, math.pi / 2))
    H[..., :3, 3] = p
    H[..., 3, 3] = 1.0
    return H


def reachable_orientation(H_0_g, mode: str = "nearest") -> tuple:
    """The orientation a 5-DOF (Table II) arm can take at the target's position.

    The gripper axis (x of {g}) must lie in the vertical plane through the base z axis and the
    gripper point. ``nearest``: project the target's gripper axis onto that plane, then choose
    the roll about it that best matches the target (closest rotation about x in the Frobenius
    sense). ``top``: gripper facing down with the target's yaw (R = Rz(yaw) Ry(pi/2)).

    Returns
    -------
    H : ndarray, shape (..., 4, 4)  The reachable target.
    err : ndarray, shape (...,)  Rotation angle between it and the requested one [rad].
    """
    H = np.asarray(H_0_g, dtype=float)
    R, p = H[..., :3, :3], H[..., :3, 3]
    if mode == "top":
        # the heading of the gripper's y axis (R = Rz(yaw) Ry(pi/2) has y = (-s, c, 0))
        yaw = np.arctan2(-R[..., 0, 1], R[..., 1, 1])
        Hr = top_grasp_pose(p, yaw)
        return Hr, np.zeros(R.shape[:-2])
    ax = R[..., :, 0]
    on_axis = np.hypot(p[..., 0], p[..., 1]) < 1e-9
    psi = np.where(on_axis, np.arctan2(ax[..., 1], ax[..., 0]), np.arctan2(p[..., 1], p[..., 0]))
    Rp = np.swapaxes(rot_z(psi), -1, -2) @ R                 # target seen from the arm's plane
    beta = np.arctan2(-Rp[..., 2, 0], Rp[..., 0, 0])       # pitch of the projected gripper axis
    Rpp = np.swapaxes(rot_y(beta), -1, -2) @ Rp
    gamma = np.arctan2(Rpp[..., 2, 1] - Rpp[..., 1, 2], Rpp[..., 1, 1] + Rpp[..., 2, 2])
    Ra = rot_z(psi) @ rot_y(beta) @ rot_x(gamma)
    Hr = H.copy()
    Hr[..., :3, :3] = Ra
    return Hr, angle_between(Ra, R)
