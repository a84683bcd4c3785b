"""``shiplift run-demo --hardware`` against the simulated devices (Dynamixel bus and Stewart
platform on pseudo-terminals, the real drivers), faults included."""

import numpy as np
import pytest
from conftest import run_cli

pytest.importorskip("serial")
pytest.importorskip("dynamixel_sdk")


def _one_line(r, progress=False):
    """Exit 2 with one error line (the last; before it, with ``progress``, the devices' status
    lines), no traceback."""
    assert r.code == 2, r.stderr + r.out
    lines = r.stderr.strip().splitlines()
    assert "Traceback" not in r.stderr and lines[-1].startswith("error: "), r.stderr
    assert len(lines) == 1 or (progress and sum(ln.startswith("error") for ln in lines) == 1), \
        r.stderr


@pytest.mark.parametrize("args,words", [
    (("--hardware",), "--hardware needs a port for at least one part: --vx300-port, "
                      "--wx250s-port, --stewart-port"),
    (("--vx300-port", "sim"), "--vx300-port drives a real device: add --hardware"),
    (("--stewart-port", "sim"), "--stewart-port drives a real device: add --hardware"),
    (("--hardware", "--stewart-port", "sim", "--baud", "57600"), "--baud is the Dynamixel"),
    (("--hardware", "--wx250s-port", "sim"), "--wx250s-port needs --stewart-port"),
])
def test_port_options_are_checked_first(tmp_path, args, words):
    r = run_cli("run-demo", *args, "--out", tmp_path / "o")
    _one_line(r)
    assert words in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args,words", [
    (("--vx300-port", "sim:missing=4"),
     "ViperX-300 (--vx300-port sim:missing=4): servo 4 (elbow): no reply (timeout) to PING"),
    (("--vx300-port", "sim:offset=3@50"),
     "ViperX-300 (--vx300-port sim:offset=3@50): servo 3 (shoulder shadow) reads +50 ticks"),
    (("--vx300-port", "sim:bogus=1"), "unknown key 'bogus'"),
    (("--vx300-port", "/nonexistent/ttyDXL"), "cannot open Dynamixel port /nonexistent/ttyDXL"),
    (("--stewart-port", "sim:drop"),
     "Stewart platform (--stewart-port sim:drop): "),
    (("--stewart-port", "sim:garble"), "no valid reply to V after 3 tries"),
    (("--stewart-port", "sim:nonsense"), "unknown fault 'nonsense'"),
    (("--stewart-port", "sim:latency=nan@3"), "latency must be within [0, 10] s, got nan"),
    (("--stewart-port", "sim:drop=0.5"), "only latency takes a value (latency=SECONDS)"),
    (("--stewart-port", "sim:latency=fast"), "expected latency=SECONDS, got 'latency=fast'"),
    (("--stewart-port", "/nonexistent/ttyACM0"), "cannot open the serial port"),
    # the arm answers, the platform does not: the arm is stopped too (torque off)
    (("--vx300-port", "sim", "--stewart-port", "sim:disconnect"),
     "ViperX-300: torque off, in order: gripper (8), wrist_rotate (7)"),
])
def test_a_device_that_does_not_answer_stops_the_demo_before_anything(tmp_path, args, words):
    r = run_cli("run-demo", "--hardware", *args, "--out", tmp_path / "o")
    _one_line(r)
    assert words in r.stderr
    assert not (tmp_path / "o").exists()  # no demo.mcap, no demo.png
    assert "bricks delivered" not in r.out


def test_vx_plan_joins_pieces_and_cuts_idle_time():
    from types import SimpleNamespace

    from shiplift_cli.demo.hardware import vx_plan

    t1 = np.linspace(10.0, 11.0, 51)
    t2 = np.linspace(11.0, 12.0, 51)       # starts where the first ends: shared sample
    t3 = np.linspace(32.5, 33.5, 51)       # after a 20.5 s drive
    q1 = np.linspace(0, 0.5, 51)[:, None] * np.ones(5)
    q2 = np.linspace(0.5, 0.2, 51)[:, None] * np.ones(5)
    q3 = np.linspace(0.2, 0.0, 51)[:, None] * np.ones(5)
    res = SimpleNamespace(vx_motion=[(t3, q3), (t1, q1), (t2, q2)],
                          vx_gripper=[(10.0, "open"), (12.0, "close"), (12.5, "open"),
                                      (33.5, "open")])
    p = vx_plan(res, ("a", "b", "c", "d", "e"), max_idle=2.0)
    assert p.t0 == 10.0 and p.js.t[0] == 0.0
    assert np.all(np.diff(p.js.t) > 0) and len(p.js.t) == 51 + 50 + 51
    assert p.idle_cut == pytest.approx(18.5)
    assert p.js.t[-1] == pytest.approx(33.5 - 10.0 - 18.5)
    np.testing.assert_array_equal(p.js.q[-1], q3[-1])
    assert [a for _, a in p.gripper] == ["open", "close", "open", "open"]
    assert [t for t, _ in p.gripper] == pytest.approx([0.0, 2.0, 2.5, 5.0])


