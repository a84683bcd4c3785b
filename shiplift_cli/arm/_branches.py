"""IK branch names and the DH structure the closed-form IK relies on (Tables I and II)."""

from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import InputError
from ._model import ArmModel

_LIMIT_TOL = 1e-9    # [rad] a solution this far past a limit counts as on it (and is clipped)
_SING = 1e-10        # wrist / waist singularity threshold


def branch_names(model: ArmModel) -> tuple:
    """Names of the IK branches by index: ``front-up-...`` (6-DOF, 8), ``front-up`` (5-DOF, 4)."""
    if model.dof == 6:
        # wrist noflip: Interbotix wrist_angle >= 0 (eq. 33's root with that sign)
        wl = ("noflip", "flip") if model.sign[4] > 0 else ("flip", "noflip")
        return tuple(f"{s}-{e}-{w}" for s in ("front", "back") for e in ("up", "down")
                     for w in wl)
    return tuple(f"{s}-{e}" for s in ("front", "back") for e in ("up", "down"))


@functools.lru_cache(maxsize=16)
def _structure(model: ArmModel) -> dict:
    """Check that the DH table has the Table I / Table II structure the closed form assumes."""
    h = math.pi / 2
    d, a, al = model.d, model.a, model.alpha
    if model.dof == 6:
        shape_ok = (np.allclose(al, [h, 0, h, -h, h, 0]) and np.allclose(a[[0, 2, 3, 4, 5]], 0)
                    and np.allclose(d[[1, 2, 4]], 0))
        geo = dict(d1=d[0], a2=a[1], d4=d[3], dg=d[5], c3=h)
    else:
        shape_ok = (np.allclose(al, [h, 0, 0, h, 0]) and np.allclose(a[[0, 3, 4]], 0)
                    and np.allclose(d[[1, 2, 3]], 0))
        geo = dict(d1=d[0], a2=a[1], d4=a[2], dg=d[4], c3=0.0)
    if not shape_ok:
        raise InputError(f"arm model {model.name}: analytic IK needs the DH structure of the "
                         "paper's Table I (6 joints) or Table II (5 joints)")
    return {k: float(v) for k, v in geo.items()}
