"""``--live-view`` streaming, measured against the same runs without it (issue 30 targets in
brackets). A Foxglove client runs in its own process (tests/_foxglove_client.py), on 127.0.0.1.

* compensate at 100 Hz: CPU time of this process (the server's Rust threads included) for the
  simulation plus the recording, without a live view (anchor), paced at real time sending
  nothing, and paced streaming to a reading client [streaming adds <= 5 % CPU]; the least of 3
  runs each; how late the replay released messages (of the last run).
* stewart play on the simulated platform at 100 Hz: overruns and the worst cycle (reply time
  minus schedule) without a live view, with a reading client, and with a client that stops
  reading [<= 1 ms added to the worst cycle; a stuck client loses messages, not cycles].
* run-demo --live-view with a reading client: does the replay keep up (messages released more
  than 10 ms late, the worst lateness) [holds real time on 2 cores].

This machine may be shared: the load average is printed first; read the timings with it.
Run: ``python benchmarks/live.py [--quick]`` (--quick: shorter runs, run-demo at --speed 4).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from _util import table  # noqa: E402

CLIENT = ROOT / "tests" / "_foxglove_client.py"


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def client(port: int, mode: str, seconds: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(CLIENT), str(port), mode, str(seconds)],
                            stdout=subprocess.PIPE, text=True)


class _Pacer:
    """A live view that sends nothing: the replay's pacing alone (the streaming anchor)."""

    late, worst_late_s, messages = 0, 0.0, 0

    def advertise_all(self, items):
        pass

    def __call__(self, *msg):
        self.messages += 1


def compensate(seconds: float, repeat: int) -> None:
    from shiplift_cli.commands.compensate import _waves, write_run

    from shiplift_cli.control.compensation import load_rig, simulate
    from shiplift_cli.io.live import LiveView

    rig = load_rig()
    traj = _waves(None, 4.0, 8.0, 25.0, 1e-2, 0, seconds + 20.0)
    simulate(rig, traj, "full", "hold", 1.0, 0)  # warm-up
    out = Path("/tmp") / f"shiplift_live_bench_{os.getpid()}.mcap"
    c0 = time.process_time()
    run = simulate(rig, traj, "full", "hold", seconds, 0)
    t_sim = time.process_time() - c0
    sim_s = float(run.t[-1] - run.t[0])
    cpu, late = {}, {}
    for _ in range(repeat):  # the least CPU of each case: others' load only ever adds
        for case in ("file", "paced", "live"):
            port = free_port()
            live = LiveView("127.0.0.1", port) if case == "live" else _Pacer() \
                if case == "paced" else None
            cl = client(port, "read", 60) if case == "live" else None
            c0, w0 = time.process_time(), time.perf_counter()
            write_run(out, run, rig, live=live, speed=1.0, wait=20.0 if cl else 0.0)
            c = (time.process_time() - c0, time.perf_counter() - w0)
            if case not in cpu or c[0] < cpu[case][0]:
                cpu[case] = c
            if live is not None:
                late[case] = (live.late, live.worst_late_s, live.messages)
            if case == "live":
                live.close()
                got = int(cl.communicate(timeout=30)[0].split()[-1])
    out.unlink(missing_ok=True)
    rows = []
    for case, name in (("file", "anchor: simulate + write MCAP"),
                       ("paced", "+ paced at 1x, nothing sent"),
                       ("live", "+ paced at 1x, streamed to a client")):
        c = t_sim + cpu[case][0]
        n_late, worst, _ = late.get(case, (0, 0.0, 0))
        rows.append([name, f"{c:.2f}", f"{100 * c / sim_s:.1f}", f"{c / (t_sim + cpu['file'][0]):.2f}",
                     f"{cpu[case][1]:.1f}", "-" if case == "file" else f"{n_late}",
                     "-" if case == "file" else f"{worst * 1e3:.0f}"])
    print(table(f"compensate, {sim_s:.1f} s hold at 100 Hz ({run.t.size} cycles, "
                f"{late['live'][2]} messages; the client got {got})",
                ["case", "CPU [s]", "% of one core", "x anchor", "wall [s]", "late > 10 ms",
                 "worst late [ms]"], rows))
    for ref, name in (("file", "the unpaced run"), ("paced", "the paced run sending nothing")):
        add = cpu["live"][0] - cpu[ref][0]
        pct = 100 * add / (t_sim + cpu[ref][0])
        print(f"streaming adds {add:+.3f} s CPU against {name}: {pct:+.1f} % of the command's CPU, "
              f"{100 * add / sim_s:+.1f} % of one core [<= 5 %]: {'PASS' if pct <= 5 else 'FAIL'}")


