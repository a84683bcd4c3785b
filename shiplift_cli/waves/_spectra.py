"""Wave spectra per DNV-RP-C205 sec. 3.5.5 / DNV-CG-0130 (the paper's eq. 38-39), in rad/s.

S(omega) in [m^2 s/rad] for angular frequency omega [rad/s]; Hs [m], Tp [s], omega_p = 2 pi/Tp.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import integrate

from ..errors import InputError, ShipliftWarning

SPECTRA = ("pm", "jonswap")
NORMALIZE = ("dnv", "numeric")


def _check_sea(hs, tp):
    for name, v in (("Hs", hs), ("Tp", tp)):
        if not isinstance(v, numbers.Real) or not math.isfinite(v) or v <= 0:
            raise InputError(f"{name} must be a finite number > 0 [m or s], got {v}")


def gamma_dnv(hs: float, tp: float) -> float:
    """DNV's peak-enhancement rule (DNV-RP-C205 eq. 3.5.5.5).

    gamma = 5 for Tp/sqrt(Hs) <= 3.6, exp(5.75 - 1.15 Tp/sqrt(Hs)) for 3.6 < Tp/sqrt(Hs) < 5,
    and 1 for Tp/sqrt(Hs) >= 5.
    """
    _check_sea(hs, tp)
    r = tp / math.sqrt(hs)
    if r <= 3.6:
        return 5.0
    if r < 5.0:
        return math.exp(5.75 - 1.15 * r)
    return 1.0


def pierson_moskowitz(omega, hs: float, tp: float) -> np.ndarray:
    """Pierson-Moskowitz spectrum S_PM(omega) [m^2 s/rad], DNV-RP-C205 eq. 3.5.5.1 (paper eq. 38).

    S_PM = 5/16 Hs^2 omega_p^4 omega^-5 exp(-5/4 (omega/omega_p)^-4); 0 at omega <= 0.
    """
    _check_sea(hs, tp)
    w = np.asarray(omega, dtype=float)
    wp = 2 * math.pi / tp
    out = np.zeros_like(w)
    pos = w > 0
    wpos = w[pos]
    out[pos] = 5.0 / 16.0 * hs**2 * wp**4 * wpos**-5 * np.exp(-1.25 * (wpos / wp) ** -4)
    return out


def jonswap(omega, hs: float, tp: float, gamma: float = 3.3, *, sigma_a: float = 0.07,
            sigma_b: float = 0.09, normalize: str = "dnv") -> np.ndarray:
    """JONSWAP spectrum S_J(omega) [m^2 s/rad], DNV-RP-C205 eq. 3.5.5.3 (paper eq. 39).

    S_J = A_gamma S_PM(omega) gamma^exp(-0.5 ((omega - omega_p)/(sigma omega_p))^2), with
    sigma = sigma_a for omega <= omega_p, sigma_b above, and A_gamma = 1 - 0.287 ln(gamma)
    (``normalize="dnv"``) or the factor that makes m0 = Hs^2/16 exactly (``"numeric"``).
    """
    _check_sea(hs, tp)
    if not isinstance(gamma, numbers.Real) or not math.isfinite(gamma) or gamma < 1:
        raise InputError(f"gamma must be a finite number >= 1, got {gamma}")
    if normalize not in NORMALIZE:
        raise InputError(f"normalize must be one of {NORMALIZE}, got {normalize!r}")
    w = np.asarray(omega, dtype=float)
    wp = 2 * math.pi / tp
    shape = _jonswap_shape(w, wp, gamma, sigma_a, sigma_b)
    if normalize == "dnv":
        a = 1.0 - 0.287 * math.log(gamma)
    else:
        a = jonswap_numeric_factor(tp, gamma, sigma_a, sigma_b)
    return a * pierson_moskowitz(w, hs, tp) * shape


def _jonswap_shape(w, wp, gamma, sa, sb):
    sigma = np.where(w <= wp, sa, sb)
    return gamma ** np.exp(-0.5 * ((w - wp) / (sigma * wp)) ** 2)


def jonswap_numeric_factor(tp: float, gamma: float, sigma_a: float = 0.07,
                           sigma_b: float = 0.09) -> float:
    """The factor A that gives int_0^inf A S_PM gamma^r d omega = Hs^2/16 exactly.

    S_PM integrates to Hs^2/16 analytically, so A = 1 / <gamma^r> under the PM shape; the
    integral is done in the variable x = omega/omega_p with scipy's adaptive quadrature.
    """
    def f(x):  # PM shape in x = omega/omega_p, normalised so that its integral over x is 1
        return 5.0 * x**-5 * math.exp(-1.25 * x**-4) * gamma ** math.exp(
            -0.5 * ((x - 1.0) / (sigma_a if x <= 1 else sigma_b)) ** 2)

    val = (integrate.quad(f, 0.05, 1.0, limit=200)[0]
           + integrate.quad(f, 1.0, 40.0, limit=200)[0]
           + 40.0**-4)  # tail: gamma^r == 1 and exp(.) == 1 to 1e-7 there
    return 1.0 / val


@dataclass(frozen=True)
class SeaState:
    """A sea state: which spectrum, Hs [m], Tp [s], JONSWAP gamma and normalisation."""

    spectrum: str = "jonswap"
    hs: float = 4.0
    tp: float = 8.0
    gamma: float = 3.3
    normalize: str = "dnv"

    def __post_init__(self):
        if self.spectrum not in SPECTRA:
            raise InputError(f"spectrum must be one of {', '.join(SPECTRA)}, got {self.spectrum!r}")
        _check_sea(self.hs, self.tp)
        if self.spectrum == "jonswap":
            if not math.isfinite(self.gamma) or self.gamma < 1:
                raise InputError(f"gamma must be >= 1 (or 'auto'), got {self.gamma}")
            r = self.tp / math.sqrt(self.hs)
            if not 3.6 < r < 5:
                shown = f"{r:.2f}" if r < 1e4 else f"{r:.3g}"  # Hs 1e-300 gives 8e150
                warnings.warn(
                    f"Tp/sqrt(Hs) = {shown} is outside 3.6..5, where DNV calls JONSWAP a "
                    "reasonable model; consider --spectrum pm or --gamma auto",
                    ShipliftWarning, stacklevel=3)

    @property
    def omega_p(self) -> float:
        """Spectral peak frequency [rad/s]."""
        return 2 * math.pi / self.tp

    def density(self, omega) -> np.ndarray:
        """S(omega) [m^2 s/rad]."""
        if self.spectrum == "pm":
            return pierson_moskowitz(omega, self.hs, self.tp)
        return jonswap(omega, self.hs, self.tp, self.gamma, normalize=self.normalize)

    def as_dict(self) -> dict:
        return {"spectrum": self.spectrum, "hs": self.hs, "tp": self.tp, "gamma": self.gamma,
                "normalize": self.normalize}


def spectral_moment(omega, S, n: int = 0) -> float:
    """m_n = int omega^n S d omega by the trapezoid rule on a given grid."""
    w = np.asarray(omega, dtype=float)
    trapezoid = getattr(np, "trapezoid", None) or np.trapz
    return float(trapezoid(w**n * np.asarray(S), w))
