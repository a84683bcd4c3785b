"""The arm driver (real dynamixel_sdk code path) against the simulated Protocol 2.0 bus."""

import time

import numpy as np
import pytest

from shiplift_cli.errors import DeviceError, InputError, LimitError
from shiplift_cli.hw.dynamixel.config import load_dxl_config
from shiplift_cli.hw.dynamixel.driver import DynamixelArm
from shiplift_cli.hw.dynamixel.sim import SimFaults, sim_bus_for
from shiplift_cli.hw.dynamixel.stream import check_trajectory, play_trajectory, record_joints
from shiplift_cli.io import JointSeries

WX = load_dxl_config("wx250s")
VX = load_dxl_config("vx300")
# defined torque-off order: gripper, wrist to base, each shadow before its master
WX_ORDER = [9, 8, 7, 6, 5, 4, 3, 2, 1]


def _arm(cfg, bus):
    return DynamixelArm(cfg, bus.port, latency_ms=bus.latency_ms)


def _sine(cfg, duration=0.4, rate=50.0, amp=0.15, bias=0.05):
    t = np.arange(0, duration + 1e-9, 1 / rate)
    q = bias + amp * np.sin(2 * np.pi * t / duration)[:, None] * np.ones(len(cfg.names))
    return JointSeries(t, q, None, cfg.names)


def _torque_off_order(bus, since=0):
    """IDs in the order torque went off after the last torque-on (or ``since``)."""
    ons = [k for k, (_, v) in enumerate(bus.torque_log) if v == 1]
    since = max(since, ons[-1] + 1 if ons else 0)
    seen = []
    for dxl_id, v in bus.torque_log[since:]:
        if v == 0 and dxl_id not in seen:
            seen.append(dxl_id)
    return seen


def test_sdk_port_handler_opens_the_pty_at_1_mbps():
    from dynamixel_sdk import PacketHandler, PortHandler

    with sim_bus_for(WX) as bus:
        port = PortHandler(bus.port)
        assert port.openPort() and port.setBaudRate(1_000_000)
        try:
            for _ in range(3):  # the SDK's own 34 ms timeout can pass on a loaded machine
                model, result, error = PacketHandler(2.0).ping(port, 1)
                if result == 0:
                    break
            assert (model, result, error) == (1020, 0, 0)
            # the SDK's timeout arithmetic: 11 bytes at 1 Mbps + 2 x 16 ms latency + 2 ms
            port.setPacketTimeout(11)
            assert port.packet_timeout == pytest.approx(0.11 + 34.0)
            _, result, _ = PacketHandler(2.0).ping(port, 42)  # nobody: times out
            assert result == -3001
        finally:
            port.closePort()


def test_connect_pings_checks_shadows_reads_positions():
    q0 = np.array([0.1, -0.2, 0.3, 0.0, -0.4, 0.5])
    with sim_bus_for(WX, q0=q0) as bus, _arm(WX, bus) as arm:
        state = arm.connect()
        assert arm.models == {1: 1020, 2: 1020, 3: 1020, 4: 1020, 5: 1020, 6: 1020, 7: 1020,
                              8: 1060, 9: 1060}
        assert np.allclose(state.q, q0, atol=np.pi / 4096)
        assert state.shadow_error == {3: 0, 5: 0}
        assert state.gripper_q == pytest.approx(0.0)


def test_sync_read_is_one_round_trip_and_fast():
    with sim_bus_for(VX) as bus, _arm(VX, bus) as arm:
        arm.connect()
        n0 = bus.instructions
        t0 = time.perf_counter()
        for _ in range(100):
            arm.read()
        per_read = (time.perf_counter() - t0) / 100
        assert bus.instructions - n0 == 100  # one SYNC_READ packet per read
        assert per_read < 0.01  # ~0.2 ms measured on the simulated bus


@pytest.mark.parametrize("cfg,mode", [(VX, "position"), (WX, "velocity")])
def test_play_tracks_a_trajectory(cfg, mode):
    js = _sine(cfg)
    with sim_bus_for(cfg) as bus, _arm(cfg, bus) as arm:
        arm.connect()
        arm.configure(mode)
        rep = play_trajectory(arm, js, approach_speed=1.0)
        assert rep.samples == len(js) and rep.mode == mode
        assert rep.approach == pytest.approx(0.05, abs=1e-3)
        assert rep.max_error < 0.15 and rep.final_error < 0.02
        assert 20 < rep.rate < 60  # 50 Hz planned; a loaded CI machine sends some late
    assert bus.goal_violations == []
    # the shadows followed their masters through Secondary_ID without being addressed
    assert abs(bus.servos[3].position - bus.servos[2].position) < 1
    assert abs(bus.servos[5].position - bus.servos[4].position) < 1


