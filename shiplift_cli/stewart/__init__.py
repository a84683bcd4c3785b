"""Stewart platform kinematics (paper III-C, eq. 1-14, Algorithm 3).

* geometry: :class:`StewartGeometry`, :func:`load_geometry` (``calib/stewart/default.yaml``).
* inverse: :func:`ik`, :func:`leg_lengths` (eq. 1-5), :func:`jacobian` (eq. 8),
  :func:`leg_rates` (eq. 9), :func:`pose_jacobian` (dq/d(eta) with E(Theta)).
* forward: :func:`fk`, :func:`fk_series`, :func:`fk_step` (Algorithm 3, eq. 10-13),
  :func:`twist_from_leg_rates` (eq. 14).
* limits: :func:`workspace_check`, :func:`check_legs`, :func:`clip_legs`, :func:`rate_limit`,
  :func:`reachable_range`, :func:`fit_scale`.
* actuators: :class:`ActuatorModel`, :func:`actuator_step`.

Poses are eta = [x, y, z, roll, pitch, yaw] of the tool {t} in the base {b} [m, rad] (ZYX);
``geom.eta_base_from_neutral`` converts from the neutral frame {n} ({b} raised to home height).
"""

from ._actuator import ActuatorModel, actuator_step, simulate_actuators
from ._config import DEFAULT_GEOMETRY, geometry_from_dict, load_geometry, singularity_note
from ._fk import METHODS, START_NAMES, FKResult, LMOptions, fk, fk_series, fk_step
from ._geometry import StewartGeometry
from ._kinematics import (
    IKResult,
    ik,
    jacobian,
    leg_lengths,
    leg_rates,
    pose_jacobian,
    rotation_zyx,
    twist_from_leg_rates,
)
from ._limits import (
    DOF_NAMES,
    ClipReport,
    LimitReport,
    check_legs,
    clip_legs,
    fit_scale,
    jinv_condition,
    rate_limit,
    reachable_range,
    series_rates,
    step_rates,
    workspace_check,
)

LEG_NAMES = ("leg1", "leg2", "leg3", "leg4", "leg5", "leg6")

__all__ = [
    "ActuatorModel", "actuator_step", "simulate_actuators",
    "FKResult", "LMOptions", "fk", "fk_series", "fk_step", "METHODS", "START_NAMES",
    "DEFAULT_GEOMETRY", "StewartGeometry", "geometry_from_dict", "load_geometry",
    "singularity_note",
    "IKResult", "ik", "jacobian", "leg_lengths", "leg_rates", "pose_jacobian", "rotation_zyx",
    "twist_from_leg_rates",
    "DOF_NAMES", "ClipReport", "LimitReport", "check_legs", "clip_legs", "rate_limit", "fit_scale",
    "jinv_condition", "reachable_range", "series_rates", "step_rates", "workspace_check",
    "LEG_NAMES",
]
