"""Deck motion from a wave spectrum: eq. 40-41 with a raft-in-slow-waves RAO.

Axes and signs (frame {n}, the deck in neutral, fixed): x forward (bow), y to port, z up. The
encounter heading theta is the direction the waves travel *toward*, measured from +x toward +y
(theta = 0: following seas, waves overtaking from the stern; 90 deg: waves from starboard).
The wave elevation at the deck origin is zeta(t) = sum_i A_i cos(omega_i t + phi_i).

Raft in slow waves (Orcina's long-wave limits, the paper's Fig. 11): the deck follows the
surface of a deep-water wave, k_i = omega_i^2 / g. Its 6-DOF displacement is (eq. 41)

    delta_k(t) = sum_i G_k,i A_i cos(omega_i t + phi_i + phi_k)

    DOF     gain G_k,i                 phase phi_k
    surge   |cos theta| * s_xyz        -90 deg * sign(cos theta)   (orbital motion)
    sway    |sin theta| * s_xyz        -90 deg * sign(sin theta)
    heave   1 * s_xyz                  0
    roll    k_i |sin theta|            -90 deg * sign(sin theta)   (roll  =  d zeta / dy)
    pitch   k_i |cos theta|            +90 deg * sign(cos theta)   (pitch = -d zeta / dx)
    yaw     0                          0

so rotations come out in radians (wave slope k A) and only translations are scaled by
``scale_xyz`` (the paper uses 1e-2 to fit the Stewart platform).

Why hand-written: the sum over components is one complex matrix product per chunk of samples.
For uniform sampling exp(i omega_i t_n) = exp(i omega_i t_0) exp(i omega_i n dt), so a chunk is
Re(E @ (z0 * W)) with E precomputed once: an hour at 100 Hz from 200 components costs one
(chunk x 200) @ (200 x 12) product per chunk and bounded memory.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..spatial import omega_from_euler_rates
from ._spectra import SeaState

G = 9.80665  # standard gravity [m/s^2]
SPACING = ("jitter", "equal")
AMPLITUDES = ("deterministic", "rayleigh")
DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class WaveComponents:
    """N regular wave components.

    omega : (N,) [rad/s]; amplitude : (N,) [m]; phase : (N,) [rad]; d_omega : (N,) bin widths.
    """

    omega: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    d_omega: np.ndarray

    @property
    def wavenumber(self) -> np.ndarray:
        """Deep-water wavenumber k = omega^2 / g [rad/m]."""
        return self.omega**2 / G

    def __len__(self) -> int:
        return self.omega.size


def discretize(sea: SeaState, n: int = 200, *, omega_range: tuple[float, float] | None = None,
               spacing: str = "jitter", amplitudes: str = "deterministic",
               rng: np.random.Generator | None = None, seed: int | None = None) -> WaveComponents:
    """Pick N components of a spectrum (eq. 40): A_i = sqrt(2 S(omega_i) d omega).

    Parameters
    ----------
    sea : SeaState
    n : int  Number of components (>= 1).
    omega_range : (lo, hi) [rad/s], optional  Default [0.01, 3] omega_p, the paper's range.
    spacing : "jitter" (each omega_i uniform inside its bin; the series never repeats) or
        "equal" (bin centres; the series repeats every 2 pi / d omega).
    amplitudes : "deterministic" (eq. 40) or "rayleigh" (A_i Rayleigh with E[A_i^2] = 2 S d omega,
        which keeps wave-group statistics right).
    rng / seed : the random source for phases (uniform on [0, 2 pi)), jitter and amplitudes.
    """
    if not isinstance(n, numbers.Integral) or n < 1:
        raise InputError(f"number of components must be an integer >= 1, got {n}")
    if spacing not in SPACING:
        raise InputError(f"spacing must be one of {', '.join(SPACING)}, got {spacing!r}")
    if amplitudes not in AMPLITUDES:
        raise InputError(f"amplitudes must be one of {', '.join(AMPLITUDES)}, got {amplitudes!r}")
    lo, hi = omega_range if omega_range is not None else (0.01 * sea.omega_p, 3.0 * sea.omega_p)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InputError(f"omega range must satisfy 0 < lo < hi, got ({lo}, {hi})")
    rng = rng if rng is not None else np.random.default_rng(seed)
    edges = np.linspace(lo, hi, n + 1)
    dw = np.diff(edges)
    if spacing == "equal":
        w = 0.5 * (edges[:-1] + edges[1:])
    else:
        w = edges[:-1] + rng.uniform(0.0, 1.0, n) * dw
    phase = rng.uniform(0.0, 2 * math.pi, n)
    var = sea.density(w) * dw  # E[A^2]/2
    if amplitudes == "deterministic":
        a = np.sqrt(2.0 * var)
    else:
        a = rng.rayleigh(np.sqrt(var))  # E[A^2] = 2 sigma^2 = 2 S dw
    return WaveComponents(w, a, phase, dw)


def raft_rao(heading: float, wavenumber, scale_xyz: float = 1.0) -> np.ndarray:
    """Complex per-DOF gains W (N, 6) of the raft: delta_k = Re(sum_i W_ik A_i e^{i(w t + phi)}).

    ``heading`` [rad] as in the module docstring; ``wavenumber`` (N,) [rad/m].
    """
    k = np.asarray(wavenumber, dtype=float)
    c, s = math.cos(heading), math.sin(heading)
    # snap values that are zero up to rounding (cos(pi/2) = 6e-17) so signs are exact
    c = 0.0 if abs(c) < 1e-12 else c
    s = 0.0 if abs(s) < 1e-12 else s
    lag = lambda sign: np.exp(1j * sign * math.pi / 2)  # noqa: E731
    gains = np.zeros((k.size, 6), dtype=complex)
    gains[:, 0] = abs(c) * scale_xyz * lag(-np.sign(c))
    gains[:, 1] = abs(s) * scale_xyz * lag(-np.sign(s))
    gains[:, 2] = scale_xyz
    gains[:, 3] = k * abs(s) * lag(-np.sign(s))
    gains[:, 4] = k * abs(c) * lag(np.sign(c))
    return gains


@dataclass(frozen=True)
class DeckMotion:
    """Deck motion series: t (N,) [s], pose (N, 6) eta [m, rad], twist (N, 6) [v; omega]."""

    t: np.ndarray
    pose: np.ndarray
    twist: np.ndarray


def _weights(comp: WaveComponents, heading: float, scale_xyz: float) -> np.ndarray:
    W = raft_rao(heading, comp.wavenumber, scale_xyz) * comp.amplitude[:, None]
    return np.concatenate([W, 1j * comp.omega[:, None] * W], axis=1)  # pose | d/dt pose


def _finish(t, out) -> DeckMotion:
    pose, rates = out[:, :6], out[:, 6:]
    twist = np.empty_like(rates)
    twist[:, :3] = rates[:, :3]
    twist[:, 3:] = omega_from_euler_rates(pose[:, 3:], rates[:, 3:])
    return DeckMotion(t, pose, twist)


def synthesize(comp: WaveComponents, n_samples: int, rate: float, *, heading: float = 0.0,
               scale_xyz: float = 1.0, t0: float = 0.0, chunk: int = 4096) -> DeckMotion:
    """Deck motion at ``rate`` [Hz] for ``n_samples`` samples from t0 (eq. 41), chunked.

    The twist is analytic: linear velocity is d/dt of the translation, angular velocity is
    E(Theta) d/dt Theta (fixed-frame angular velocity, not the Euler rates).
    """
    if not isinstance(n_samples, numbers.Integral) or n_samples < 1:
        raise InputError(f"number of samples must be >= 1, got {n_samples}")
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"rate must be > 0 [Hz], got {rate}")
    dt = 1.0 / rate
    W = _weights(comp, heading, scale_xyz)
    m = min(chunk, n_samples)
    E = np.exp(1j * np.outer(np.arange(m) * dt, comp.omega))  # (m, N), reused for every chunk
    out = np.empty((n_samples, 12))
    for start in range(0, n_samples, m):
        stop = min(start + m, n_samples)
        z0 = np.exp(1j * (comp.omega * (t0 + start * dt) + comp.phase))
        out[start:stop] = (E[: stop - start] @ (z0[:, None] * W)).real
    t = t0 + np.arange(n_samples) * dt
    return _finish(t, out)


def synthesize_at(comp: WaveComponents, t, *, heading: float = 0.0, scale_xyz: float = 1.0,
                  chunk: int = 4096) -> DeckMotion:
    """Deck motion at arbitrary times ``t`` (N,) [s] by direct evaluation (eq. 41), chunked."""
    t = np.asarray(t, dtype=float)
    W = _weights(comp, heading, scale_xyz)
    out = np.empty((t.size, 12))
    for start in range(0, t.size, chunk):
        tt = t[start:start + chunk]
        Z = np.exp(1j * (np.outer(tt, comp.omega) + comp.phase))
        out[start:start + chunk] = (Z @ W).real
    return _finish(t, out)