def test_record_has_interbotix_names_and_gripper():
    with sim_bus_for(WX) as bus, _arm(WX, bus) as arm:
        arm.connect()
        js = record_joints(arm, 0.1, 100)
    assert js.names == WX.names + ("gripper",)
    assert js.q.shape == (10, 7) and np.all(np.diff(js.t) > 0)


def test_position_goal_outside_limits_is_refused_before_the_bus():
    with sim_bus_for(VX) as bus:
        with pytest.raises(LimitError, match="shoulder goal 1.5000 rad is outside") as ei:
            with _arm(VX, bus) as arm:
                arm.connect()
                arm.configure("position")
                since = len(bus.torque_log)
                arm.write_positions([0, 1.5, 0, 0, 0])
        assert "torque off, in order: gripper (8), wrist_rotate (7)" in str(ei.value)
        assert bus.goal_violations == []
        assert not any(s.torque for s in bus.servos.values())
        assert _torque_off_order(bus, since)[:7] == [8, 7, 6, 5, 4, 3, 2]


def test_configure_refuses_an_arm_resting_outside_its_limits():
    q0 = np.array([0, 0, 0, 0, 0, 0])
    with sim_bus_for(WX, q0=q0) as bus:
        bus.servos[7].position = 905.0  # wrist_angle below its 910-tick firmware limit
        bus.servos[7]._publish(0.0)
        with pytest.raises(LimitError, match="the arm rests outside its limits .*wrist_angle"):
            with _arm(WX, bus) as arm:
                arm.connect()
                arm.configure("position")
        assert bus.goal_violations == []


def test_speed_limit_between_goals():
    with sim_bus_for(VX) as bus, _arm(VX, bus) as arm:
        arm.connect()
        arm.configure("position")
        arm.write_positions(np.zeros(5), dt=0.02)
        with pytest.raises(LimitError, match="elbow would move at 5.000 rad/s"):
            arm.check_positions([0, 0, 0.1, 0, 0], dt=0.02)
        arm.write_positions([0, 0, 0.05, 0, 0], dt=0.02)  # 2.5 rad/s: allowed
        with pytest.raises(InputError, match="not in velocity mode"):
            arm.write_velocities(np.zeros(5))


def test_velocity_goal_checks():
    q0 = np.array([0, 0, 1.6, 0, 0, 0])  # elbow near its upper limit 1.6045
    with sim_bus_for(WX, q0=q0) as bus, _arm(WX, bus) as arm:
        arm.connect()
        arm.configure("velocity")
        with pytest.raises(LimitError, match="beyond the limit 3.142 rad/s"):
            arm.check_velocities([0, 0, 0, 0, 0, 3.3])
        with pytest.raises(LimitError,
                           match=r"elbow at 1.5999 rad would pass its limit \[-2.1467, 1.6045\]"):
            arm.check_velocities([0, 0, 0.5, 0, 0, 0])
        arm.write_velocities([0, 0, -0.5, 0, 0, 0])  # away from the limit: fine


def test_bus_watchdog_stops_a_stalled_velocity_stream():
    with sim_bus_for(WX) as bus, _arm(WX, bus) as arm:
        arm.connect()
        arm.configure("velocity", watchdog=0.06)
        assert arm.watchdog == pytest.approx(0.06)
        assert all(bus.servos[j.dxl_id].get("Bus_Watchdog") == 3 for j in WX.joints)
        arm.read()
        arm.write_velocities(np.full(6, 0.3))
        arm.read()  # a round trip: the sim has handled the write
        assert bus.servos[1].get("Goal_Velocity") == 13
        time.sleep(0.15)  # the host stalls
        arm.read()  # the sim steps its servos on traffic: the watchdog has fired
        assert bus.servos[1].get("Bus_Watchdog") == 255
        assert bus.servos[1].get("Goal_Velocity") == 0
        # the read after the stall does not hide it: the servos ignore goals until cleared
        with pytest.raises(DeviceError, match=r"silent for \d+ ms, longer than the servos' "):
            arm.write_velocities(np.zeros(6))
        arm.configure("velocity", watchdog=0.06)  # clears it
        assert bus.servos[1].get("Bus_Watchdog") == 3
        arm.read()
        arm._last_io -= 0.2  # pretend the host stalled again
        with pytest.raises(DeviceError, match="silent for 2.. ms, longer than the servos' "
                           "Bus_Watchdog \\(60 ms\\)"):
            arm.write_velocities(np.zeros(6))


