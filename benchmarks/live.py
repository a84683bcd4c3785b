"""``--live-view`` streaming, measured against the same runs without it (issue 30 targets in
brackets). A Foxglove client runs in its own process (tests/_foxglove_client.py), on 127.0.0.1.

* compensate at 100 Hz: the live view's own CPU, measured where it is spent: its tee on the
  command's thread (each call timed on that thread's CPU clock), its thread that hands batches
  to the server, and foxglove-sdk's server threads (from /proc), against the command's CPU
  without a live view (simulate + write the MCAP) [streaming adds <= 5 % CPU, read as top
  reads it: percentage points of one core; the share of the command's CPU is printed
  beside it: this command is cheap]. Also the whole
  process's CPU of the three runs (unpaced, paced sending nothing, paced streaming to a reading
  client), medians of 3 runs each with their spread: on 2 shared cores the spread of the same
  run is larger than what streaming adds, which is why the figure is measured per part; how
  late the replay released messages.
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


def _thread_cpu() -> dict[int, tuple[str, float]]:
    """CPU time [s] of each thread of this process (Linux /proc): id -> (name, user + system)."""
    tick, out = os.sysconf("SC_CLK_TCK"), {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
        except FileNotFoundError:  # the thread ended while we read
            continue
        out[int(tid)] = (name, (int(fields[11]) + int(fields[12])) / tick)
    return out


def _streaming_cpu(before: dict, after: dict, live) -> dict:
    """What the live view itself spent: its tee on the caller's thread (timed per call), its
    thread (batches handed to the server) and foxglove-sdk's server threads (tokio)."""
    server = sum(v - before.get(tid, (n, 0.0))[1] for tid, (n, v) in after.items()
                 if n.startswith("tokio"))
    return {"tee": live.tee_ns * 1e-9, "view thread": live.thread_s, "server": server}


def _timed_view(port: int):
    """A LiveView whose tee calls are timed on the calling thread's CPU clock."""
    from shiplift_cli.io.live import LiveView

    class Timed(LiveView):
        tee_ns, thread_s = 0, 0.0

        def __call__(self, *msg):
            c0 = time.thread_time_ns()
            super().__call__(*msg)
            self.tee_ns += time.thread_time_ns() - c0

        def _flush_loop(self, every):
            super()._flush_loop(every)
            self.thread_s = time.thread_time()  # the thread's whole CPU, as it ends

    return Timed("127.0.0.1", port)


def compensate(seconds: float, repeat: int) -> None:
    import numpy as np
    from shiplift_cli.commands.compensate import _waves, write_run

    from shiplift_cli.control.compensation import load_rig, simulate

    rig = load_rig()
    traj = _waves(None, 4.0, 8.0, 25.0, 1e-2, 0, seconds + 20.0)
    simulate(rig, traj, "full", "hold", 1.0, 0)  # warm-up
    out = Path("/tmp") / f"shiplift_live_bench_{os.getpid()}.mcap"
    c0 = time.process_time()
    run = simulate(rig, traj, "full", "hold", seconds, 0)
    t_sim = time.process_time() - c0
    sim_s = float(run.t[-1] - run.t[0])
    cpu, late, parts = {}, {}, []
    for _ in range(repeat):  # in turn, so that others' load falls on every case alike
        for case in ("file", "paced", "live"):
            port = free_port()
            live = _timed_view(port) if case == "live" else _Pacer() \
                if case == "paced" else None
            cl = client(port, "read", 60) if case == "live" else None
            before = _thread_cpu()
            c0, w0 = time.process_time(), time.perf_counter()
            write_run(out, run, rig, live=live, speed=1.0, wait=20.0 if cl else 0.0)
            cpu.setdefault(case, []).append((time.process_time() - c0, time.perf_counter() - w0))
            if live is not None:
                late[case] = (live.late, live.worst_late_s, live.messages)
            if case == "live":
                live.drain()  # its thread has handed the server everything
                time.sleep(0.3)  # and the server has sent it
                parts.append(_streaming_cpu(before, _thread_cpu(), live))
                live.close()
                got = int(cl.communicate(timeout=30)[0].split()[-1])
    out.unlink(missing_ok=True)
    med = {case: (float(np.median([c[0] for c in cs])), float(np.median([c[1] for c in cs])))
           for case, cs in cpu.items()}
    anchor = t_sim + med["file"][0]
    rows = []
    for case, name in (("file", "anchor: simulate + write MCAP"),
                       ("paced", "+ paced at 1x, nothing sent"),
                       ("live", "+ paced at 1x, streamed to a client")):
        c = t_sim + med[case][0]
        spread = max(x[0] for x in cpu[case]) - min(x[0] for x in cpu[case])
        n_late, worst, _ = late.get(case, (0, 0.0, 0))
        rows.append([name, f"{c:.2f}", f"{spread:.2f}", f"{100 * c / sim_s:.1f}",
                     f"{c / anchor:.2f}", f"{med[case][1]:.1f}",
                     "-" if case == "file" else f"{n_late}",
                     "-" if case == "file" else f"{worst * 1e3:.0f}"])
    print(table(f"compensate, {sim_s:.1f} s hold at 100 Hz ({run.t.size} cycles, "
                f"{late['live'][2]} messages; the client got {got}); medians of {repeat} runs",
                ["case", "CPU [s]", "spread [s]", "% of one core", "x anchor", "wall [s]",
                 "late > 10 ms", "worst late [ms]"], rows))
    part = {k: float(np.median([p[k] for p in parts])) for k in parts[0]}
    total = sum(part.values())
    n = late["live"][2]
    print(table("the live view's own CPU (median of the runs): the tee on the caller's thread, "
                "timed per call; its thread and the server's from /proc",
                ["part", "CPU [s]", "us per message", "% of the anchor's CPU", "% of one core"],
                [[k, f"{v:.3f}", f"{1e6 * v / n:.1f}", f"{100 * v / anchor:.1f}",
                  f"{100 * v / sim_s:.2f}"] for k, v in [*part.items(), ("total", total)]]))
    # the target "adds <= 5 % CPU" is read as top reads it: percentage points of one core
    print(f"streaming costs {total:.3f} s CPU over {sim_s:.1f} s: {100 * total / sim_s:.2f} % of one "
          f"core [adds <= 5 % CPU]: {'PASS' if 100 * total / sim_s <= 5 else 'FAIL'}; as a share "
          f"of the command's own CPU it is {100 * total / anchor:.1f} %")
    for ref, name in (("file", "the unpaced run"), ("paced", "the paced run sending nothing")):
        add = med["live"][0] - med[ref][0]
        print(f"the whole process's CPU, streamed minus {name}: {add:+.3f} s "
              f"({100 * add / (t_sim + med[ref][0]):+.1f} % of the command's CPU; the runs "
              f"spread by {max(x[0] for x in cpu[ref]) - min(x[0] for x in cpu[ref]):.2f} s)")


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
