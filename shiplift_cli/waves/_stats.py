"""Statistics of a deck-motion series: Hs from heave, spectrum and peak period by Welch's method."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._synthesis import DOF_NAMES


@dataclass(frozen=True)
class WaveStats:
    """What :func:`wave_stats` measured.

    hs : float  Significant wave height 4 std(heave) / scale_xyz [m].
    tp : float  Peak period of the heave spectrum [s].
    omega : (M,) [rad/s]; S : (M,) one-sided heave spectrum, un-scaled [m^2 s/rad].
    dof_min, dof_max, dof_std : (6,) per DOF [m, rad] as stored (scaled translations).
    duration : [s]; rate : [Hz]; scale_xyz : the translation scale that was undone.
    """

    hs: float
    tp: float
    omega: np.ndarray
    S: np.ndarray
    dof_min: np.ndarray
    dof_max: np.ndarray
    dof_std: np.ndarray
    duration: float
    rate: float
    scale_xyz: float
    n: int

    def table_rows(self):
        for k, name in enumerate(DOF_NAMES):
            unit = "m" if k < 3 else "rad"
            yield name, unit, self.dof_min[k], self.dof_max[k], self.dof_std[k]


def wave_stats(t, pose, *, scale_xyz: float = 1.0, segment_s: float = 200.0) -> WaveStats:
    """Estimate Hs, Tp and the heave spectrum from a trajectory.

    Parameters
    ----------
    t : (N,) [s], uniformly sampled.  pose : (N, 6) eta [m, rad].
    scale_xyz : the factor the translations were scaled by (Hs and S are given un-scaled).
    segment_s : Welch segment length [s] (shortened to N/4 samples for short series).
    """
    from scipy import signal

    t = np.asarray(t, dtype=float)
    pose = np.asarray(pose, dtype=float)
    if t.size < 16:
        raise InputError(f"need at least 16 samples for wave statistics, got {t.size}")
    if not (math.isfinite(scale_xyz) and scale_xyz > 0):
        raise InputError(f"scale_xyz must be > 0, got {scale_xyz}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise InputError("time stamps must increase strictly")
    rate = 1.0 / float(np.median(dt))
    if np.max(np.abs(dt * rate - 1.0)) > 0.01:
        raise InputError("wave stats need uniformly sampled data (time steps vary by > 1 %)")
    heave = pose[:, 2] / scale_xyz
    nper = int(min(max(16, round(segment_s * rate)), t.size // 4 if t.size >= 64 else t.size))
    f, Pf = signal.welch(heave - heave.mean(), fs=rate, nperseg=nper, detrend="constant")
    omega = 2 * math.pi * f
    S = Pf / (2 * math.pi)  # per rad/s
    k = int(np.argmax(S[1:]) + 1)
    tp = 2 * math.pi / omega[k]
    return WaveStats(hs=4.0 * float(heave.std()), tp=float(tp), omega=omega, S=S,
                     dof_min=pose.min(axis=0), dof_max=pose.max(axis=0), dof_std=pose.std(axis=0),
                     duration=float(t[-1] - t[0]), rate=rate, scale_xyz=scale_xyz, n=t.size)
