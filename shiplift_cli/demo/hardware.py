"""The demo on real devices (``shiplift run-demo --hardware``): the parts with drivers play the
simulated demo's plan; the rest stays simulated.

The demo is planned and scored in simulation (:func:`shiplift_cli.demo.run.run_demo`); what a
named device then does:

* **ViperX-300** (``vx300``, Dynamixel bus): plays the demo's ViperX motion (``res.vx_motion``)
  as one joint trajectory in time order, in position mode, at the plan's own timing, with the
  gripper opening and closing at the plan's grasp and release moments (``res.vx_gripper``).
  Idle stretches longer than ``max_idle`` (the simulated base driving, the cameras) are cut
  to ``max_idle``; the motions themselves keep their timing. The whole trajectory is checked
  against the joint and speed limits before anything moves.
* **Stewart platform** (serial line protocol): plays the ship phase's goal legs (the IK of the
  deck motion the ship runs used, ``CompensationRun.legs_goal``) at the loop rate, after the
  ViperX, as the ship phase follows the shore phases in demo time. Checked against the stroke
  and speed limits before anything moves.
* **WidowX-250** (with the platform): each of the demo's ship runs is run again as the Fig. 12
  loop closed on the devices (:class:`shiplift_cli.hw.ship_plant.HardwarePlant`): the same
  brick estimate, deck slot, waves and plan, in real time, the platform's goals sent and its
  measured legs read back every cycle, the arm's joints read and its velocity goals written
  every cycle. The platform then needs no separate playback.

The UiAbot base and the cameras have no hardware path here and stay simulated; perception must
stay simulated with hardware arms, since the bricks that are detected and scored are simulated.

Every named device is opened and checked before anything moves or any output is written
(:class:`DemoHardware`, a context manager): each arm pings every servo and checks its shadows
(:meth:`DynamixelArm.connect`), the platform answers its version handshake with the expected
stroke. On any fault, during the check or while playing, every arm is stopped and its torque
goes off in the driver's order, the platform is told to stop, and the error that leaves the
``with`` block names the part, its port, what failed and how each device was stopped.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass

import numpy as np

from ..arm import load_arm
from ..control.compensation import load_rig, simulate
from ..errors import DeviceError, InputError, Interrupted, LimitError, ShipliftError
from ..hw._realtime import frozen_gc
from ..hw.dynamixel import sim as dynamixel_sim
from ..hw.dynamixel.config import as_joint_limits, load_dxl_config
from ..hw.dynamixel.driver import DynamixelArm, describe_shutdown
from ..hw.dynamixel.stream import check_trajectory, play_trajectory
from ..hw.ship_plant import GRIP_EFFORT, HardwarePlant
from ..hw.stewart import sim as stewart_sim
from ..hw.stewart.driver import StewartSerial
from ..hw.stewart.play import INTERRUPTED, play_series
from ..io import JointSeries
from ..stewart import clip_legs

__all__ = ["PARTS", "HwPorts", "check_ports", "ArmPlan", "vx_plan", "stewart_plan",
           "check_legs", "PartReport", "DemoHardware"]

#: key -> (name, option) of the parts a port can be given for.
PARTS = {"vx300": ("ViperX-300", "--vx300-port"),
         "wx250s": ("WidowX-250", "--wx250s-port"),
         "stewart": ("Stewart platform", "--stewart-port")}
@dataclass(frozen=True)
class HwPorts:
    """Ports of the parts that run on hardware (None: simulated).

    Each is a device path, or ``sim`` / ``sim:...`` for the part's simulated twin on a
    pseudo-terminal (arms: ``sim:missing=ID,corrupt=N,timeout=N,overload=ID@N,offset=ID@TICKS``
    as ``shiplift arm --port``; platform: ``sim:drop|garble|latency|disconnect[@N]`` as
    ``shiplift stewart play --sim-fault KIND --sim-fault-after N``). ``baud`` [bit/s] is the
    Dynamixel bus rate (None: the layout's, 1 Mbps).
    """

    vx300: str | None = None
    wx250s: str | None = None
    stewart: str | None = None
    baud: int | None = None

    def named(self) -> tuple:
        """``((key, port), ...)`` of the parts with a port, in :data:`PARTS` order."""
        return tuple((k, getattr(self, k)) for k in PARTS if getattr(self, k) is not None)

    def where(self, key: str) -> str:
        """``'hardware (PORT)'`` or ``'simulated'`` for a part key."""
        port = getattr(self, key)
        return "simulated" if port is None else f"hardware ({port})"


def label(key: str, port: str) -> str:
    """How an error names a part: ``ViperX-300 (--vx300-port sim)``."""
    name, opt = PARTS[key]
    return f"{name} ({opt} {port})"


def check_ports(ports: HwPorts, hardware: bool) -> None:
    """Check the combination of ``--hardware`` and port options; raises InputError."""
    named = ports.named()
    opts = ", ".join(opt for _, opt in PARTS.values())
    if not hardware:
        if named or ports.baud is not None:
            opt = PARTS[named[0][0]][1] if named else "--baud"
            raise InputError(f"{opt} drives a real device: add --hardware (or leave out the "
                             "port options for the simulated demo)")
        return
    if not named:
        raise InputError(f"--hardware needs a port for at least one part: {opts} (a device "
                         "path, or 'sim' for its simulated twin); the UiAbot base and the "
                         "cameras have no hardware path and stay simulated")
    for key, port in named:
        if not port.strip():
            raise InputError(f"{PARTS[key][1]}: empty port; give a device path or 'sim'")
    if ports.baud is not None and not (ports.vx300 or ports.wx250s):
        raise InputError("--baud is the Dynamixel bus rate: it needs --vx300-port or "
                         "--wx250s-port")
    if ports.baud is not None and ports.baud <= 0:
        raise InputError(f"--baud must be > 0 bit/s, got {ports.baud}")
    if ports.wx250s is not None and ports.stewart is None:
        raise InputError("--wx250s-port needs --stewart-port: the WidowX compensates the "
                         "platform's measured motion, and with a simulated platform a real arm "
                         "would move for motion that is not there")


# ---------------------------------------------------------------- plans

@dataclass(frozen=True)
class ArmPlan:
    """An arm's part of the demo as one trajectory.

    Attributes
    ----------
    js : JointSeries  t (N,) [s] from 0, strictly increasing; q (N, J) [rad]; the arm's joints.
    t0 : float  Demo time of ``js.t[0]`` [s].
    gripper : tuple of (t [s] in js time, 'open' | 'close')
    idle_cut : float  Idle time removed between motions [s].
    """

    js: object
    t0: float
    gripper: tuple
    idle_cut: float


def vx_plan(res, names, max_idle: float = 2.0) -> ArmPlan:
    """The ViperX's motion pieces of a demo result as one trajectory (see the module doc).

    ``names`` are the arm's joint names (J,); pieces that meet at the same time share their
    end sample, which is kept once. Gaps between pieces longer than ``max_idle`` [s] are cut to
    ``max_idle`` (the arm holds still there), and the gripper moments move with them.
    """

    if not res.vx_motion:
        raise InputError("the demo planned no ViperX motion (no brick was seen): nothing to "
                         "play on the ViperX")
    pieces = sorted(res.vx_motion, key=lambda p: float(p[0][0]))
    T, Q = [np.asarray(pieces[0][0], float)], [np.asarray(pieces[0][1], float)]
    for t, q in pieces[1:]:
        t, q = np.asarray(t, float), np.asarray(q, float)
        keep = t > T[-1][-1] + 1e-9
        T.append(t[keep])
        Q.append(q[keep])
    t, q = np.concatenate(T), np.concatenate(Q)
    t0 = float(t[0])
    # shift: time removed before each sample (idle gaps cut to max_idle)
    gaps = np.diff(t)
    cut = np.concatenate([[0.0], np.cumsum(np.maximum(gaps - max_idle, 0.0))])
    t_play = t - t0 - cut
    grip = []
    for tg, action in res.vx_gripper:  # moved by the cut before the last sample at or before it
        i = max(int(np.searchsorted(t, tg + 1e-9, side="right")) - 1, 0)
        tp = float(tg - t0 - cut[i])
        if i + 1 < t.size:
            tp = min(tp, float(t_play[i + 1]))
        grip.append((max(tp, 0.0), str(action)))
    meta = {"stage": "run-demo --hardware", "units": "rad", "t0_demo": t0}
    return ArmPlan(JointSeries(t_play, q, None, tuple(names), meta), t0, tuple(grip),
                   float(cut[-1]))


def stewart_plan(res) -> tuple[float, np.ndarray, float]:
    """The ship phase's goal legs as one series: ``(t0 [s] demo time, legs (K, 6) [m], rate
    [Hz])``; consecutive runs share their boundary sample, which is kept once."""
    if not res.ship_runs:
        raise InputError("the demo has no ship phase (no brick reached the quay): nothing to "
                         "play on the Stewart platform")
    rate = float(res.rig.rate)
    parts = []
    for k, (_, run) in enumerate(res.ship_runs):
        g = np.asarray(run.legs_goal, dtype=float)
        parts.append(g if k == 0 else g[1:])
    return float(res.ship_runs[0][0]), np.concatenate(parts), rate


def check_legs(geom, legs, rate: float) -> None:
    """Every goal inside the stroke and every step within the speed limit; raises LimitError
    naming the sample and the leg."""
    legs = np.asarray(legs, dtype=float)
    out = (legs < 0.0) | (legs > geom.stroke) | ~np.isfinite(legs)
    if out.any():
        i, j = np.argwhere(out)[0]
        raise LimitError(f"sample {i} (t = {i / rate:.2f} s): leg{j + 1} goal "
                         f"{legs[i, j] * 1e3:.2f} mm outside the stroke 0..{geom.stroke * 1e3:g} "
                         "mm")
    if legs.shape[0] > 1:
        v = np.abs(np.diff(legs, axis=0)) * rate
        fast = v > geom.speed_max * (1 + 1e-6)
        if fast.any():
            i, j = np.argwhere(fast)[0]
            raise LimitError(f"samples {i}-{i + 1} (t = {i / rate:.2f} s): leg{j + 1} moves at "
                             f"{v[i, j] * 1e3:.1f} mm/s, above the limit "
                             f"{geom.speed_max * 1e3:g} mm/s")


# ---------------------------------------------------------------- devices

@dataclass(frozen=True)
class PartReport:
    """What one part did on hardware: ``part`` key, ``port``, one sentence ``text``."""

    part: str
    port: str
    text: str


@contextlib.contextmanager
def _named(key: str, port: str):
    """Prefix a ShipliftError raised inside with the part and its port."""
    try:
        yield
    except ShipliftError as exc:
        raise type(exc)(f"{label(key, port)}: {exc}") from exc


class DemoHardware:
    """The devices named in ``ports``, opened and checked on entry (a context manager).

    Parameters
    ----------
    ports : HwPorts
    geom : StewartGeometry, optional  The platform (default the ship rig's, calib/ship.yaml).
    max_idle : float  Longest idle stretch kept in the ViperX's trajectory [s].
    approach_speed : float  Speed of an arm's move to its trajectory's first sample [rad/s].

    Attributes after entry: ``arms`` ({key: DynamixelArm}), ``stewart`` (StewartSerial or
    None), ``sims`` ({key: the simulated twin, for tests}), ``info`` ({key: sentence}).
    """

    def __init__(self, ports: HwPorts, geom=None, *, max_idle: float = 2.0,
                 approach_speed: float = 0.5, clock=time.monotonic):
        self.ports = ports
        self.geom = geom
        self.max_idle = float(max_idle)
        self.approach_speed = float(approach_speed)
        self._clock = clock
        self.arms: dict = {}
        self.stewart = None
        self.sims: dict = {}
        self.info: dict = {}
        self._stack = contextlib.ExitStack()

    # ------------------------------------------------------------------ open and check
    def __enter__(self) -> DemoHardware:
        try:
            if self.geom is None and self.ports.stewart is not None:
                self.geom = load_rig().geom
            for key, port in self.ports.named():
                with _named(key, port):
                    if key == "stewart":
                        self._open_stewart(port)
                    else:
                        self._open_arm(key, port)
        except BaseException as exc:
            self.__exit__(type(exc), exc, exc.__traceback__)
            raise
        return self

    def _open_arm(self, key: str, port: str) -> None:
        cfg = load_dxl_config(key)
        path, bus = self._stack.enter_context(dynamixel_sim.port_or_sim(port, cfg))
        if bus is not None:
            self.sims[key] = bus
        arm = DynamixelArm(cfg, path, as_joint_limits(load_arm(cfg.model), cfg),
                           baudrate=self.ports.baud,
                           latency_ms=None if bus is None else bus.latency_ms)
        self._stack.callback(arm.close)
        self.arms[key] = arm
        arm.open()
        state = arm.connect()
        self.info[key] = (f"{len(arm.models)} servos answer, shadows within "
                          f"{cfg.shadow_tolerance} ticks, at q = "
                          f"[{', '.join(f'{v:+.2f}' for v in state.q)}] rad")

    def _open_stewart(self, port: str) -> None:
        path, sim = self._stack.enter_context(stewart_sim.port_or_sim(port, self.geom))
        if sim is not None:
            self.sims["stewart"] = sim
        drv = StewartSerial(path)
        self._stack.callback(drv.close)
        self.stewart = drv
        info = drv.version()
        if abs(info.stroke - self.geom.stroke) > 1e-4:
            raise DeviceError(f"the device reports a stroke of {info.stroke * 1e3:g} mm, the "
                              f"ship rig's geometry ({self.geom.name}) {self.geom.stroke * 1e3:g} "
                              "mm: wrong platform or geometry")
        legs = np.asarray(drv.read())
        self.info["stewart"] = (f"{info.name} speaks protocol {info.protocol}, stroke "
                                f"{info.stroke * 1e3:g} mm, legs at "
                                f"{np.mean(legs) * 1e3:.1f} mm (mean)")

    # ------------------------------------------------------------------ stop and close
    def stop_all(self) -> list[str]:
        """Stop every opened device (arms: torque off in the driver's order; platform: stop);
        never raises. Returns one clause per device."""

        notes = []
        for key, arm in self.arms.items():
            if arm._port is None:  # never opened, or already closed
                continue
            notes.append(f"{PARTS[key][0]}: {describe_shutdown(arm.safe_stop())}")
            arm.close()
        if self.stewart is not None and not self.stewart._closed:
            ok = self.stewart.safe_stop()
            notes.append(f"{PARTS['stewart'][0]}: stop {'acknowledged' if ok else 'NOT acknowledged'}")
        return notes

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc is not None:
                notes = self.stop_all()
                if isinstance(exc, (KeyboardInterrupt, Interrupted)) or (
                        isinstance(exc, DeviceError) and INTERRUPTED in str(exc)):
                    raise Interrupted("interrupted: " + ("; ".join(notes) or "no device had "
                                                         "been opened")) from None
                if isinstance(exc, ShipliftError) and notes:
                    raise type(exc)(f"{exc}; {'; '.join(notes)}") from exc
        finally:
            self._stack.close()
        return False

    # ------------------------------------------------------------------ play
    def play(self, res, say=None) -> list[PartReport]:
        """Play a demo result's plan on the opened devices: everything is checked first, then
        the ViperX plays, then the ship phase (the platform alone, or the WidowX's compensation
        loop closed on the platform and arm). Raises on any fault (the ``with`` block then
        stops every device)."""

        say = say or (lambda text: None)
        vx = self.arms.get("vx300")
        plan = leg_plan = None
        if vx is not None:
            with _named("vx300", self.ports.vx300):
                plan = vx_plan(res, vx.cfg.names, self.max_idle)
                check_trajectory(plan.js, vx.limits)
        if self.stewart is not None:
            with _named("stewart", self.ports.stewart):
                t0, legs, rate = stewart_plan(res)
                # the goals where the deck motion leaves the stroke are clamped to it and held
                # to the actuators' speed, as the simulated actuators were (a device refuses a
                # goal outside its stroke, and the default run's leg 4 asks for 32.1 of 32 mm/s
                # for one step at 18.5 s)
                legs, _, crep = clip_legs(self.geom, legs, t=np.arange(len(legs)) / rate)
                check_legs(self.geom, legs, rate)
                leg_plan = (t0, legs, rate, crep)
        out = []
        if plan is not None:
            say(f"ViperX-300 on {self.ports.vx300}: playing {plan.js.t[-1]:.1f} s of motion")
            with _named("vx300", self.ports.vx300):
                out.append(self._play_vx(vx, plan))
        wx = self.arms.get("wx250s")
        if leg_plan is not None and wx is not None:
            say(f"WidowX-250 on {self.ports.wx250s} and the platform on {self.ports.stewart}: "
                f"the compensation loop, {len(res.ship_tasks)} run(s) in real time")
            with _named("wx250s", f"{self.ports.wx250s}, --stewart-port {self.ports.stewart}"):
                out.append(self._play_ship(wx, res))
        elif leg_plan is not None:
            say(f"Stewart platform on {self.ports.stewart}: playing the ship phase's "
                f"{leg_plan[1].shape[0] / leg_plan[2]:.1f} s of waves")
            with _named("stewart", self.ports.stewart):
                out.append(self._play_stewart(leg_plan))
        return out

    def _play_ship(self, arm, res) -> PartReport:
        """The demo's ship runs again, as the Fig. 12 loop on the platform and the WidowX."""

        lines, late, worst = [], 0, 0.0
        for k, (rig_k, t_w, seed) in enumerate(res.ship_tasks):
            plant = HardwarePlant(self.stewart, arm, self.geom, rig_k.rate,
                                  q_ready=rig_k.q_start if k == 0 else None,
                                  approach_speed=self.approach_speed, clock=self._clock)
            with frozen_gc():  # no 100 ms collection inside the 100 Hz loop
                run = simulate(rig_k, res.waves, "full", "pick-place", seed=seed, t0=t_w,
                               plant=plant)
            plant.stop()
            sm = run.summary
            if sm.stopped:
                raise LimitError(f"run {k + 1}: {sm.stopped}")
            late += plant.late
            worst = max(worst, plant.worst_lag)
            lines.append(f"run {k + 1}: {len(run.t)} cycles, RMS {sm.rms_pos_mm:.1f}"
                         f" mm (measured), gripper closed {sm.grasp.error_m * 1e3:.1f} mm"
                         " from its target")
        text = (f"{'; '.join(lines)}; {late} late cycles (worst {worst * 1e3:.1f} ms); the "
                "platform moved with the loop")
        return PartReport("wx250s", self.ports.wx250s, text)

    def _play_vx(self, arm, plan: ArmPlan) -> PartReport:
        arm.configure("position")

        acts = [(t, lambda a, e=GRIP_EFFORT[what]: a.write_gripper(e)) for t, what in plan.gripper]
        rep = play_trajectory(arm, plan.js, approach_speed=self.approach_speed, actions=acts)
        n_close = sum(1 for _, w in plan.gripper if w == "close")
        text = (f"{rep.samples} goals in {rep.duration:.1f} s ({rep.rate:.0f} Hz, {rep.late} "
                f"late, idle cut by {plan.idle_cut:.0f} s), gripper closed {n_close} times; "
                f"max tracking error {rep.max_error:.3f} rad, final {rep.final_error:.4f} rad")
        return PartReport("vx300", self.ports.vx300, text)

    def _play_stewart(self, leg_plan) -> PartReport:
        _, legs, rate, crep = leg_plan
        r = play_series(self.stewart, self.geom, legs, rate, clock=self._clock)
        if r.fault is not None:
            raise DeviceError(f"{r.fault} after {len(r.t)} of {legs.shape[0]} goals")
        err = np.abs(r.q_meas - r.q_cmd)
        text = (f"{len(r.t)} goals at {rate:g} Hz in {r.t_wall[-1]:.1f} s, {r.overruns} "
                f"overruns; max |goal - measured| {err.max() * 1e3:.1f} mm, FK converged "
                f"{int(r.fk_converged.sum())}/{len(r.t)}")
        if crep.stroke_samples:
            text += (f"; {crep.stroke_samples} goals clamped to the stroke (by up to "
                     f"{crep.stroke_max * 1e3:.1f} mm, as the simulated actuators were)")
        if crep.speed_samples:
            text += (f"; {crep.speed_samples} goals held to the speed limit (by up to "
                     f"{crep.speed_max * 1e3:.2f} mm/s, lagging by up to "
                     f"{crep.lag_max * 1e3:.2f} mm)")
        if not math.isfinite(float(err.max())):
            raise DeviceError("the platform's feedback was not finite")
        return PartReport("stewart", self.ports.stewart, text)