def _spy_buses(monkeypatch):
    """Keep every simulated Dynamixel bus started, with the peak excursion of each servo."""
    from shiplift_cli.hw.dynamixel import sim as dynamixel_sim

    buses = []
    real = dynamixel_sim.sim_bus_for

    def spy(cfg, faults=None, **kw):
        bus = real(cfg, faults, **kw)
        bus.peak = {i: 0.0 for i in bus.servos}
        advance = bus._advance

        def tracked():
            advance()
            for i, s in bus.servos.items():
                bus.peak[i] = max(bus.peak[i], abs(s.position - 2048.0))
        bus._advance = tracked
        buses.append((cfg, bus))
        return bus

    monkeypatch.setattr(dynamixel_sim, "sim_bus_for", spy)
    return buses


def _torque_offs_after_last_on(bus) -> list:
    """Servo IDs in the order their torque went off after the last torque-on."""
    ons = [k for k, (_, v) in enumerate(bus.torque_log) if v == 1]
    offs = []
    for i, v in bus.torque_log[ons[-1] + 1:]:
        if v == 0 and i not in offs:
            offs.append(i)
    return offs


def _spy_platforms(monkeypatch):
    """The simulated Stewart platforms started, as a list filled as they start."""
    from shiplift_cli.hw.stewart import sim as stewart_sim

    platforms = []

    class Platform(stewart_sim.SimStewart):
        def start(self):
            platforms.append(self)
            return super().start()

    monkeypatch.setattr(stewart_sim, "SimStewart", Platform)
    return platforms


def _spy_plans(monkeypatch):
    from shiplift_cli.demo import hardware as demo_hw

    plans = []
    real = demo_hw.vx_plan

    def spy(*a, **kw):
        plans.append(real(*a, **kw))
        return plans[-1]

    monkeypatch.setattr(demo_hw, "vx_plan", spy)
    return plans


@pytest.mark.slow
def test_viperx_and_platform_play_the_demo_on_the_simulated_devices(tmp_path, monkeypatch):
    """One brick end to end: the ViperX plays its plan on the sim bus (position mode, gripper),
    the platform the ship phase's legs; the arm ends on the plan's last sample."""
    from shiplift_cli.hw.dynamixel.config import rad_from_ticks
    from shiplift_cli.io import iter_mcap
    from shiplift_cli.io._mcap import McapContents

    buses, plans = _spy_buses(monkeypatch), _spy_plans(monkeypatch)
    platforms = _spy_platforms(monkeypatch)
    r = run_cli("run-demo", "--hardware", "--vx300-port", "sim", "--stewart-port", "sim",
                "--bricks", 1, "--seed", 1, "--out", tmp_path)
    assert r.code == 0, r.stderr + r.out
    assert "1 of 1 bricks delivered to the ship" in r.out
    out = " ".join(r.out.split())
    assert out.count("hardware (sim)") == 2 and "gripper closed 2 times" in out
    (cfg, bus), = buses
    plan, = plans
    sign, offset, _, _ = cfg.arrays()
    q_end = rad_from_ticks(np.array([bus.servos[i].position for i in cfg.ids]), sign, offset)
    np.testing.assert_allclose(q_end, plan.js.q[-1], atol=0.011)
    assert bus.peak[2] > 0.3 * 4096 / (2 * np.pi)   # the shoulder really moved (> 0.3 rad)
    assert bus.peak[3] > 0.3 * 4096 / (2 * np.pi)   # and its shadow with it
    assert bus.goal_violations == []
    g = bus.servos[cfg.gripper.dxl_id]
    assert g.get("Goal_PWM") > 0                    # released at the end: open
    sim, = platforms                                # the ship phase: 16.5 s at 100 Hz
    assert sim.state.commands.count("G") >= 1651 and sim.state.errors_sent == 0
    assert sim.state.stops >= 1 and sim.state.watchdog_stops == 0
    assert "1651 goals at 100 Hz" in out
    contents = McapContents({}, {})
    topics = {m.topic for m in iter_mcap(tmp_path / "demo.mcap", contents=contents)}
    assert "/vx300/joint_states" in topics and (tmp_path / "demo.png").exists()
    assert set(contents.meta["hardware"]) == {"vx300", "stewart"}


