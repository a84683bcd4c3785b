"""The feedforward of the compensation loop (paper III-E2, Fig. 12).

The arm base {0} rides on the Stewart tool {t}: H_n_0 = H_n_t H_t_0. With the joints frozen,
the base motion alone moves the gripper {g} with the twist (in {n})

    v = v_t + omega_t x (p_n_g - p_n_t),   omega = omega_t

where [v_t; omega_t] is the tool's twist in {n} (eq. 14). Expressed in {0} this is the paper's
nu_t^0 taken at the gripper point; the loop cancels it with q_dot_t = J^+(q) nu (eq. 22) and
subtracts q_dot_t from the feedback command. (The paper transforms the tool twist to {0}
without the lever arm omega x r; for rotations of the deck that term is what a gripper 0.3 m
from the tool origin feels most, so it is kept here.)
"""

from __future__ import annotations

import numpy as np

from ..spatial import cross3


def base_twist_at_gripper(H_n_t, twist_t_n, H_t_0, H_0_g) -> np.ndarray:
    """Twist (..., 6) = [v; omega] in {0} that base motion alone gives the gripper.

    Parameters
    ----------
    H_n_t : (..., 4, 4)  Stewart tool in its neutral frame.
    twist_t_n : (..., 6)  [v; omega] of the tool origin in {n} [m/s, rad/s].
    H_t_0 : (4, 4)  Arm base mount on the tool.
    H_0_g : (..., 4, 4)  Gripper in the arm base (from FK of the measured joints).
    """
    H_n_t = np.asarray(H_n_t, dtype=float)
    tw = np.asarray(twist_t_n, dtype=float)
    H_n_0 = H_n_t @ np.asarray(H_t_0, dtype=float)
    p_n_g = (H_n_0 @ np.asarray(H_0_g, dtype=float))[..., :3, 3]
    v = tw[..., :3] + cross3(tw[..., 3:], p_n_g - H_n_t[..., :3, 3])
    R_0_n = np.swapaxes(H_n_0[..., :3, :3], -1, -2)
    return np.concatenate([np.einsum("...ij,...j->...i", R_0_n, v),
                           np.einsum("...ij,...j->...i", R_0_n, tw[..., 3:])], axis=-1)


def feedback_command(q, q_d, qd_d, kp) -> np.ndarray:
    """Joint velocity from the feedback law q_dot = q_dot_d + K_p (q_d - q) (Fig. 12)."""
    return np.asarray(qd_d, dtype=float) + np.asarray(kp) * (np.asarray(q_d) - np.asarray(q))


def compensated_command(q, q_d, qd_d, kp, J_pinv, nu_base_0) -> np.ndarray:
    """Fig. 12: q_dot = q_dot_d + K_p (q_d - q) - J^+ nu_t^0, nu_t^0 from base_twist_at_gripper."""
    ff = np.einsum("...ij,...j->...i", np.asarray(J_pinv, dtype=float), nu_base_0)
    return feedback_command(q, q_d, qd_d, kp) - ff