def test_gripper_pwm_and_current_modes(tmp_path):
    with sim_bus_for(WX) as bus, _arm(WX, bus) as arm:
        arm.connect()
        arm.configure("position")
        arm.write_gripper(0.5)
        assert bus.servos[9].get("Operating_Mode") == 16
        assert bus.servos[9].get("Goal_PWM") == 442
        with pytest.raises(LimitError):
            arm.check_positions([np.nan] * 6)
    text = (open(VX_PATH).read().replace("mode: pwm, limit: 885", "mode: current, limit: 1193"))
    p = tmp_path / "vx300.yaml"
    p.write_text(text)
    cfg = load_dxl_config(p)
    with sim_bus_for(cfg) as bus, _arm(cfg, bus) as arm:
        arm.connect()
        arm.configure("position")
        arm.write_gripper(-0.25)
        assert bus.servos[8].get("Operating_Mode") == 0
        assert bus.servos[8].get("Goal_Current") == -298


VX_PATH = str(__import__("importlib.resources").resources.files("shiplift_cli.calib")
              .joinpath("dynamixel", "vx300.yaml"))


def test_sim_status_errors_reach_the_driver():
    with sim_bus_for(VX) as bus, _arm(VX, bus) as arm:
        arm.connect()
        arm.configure("position")
        # Operating_Mode is EEPROM: locked while torque is on (status error 7)
        with pytest.raises(DeviceError, match=r"servo 1 \(waist\): access error \(status "
                           r"packet to write Operating_Mode\)"):
            arm._write(1, "Operating_Mode", 1)
    # caught inside the block: a normal exit leaves torque on (the arm holds its pose)
    assert all(bus.servos[i].torque for i in VX.ids)


def test_check_trajectory_names_the_sample():
    js = _sine(VX)
    q = js.q.copy()
    q[7, 1] = 1.4
    with pytest.raises(LimitError, match=r"sample 7 \(t = 0.140 s\): shoulder at 1.4000 rad "
                       "is above its limit 1.2563"):
        check_trajectory(JointSeries(js.t, q, None, js.names), DynamixelArm(VX, "x").limits)
    q = js.q.copy()
    q[3:, 0] += 0.2  # a 0.2 rad jump in 20 ms
    with pytest.raises(LimitError,
                       match=r"samples 2-3 .*waist moves at 11.659 rad/s, above the limit 3.142"):
        check_trajectory(JointSeries(js.t, q, None, js.names), DynamixelArm(VX, "x").limits)


FAULTS = {
    "missing servo": (SimFaults(missing={4}), r"servo 4 \(elbow\): no reply \(timeout\) to PING"),
    "corrupt replies": (SimFaults(corrupt_after=100), r"corrupt reply \(CRC error"),
    "timeout": (SimFaults(silent_after=100), r"no reply \(timeout\) to sync read"),
    "overload": (SimFaults(overload={4: 80}), r"servo 4 \(elbow\): hardware error: overload"),
    "shadow offset": (SimFaults(offsets={5: -30}), r"servo 5 \(elbow shadow\) reads -30 ticks"),
}


@pytest.mark.parametrize("name", list(FAULTS))
def test_each_fault_stops_with_torque_off(name):
    faults, pattern = FAULTS[name]
    with sim_bus_for(WX, faults) as bus:
        since = len(bus.torque_log)
        with pytest.raises(DeviceError, match=pattern) as ei:
            with _arm(WX, bus) as arm:
                arm.connect()
                arm.configure("velocity")
                for _ in range(200):
                    arm.read()
                    arm.write_velocities(np.full(6, 0.2))
        assert "torque off, in order" in str(ei.value)
        assert not any(s.torque for s in bus.servos.values())
        order = [i for i in _torque_off_order(bus, since) if i not in faults.missing]
        assert order == [i for i in WX_ORDER if i not in faults.missing]
        # velocity goals were zeroed first (unless the bus was already silent)
        assert all(bus.servos[j.dxl_id].get("Goal_Velocity") == 0 for j in WX.joints)
    assert bus.goal_violations == []


def test_fault_mid_trajectory_stops_the_stream():
    js = _sine(VX, duration=0.6)
    with sim_bus_for(VX) as bus:
        with pytest.raises(DeviceError, match="no reply"):
            with _arm(VX, bus) as arm:
                arm.connect()
                arm.configure("position")
                bus.inject(silent_after=bus.replies + 20)
                play_trajectory(arm, js, approach_speed=1.0)
        assert not any(s.torque for s in bus.servos.values())


def test_wrong_model_and_bad_port():
    with sim_bus_for(VX) as bus:
        with pytest.raises(DeviceError, match="servo 1 \\(waist\\) is model number 1120"):
            with _arm(WX, bus) as arm:
                arm.connect()
    with pytest.raises(DeviceError, match="cannot open Dynamixel port /nonexistent/ttyDXL"):
        with DynamixelArm(WX, "/nonexistent/ttyDXL") as arm:
            arm.connect()


def test_sim_threads_stop():
    import threading

    before = {t.name for t in threading.enumerate()}
    with sim_bus_for(WX):
        assert "dxl-sim" in {t.name for t in threading.enumerate()}
    assert "dxl-sim" not in {t.name for t in threading.enumerate()} - before