def test_a_fault_mid_play_turns_the_viperx_torque_off(tmp_path, monkeypatch):
    buses = _spy_buses(monkeypatch)
    r = run_cli("run-demo", "--hardware", "--vx300-port", "sim:overload=6@400", "--bricks", 1,
                "--seed", 1, "--out", tmp_path / "o")
    _one_line(r, progress=True)
    assert "ViperX-300 (--vx300-port sim:overload=6@400): servo 6 (wrist_angle): hardware " \
           "error: overload" in r.stderr
    assert "torque off, in order: gripper (8), wrist_rotate (7)" in r.stderr
    (cfg, bus), = buses
    offs = _torque_offs_after_last_on(bus)
    assert offs == [8, 7, 6, 5, 4, 3, 2, 1]         # the driver's order, after the fault
    assert bus.peak[2] > 0.05 * 4096 / (2 * np.pi)  # it was moving when the fault came
    assert not (tmp_path / "o").exists()


def test_a_platform_fault_mid_play_stops_the_demo(tmp_path):
    r = run_cli("run-demo", "--hardware", "--stewart-port", "sim:disconnect@300", "--bricks", 1,
                "--seed", 1, "--out", tmp_path / "o")
    _one_line(r, progress=True)
    assert "Stewart platform (--stewart-port sim:disconnect@300): " in r.stderr
    assert "goals" in r.stderr and "serial port failed" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_widowx_compensates_in_real_time_on_the_simulated_platform_and_arm(tmp_path,
                                                                          monkeypatch):
    """The ship run again as the Fig. 12 loop closed on the devices' twins (pty, real
    drivers, 100 Hz wall clock): the platform takes every cycle's goal, the arm moves, the
    gripper closes and opens, and the measured gripper tracks its target to millimetres."""
    import re

    from shiplift_cli.hw import ship_plant
    from shiplift_cli.io import iter_mcap
    from shiplift_cli.io._mcap import McapContents

    assert ship_plant.MAX_LAG_S == 0.1   # the README's "stops if it falls 100 ms behind"
    buses = _spy_buses(monkeypatch)
    platforms = _spy_platforms(monkeypatch)
    r = run_cli("run-demo", "--hardware", "--wx250s-port", "sim", "--stewart-port", "sim",
                "--bricks", 1, "--seed", 1, "--out", tmp_path)
    assert r.code == 0, r.stderr + r.out
    contents = McapContents({}, {})
    list(iter_mcap(tmp_path / "demo.mcap", contents=contents))
    did = contents.meta["hardware"]["wx250s"]
    m = re.search(r"run 1: 1651 cycles, RMS ([0-9.]+) mm \(measured\), gripper closed "
                  r"([0-9.]+) mm from its target", did)
    assert m, did
    # compensating: 0.6 mm measured on the twins (also with two other processes on the two
    # cores), as the simulated loop's 0.67 mm; feedback only gives 4.9 mm and no compensation
    # 39 mm on the same waves (benchmarks/compensate.py), so 1.5 mm holds the full loop
    assert float(m.group(1)) < 1.5 and float(m.group(2)) < 1.5
    m = re.search(r"([0-9]+) late cycles \(worst ([0-9.]+) ms\)", did)
    assert m and float(m.group(2)) < 100.0
    assert set(contents.meta["hardware"]) == {"wx250s"}
    assert " ".join(r.out.split()).count("hardware (sim)") == 2  # the platform and the WidowX
    sim, = platforms
    assert sim.state.commands.count("G") >= 1651 and sim.state.errors_sent == 0
    (cfg, bus), = buses
    assert cfg.model == "wx250s"
    assert bus.peak[2] > 0.3 * 4096 / (2 * np.pi)   # the shoulder really moved
    assert bus.servos[cfg.gripper.dxl_id].get("Goal_PWM") > 0  # opened at the release
    assert (tmp_path / "demo.mcap").exists()


def test_a_widowx_fault_in_the_loop_stops_both(tmp_path, monkeypatch):
    buses = _spy_buses(monkeypatch)
    r = run_cli("run-demo", "--hardware", "--wx250s-port", "sim:overload=5@300",
                "--stewart-port", "sim", "--bricks", 1, "--seed", 1, "--out", tmp_path / "o")
    _one_line(r, progress=True)
    assert "WidowX-250 (--wx250s-port sim:overload=5@300, --stewart-port sim)" in r.stderr
    assert "overload" in r.stderr and "torque off, in order" in r.stderr
    assert "Stewart platform: stop acknowledged" in r.stderr
    (cfg, bus), = buses
    offs = _torque_offs_after_last_on(bus)
    assert offs == [9, 8, 7, 6, 5, 4, 3, 2, 1]        # the driver's order, after the fault
    assert bus.peak[2] > 0.02 * 4096 / (2 * np.pi)     # the loop was moving the arm
    assert not (tmp_path / "o").exists()


