"""The real pyserial driver against the simulated platform on a pty, faults included."""

import time

import numpy as np
import pytest
from _stewart_util import geometry

from shiplift_cli.errors import DeviceError
from shiplift_cli.hw.stewart import protocol as P
from shiplift_cli.hw.stewart.driver import StewartSerial
from shiplift_cli.hw.stewart.play import play_series
from shiplift_cli.hw.stewart.sim import FAULT_KINDS, SimFaults, SimStewart
from shiplift_cli.stewart import leg_lengths

pytest.importorskip("serial")
G = geometry()


def test_crc_check_value_and_framing():
    assert P.crc8(b"123456789") == 0xF4  # CRC-8/SMBUS catalogue check value
    line = P.frame("G", 7, 25000, 1, 2, 3, 4, 5)
    assert line.endswith(b"\n") and line.count(b"*") == 1
    assert P.parse(line) == ["G", "7", "25000", "1", "2", "3", "4", "5"]
    bad = line.replace(b"25000", b"25001")
    with pytest.raises(P.ProtocolError) as e:
        P.parse(bad)
    assert e.value.code == P.ERR_CRC
    with pytest.raises(P.ProtocolError):
        P.parse(b"G 1 2 3\n")


def test_driver_talks_to_the_sim():
    with SimStewart(G) as sim:
        with StewartSerial(sim.port, watchdog=None) as d:
            info = d.version()
            assert info.legs == 6 and abs(info.stroke - G.stroke) < 1e-6
            q0 = np.array(d.read())
            assert np.allclose(q0, G.stroke / 2, atol=2e-4)
            goal = np.full(6, 0.026)
            for _ in range(40):
                m = d.goal(goal)
                time.sleep(0.005)
            assert np.allclose(m, goal, atol=3e-4)  # followed through lag + noise
            d.home()
            d.stop()
        assert sim.state.stops == 1 and not sim.state.moving


def test_out_of_range_goal_is_an_error_reply():
    with SimStewart(G) as sim, StewartSerial(sim.port, watchdog=None) as d:
        with pytest.raises(DeviceError, match="error 4"):
            d.goal([0.06, 0.02, 0.02, 0.02, 0.02, 0.02])


def test_transient_drops_and_garbles_are_retried():
    faults = SimFaults(drop_rate=0.2, garble_rate=0.2, seed=3)
    with SimStewart(G, faults) as sim, StewartSerial(sim.port, retries=6, watchdog=None) as d:
        for _ in range(30):
            d.goal(np.full(6, 0.025))
        assert any("retry" in e for _, e in d.events)


def test_host_watchdog_sends_stop_when_streaming_stalls():
    with SimStewart(G, watchdog=10.0) as sim:  # device watchdog out of the way
        with StewartSerial(sim.port, watchdog=0.1) as d:
            d.goal(np.full(6, 0.027))
            time.sleep(0.4)  # the host "hangs"
            assert d.watchdog_fired
        assert sim.state.stops >= 1 and not sim.state.moving


def test_device_watchdog_stops_when_the_host_vanishes():
    with SimStewart(G, watchdog=0.1) as sim:
        d = StewartSerial(sim.port, watchdog=None)
        d.goal(np.full(6, 0.03))
        d.close()
        time.sleep(0.3)
        assert sim.state.watchdog_stops == 1 and not sim.state.moving


@pytest.mark.parametrize("kind", FAULT_KINDS)
def test_each_fault_ends_in_a_clean_stop(kind):
    """Stream through play_series; the persistent fault ends it with motion stopped."""
    q = leg_lengths(G, G.home + np.zeros((40, 6)))
    with SimStewart(G, SimFaults.persistent(kind, after=8, latency=0.2), watchdog=0.2) as sim:
        d = StewartSerial(sim.port, timeout=0.05, retries=1, watchdog=0.1)
        try:
            res = play_series(d, G, q, rate=200.0)
        finally:
            d.close()
        time.sleep(0.3)  # long enough for the device's own watchdog
        with sim.lock:
            st = sim.state
            moving, stops, wd = st.moving, st.stops, st.watchdog_stops
    assert res.fault is not None and len(res.t) < 40
    assert len(res.t) >= 1  # the samples before the fault are recorded (6 on an idle machine)
    assert not moving
    if kind == "disconnect":
        assert "disconnected" in res.fault and not res.stopped_cleanly
    else:
        assert stops >= 1 or wd >= 1  # the stop reached the device (its reply may not come back)
    assert any("stop" in e for _, e in res.events)


def test_open_fails_cleanly():
    with pytest.raises(DeviceError, match="cannot open"):
        StewartSerial("/dev/does-not-exist-shiplift")


def test_preroll_reaches_the_first_sample_within_the_speed():
    from shiplift_cli.hw.stewart.play import preroll

    a, b = np.full(6, 0.02), np.array([0.03, 0.02, 0.01, 0.025, 0.02, 0.02])
    p = preroll(a, b, 100.0, 0.016)
    assert np.allclose(p[-1], b)
    steps = np.abs(np.diff(np.vstack([a, p]), axis=0))
    assert steps.max() <= 0.016 / 100 + 1e-12
    assert preroll(a, a + 1e-4, 100.0, 0.016).shape == (0, 6)


def test_recording_says_why_the_stream_ended():
    q = leg_lengths(G, G.home + np.zeros((30, 6)))
    with SimStewart(G, SimFaults.persistent("drop", after=10)) as sim:
        with StewartSerial(sim.port, timeout=0.03, retries=1) as d:
            res = play_series(d, G, q, rate=200.0)
    assert "no valid reply to G after 2 tries" in res.fault
    assert any("retry 1 of G" in e for _, e in res.events)


def test_the_play_loop_runs_with_the_collector_frozen_and_thaws_after():
    """Inside play_series every object older than the loop is out of the cyclic GC's reach
    (no 100 ms full collection in a cycle, hw/_realtime.py); after it, nothing stays frozen,
    also when the loop ends on a fault."""
    import gc

    frozen = []
    q = leg_lengths(G, G.home + np.zeros((20, 6)))
    for faults in (SimFaults(), SimFaults.persistent("drop", after=10)):
        with SimStewart(G, faults) as sim:
            with StewartSerial(sim.port, timeout=0.03, retries=1) as d:
                play_series(d, G, q, rate=200.0,
                            on_sample=lambda *a: frozen.append(gc.get_freeze_count()))
        assert gc.get_freeze_count() == 0
    assert frozen and min(frozen) > 1000
