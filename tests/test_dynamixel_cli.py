"""``shiplift arm connect|play|record`` against ``--port sim`` (the simulated bus, in-process).

Until the arm group exists (branch ``arm``), the commands are registered on a temporary
``arm`` group for these tests; once ``commands/main.py`` calls ``arm_hw.register(arm.app)``,
the real group is used.
"""

import numpy as np
import pytest
import typer
from conftest import run_cli


@pytest.fixture(autouse=True, scope="module")
def arm_group():
    from shiplift_cli.commands import arm_hw, main

    names = {g.name for g in main.app.registered_groups}
    if "arm" in names:
        yield
        return
    grp = typer.Typer(help="Interbotix arms (temporary group for the hw tests).",
                      no_args_is_help=True)
    arm_hw.register(grp)
    main.app.add_typer(grp, name="arm")
    try:
        yield
    finally:
        main.app.registered_groups[:] = [g for g in main.app.registered_groups
                                         if g.typer_instance is not grp]


def _traj(tmp_path, names, duration=0.3, rate=50.0, amp=0.1, name="traj.npz"):
    from shiplift_cli.io import JointSeries, write_joint_series

    t = np.arange(0, duration + 1e-9, 1 / rate)
    q = amp * np.sin(2 * np.pi * t / duration)[:, None] * np.ones(len(names))
    p = tmp_path / name
    write_joint_series(p, JointSeries(t, q, None, names))
    return p


WX = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
VX = ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")


def test_connect_shows_a_table():
    r = run_cli("arm", "connect", "--model", "wx250s", "--port", "sim")
    assert r.code == 0, r.stderr
    assert "wx250s on sim: 9 servos answer" in r.out
    for name in WX + ("gripper",):
        assert name in r.out
    assert "3 (+0 ticks)" in r.out and "q [rad]" in r.out and "q [deg]" in r.out


@pytest.mark.parametrize("model,names,mode", [("vx300", VX, "position"),
                                              ("wx250s", WX, "velocity")])
def test_play_npz_and_mcap(tmp_path, model, names, mode):
    p = _traj(tmp_path, names, name="t.mcap" if mode == "velocity" else "t.npz")
    r = run_cli("arm", "play", p, "--model", model, "--port", "sim", "--mode", mode,
                "--approach-speed", "1")
    assert r.code == 0, r.stderr
    assert f"(sim, {mode} mode): 16 samples in " in r.out


def test_play_out_of_limits_refused_before_the_port(tmp_path):
    p = _traj(tmp_path, VX, amp=1.5)  # shoulder beyond 1.2563 rad
    r = run_cli("arm", "play", p, "--model", "vx300", "--port", "/nonexistent/ttyDXL")
    assert r.code == 2
    assert r.stderr.count("\n") == 1 and "shoulder at 1.4" in r.stderr
    assert "cannot open" not in r.stderr  # checked before the port


def test_play_wrong_joint_names(tmp_path):
    p = _traj(tmp_path, VX)
    r = run_cli("arm", "play", p, "--model", "wx250s", "--port", "sim")
    assert r.code == 2 and "forearm_roll" in r.stderr and r.stderr.count("\n") == 1


@pytest.mark.parametrize("spec,words", [
    ("sim:missing=4", "servo 4 (elbow): no reply (timeout) to PING"),
    ("sim:timeout=100", "no reply (timeout)"),
    ("sim:corrupt=100", "corrupt reply"),
    ("sim:overload=6@90", "servo 6 (wrist_angle): hardware error: overload"),
    ("sim:offset=3@50", "servo 3 (shoulder shadow) reads +50 ticks"),
])
def test_play_faults_exit_2_with_torque_off(tmp_path, spec, words):
    p = _traj(tmp_path, VX, duration=0.6)
    r = run_cli("arm", "play", p, "--model", "vx300", "--port", spec, "--approach-speed", "1")
    assert r.code == 2, r.stderr
    assert words in r.stderr and "torque off, in order: gripper (8)" in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_record_writes_joint_states(tmp_path):
    from shiplift_cli.io import iter_mcap, read_joint_series

    out = tmp_path / "joints.mcap"
    r = run_cli("arm", "record", "-o", out, "--model", "wx250s", "--port", "sim",
                "--duration", "0.2", "--rate", "50")
    assert r.code == 0, r.stderr
    js = read_joint_series(out)
    assert js.names == WX + ("gripper",) and len(js) == 10
    assert {m.topic for m in iter_mcap(out)} == {"/wx250s/joint_states"}


def test_record_then_play_the_recording_from_stdin(tmp_path):
    out = tmp_path / "joints.mcap"
    r = run_cli("arm", "record", "-o", out, "--model", "vx300", "--port", "sim",
                "--duration", "0.2", "--rate", "50")
    assert r.code == 0, r.stderr
    r = run_cli("arm", "play", "-", "--model", "vx300", "--port", "sim", stdin=out.read_bytes())
    assert r.code == 0, r.stderr
    assert "(sim, position mode): 10 samples" in r.out


@pytest.mark.parametrize("args,words", [
    (("--rate", "0"), "--rate"),
    (("--duration", "-1"), "--duration"),
    (("--port", "sim:bogus=1"), "unknown key 'bogus'"),
    (("--port", "sim:missing=2"), "servo 2 (shoulder): no reply"),
    (("--model", "px100"), "no Dynamixel layout for 'px100'"),
    (("--port", "/nonexistent/ttyDXL"), "cannot open Dynamixel port /nonexistent/ttyDXL"),
])
def test_record_bad_input_exit_2_no_file(tmp_path, args, words):
    out = tmp_path / "joints.mcap"
    r = run_cli("arm", "record", "-o", out, "--port", "sim", "--duration", "0.1", *args)
    assert r.code == 2
    assert words in r.stderr and r.stderr.count("\n") == 1
    assert list(tmp_path.iterdir()) == []