def _play(case, geom, q, ts, eta, rate, seconds):
    """One stewart play on the simulated platform: (overruns, cycle median, p99, worst [ms],
    what the client got)."""
    import numpy as np
    from shiplift_cli.commands.stewart import _live_samples

    from shiplift_cli.hw.stewart.driver import StewartSerial
    from shiplift_cli.hw.stewart.play import play_series
    from shiplift_cli.hw.stewart.sim import SimStewart
    from shiplift_cli.io import open_mcap_writer
    from shiplift_cli.io.live import LiveView

    live, cl, w = None, None, None
    if case != "no live view":
        port = free_port()
        live = LiveView("127.0.0.1", port)
        cl = client(port, "read" if case == "reading client" else "stuck", seconds + 30)
        w = open_mcap_writer(None, live=live)
        writer = w.__enter__()
    with SimStewart(geom) as sim:
        drv = StewartSerial(sim.port, timeout=0.05, retries=2, watchdog=0.25)
        try:
            cb = None if live is None else _live_samples(live, writer, 20.0, geom, ts, eta)
            res = play_series(drv, geom, q, rate, on_sample=cb)
        finally:
            drv.close()
    got = "-"
    if live is not None:
        live.drain()
        w.__exit__(None, None, None)
        live.close()
        got = f"{cl.communicate(timeout=40)[0].split()[-1]} of {live.messages}"
    # a cycle's time: from when it could start (its due time, or the previous reply when that
    # came later) to its reply; the loop's own work of the cycle before falls in it when there
    # is no slack left
    start = np.maximum(res.t, np.concatenate([[-np.inf], res.t_wall[:-1]]))
    cyc = (res.t_wall - start) * 1e3
    return res.overruns, np.median(cyc), np.percentile(cyc, 99), cyc.max(), got


def stewart(seconds: float, repeat: int) -> None:
    import numpy as np

    from shiplift_cli.stewart import leg_lengths, load_geometry

    geom = load_geometry(None)
    rate = 100.0
    ts = np.arange(int(seconds * rate)) / rate
    eta = np.tile(geom.home, (ts.size, 1))
    eta[:, 2] += 0.01 * np.sin(2 * np.pi * 0.5 * ts)  # heave 10 mm at 0.5 Hz
    q = leg_lengths(geom, eta)
    runs: dict = {}
    for _ in range(repeat):  # in turn, so that the others' load falls on every case alike
        for case in ("no live view", "reading client", "stuck client"):
            runs.setdefault(case, []).append(_play(case, geom, q, ts, eta, rate, seconds))
    rows, worst = [], {}
    for case, rs in runs.items():
        ov = [r[0] for r in rs]
        med, p99, mx = (float(np.median([r[i] for r in rs])) for i in (1, 2, 3))
        worst[case] = mx
        rows.append([case, str(len(ts)), " ".join(map(str, ov)), f"{med:.2f}", f"{p99:.2f}",
                     f"{mx:.2f}", rs[-1][4]])
    print(table(f"stewart play, simulated platform, {seconds:g} s at {rate:g} Hz, {repeat} runs "
                "each (overruns of each run; cycle times: the median over the runs)",
                ["case", "cycles", "overruns", "cycle median [ms]", "p99 [ms]", "worst [ms]",
                 "client got (last run)"], rows))
    for case in ("reading client", "stuck client"):
        d = worst[case] - worst["no live view"]
        print(f"{case}: worst cycle {d:+.2f} ms against no live view [<= 1 ms]: "
              f"{'PASS' if d <= 1 else 'FAIL'}")


def demo(speed: float) -> None:
    port = free_port()
    cl = client(port, "read", 900)
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"])
    t0 = time.perf_counter()
    p = subprocess.run(["shiplift", "run-demo", "--bricks", "1", "--no-record", "--out",
                        f"/tmp/shiplift_live_bench_demo_{os.getpid()}", "--live-view",
                        f"127.0.0.1:{port}", "--live-wait", "60", "--speed", str(speed)],
                       capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    got = cl.communicate(timeout=60)[0].split()[-1]
    line = [ln for ln in p.stderr.splitlines() if ln.startswith("live view:")]
    print(f"run-demo --bricks 1 --live-view --speed {speed:g}: exit {p.returncode}, wall {wall:.0f} s "
          f"(simulation included), client got {got} messages")
    print("  " + (line[-1] if line else p.stderr[-500:]))
    m = re.search(r"(\d+) released more than 10 ms late \(worst (\d+) ms\)", line[-1] if line else "")
    print(f"holds {speed:g}x real time with a client attached [2 cores]: "
          f"{'PASS' if line and not m else 'FAIL (' + m.group(0) + ')' if m else 'FAIL'}")


def main(quick: bool) -> None:
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} "
          f"{os.getloadavg()[2]:.2f} on {os.cpu_count()} cores (a shared machine reads slower)")
    compensate(5.0 if quick else 20.0, 3)
    stewart(3.0 if quick else 10.0, 3)
    demo(4.0 if quick else 1.0)


if __name__ == "__main__":
    main("--quick" in sys.argv)