def test_the_loop_stops_when_it_falls_behind_real_time():
    from shiplift_cli.errors import DeviceError
    from shiplift_cli.hw.ship_plant import HardwarePlant

    now = [0.0]
    slept = []
    plant = HardwarePlant(None, None, None, 100.0, max_lag=0.05, clock=lambda: now[0],
                          sleep=lambda s: slept.append(s))
    plant._start = 0.0
    now[0] = 0.004
    plant.tick(0)                      # early: waits for cycle 1 at 10 ms
    assert slept == [pytest.approx(0.006)] and plant.late == 0
    now[0] = 0.030
    plant.tick(1)                      # 10 ms late: counted, goes on
    assert plant.late == 1 and plant.worst_lag == pytest.approx(0.010)
    now[0] = 0.100
    with pytest.raises(DeviceError, match="fell 70 ms behind real time at cycle 2"):
        plant.tick(2)


def test_the_loop_stops_at_the_default_100_ms_behind():
    from shiplift_cli.errors import DeviceError
    from shiplift_cli.hw.ship_plant import HardwarePlant

    now = [0.0]
    plant = HardwarePlant(None, None, None, 100.0, clock=lambda: now[0], sleep=lambda s: None)
    plant._start = 0.0
    now[0] = 0.010 + 0.0995
    plant.tick(0)                      # 99.5 ms late: counted, goes on
    assert plant.late == 1
    now[0] = 0.020 + 0.1005
    with pytest.raises(DeviceError, match=r"fell 100 ms behind .* \(0.01 s; limit 100 ms\)"):
        plant.tick(1)


@pytest.mark.slow
def test_a_slow_platform_link_stops_the_loop_100_ms_behind_and_both_devices(tmp_path,
                                                                           monkeypatch):
    """The platform's twin answers every request 40 ms late from request 800 on (within the
    driver's 50 ms timeout, so a slow link, not a dead one): each 10 ms cycle then takes over
    40 ms, the loop falls ~30 ms further behind per cycle, and it stops at its first cycle more
    than 100 ms behind, with the arm's torque off in order and the platform stopped."""
    import re

    buses = _spy_buses(monkeypatch)
    r = run_cli("run-demo", "--hardware", "--wx250s-port", "sim",
                "--stewart-port", "sim:latency=0.04@800", "--bricks", 1, "--seed", 1,
                "--out", tmp_path / "o")
    _one_line(r, progress=True)
    m = re.search(r"the compensation loop fell ([0-9]+) ms behind real time at cycle ([0-9]+) "
                  r"\(([0-9.]+) s; limit 100 ms\); stopped", r.stderr)
    assert m, r.stderr
    # stopped at the first check past 100 ms: each cycle adds the 40 ms reply delay less the
    # 10 ms period plus its own work (~35 ms measured), so the stop is within one step of it
    # (bound: one reply delay and a slow cycle's work on a loaded machine)
    assert 100 <= int(m.group(1)) < 100 + 40 + 40
    assert int(m.group(2)) > 3                                  # it ran before the link slowed
    assert "torque off, in order" in r.stderr and "Stewart platform: stop acknowledged" in r.stderr
    (cfg, bus), = buses
    assert _torque_offs_after_last_on(bus) == [9, 8, 7, 6, 5, 4, 3, 2, 1]
    assert not (tmp_path / "o").exists()


def test_the_platform_plan_is_clamped_and_held_to_the_speed_limit_before_the_check():
    """What run-demo --hardware sends the platform passes its own check_legs: the default run
    asked leg 4 for 32.1 of 32 mm/s for one step (18.5 s) and stopped the demo there. Over
    random walks that overshoot the stroke and the speed here and there, clip_legs with the
    sample times gives a series check_legs accepts, equal to the input where it kept to both."""
    from shiplift_cli.demo.hardware import check_legs
    from shiplift_cli.stewart import clip_legs, load_geometry

    geom = load_geometry(None)
    rate = 100.0
    rng = np.random.default_rng(4)
    for _ in range(20):
        steps = rng.normal(0.0, 0.6 * geom.speed_max / rate, (600, 6))
        steps[rng.integers(0, 600, 5)] *= 3.0                # a few steps too fast
        legs = np.clip(geom.stroke / 2 + np.cumsum(steps, axis=0), -0.002, geom.stroke + 0.002)
        with pytest.raises(Exception, match="above the limit|outside the stroke"):
            check_legs(geom, legs, rate)
        clipped, _, rep = clip_legs(geom, legs, t=np.arange(len(legs)) / rate)
        check_legs(geom, clipped, rate)                      # raises if anything is left
        assert rep.speed_samples > 0
        bad = ((legs < 0) | (legs > geom.stroke)).any(1)
        bad[1:] |= (np.abs(np.diff(legs, axis=0)) * rate > geom.speed_max).any(1)
        first = int(np.argmax(bad))                          # up to there the input is kept
        np.testing.assert_array_equal(clipped[:first], legs[:first])
