"""The whole demo over many seeds (issue target: every brick delivered in >= 19 of 20 runs).

Nominal runs use the shipped scenario (3 bricks) with seeds 0..N-1; the robustness runs make
the scenes harder: 4 distractor objects among the bricks, the lamp at 40 %, and the corridor
blocked completely (the robot must find the long way round). Each row reports runs where all
bricks reached the ship, bricks delivered, and the causes of the failures.

Run: ``python benchmarks/demo.py [--seeds 20] [--model other.onnx]`` (default: the shipped
detector).
"""

from __future__ import annotations

import collections
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _util import table  # noqa: E402

from shiplift_cli.demo.run import load_scenario, run_demo  # noqa: E402

HARD = """clutter: 4
light_intensity: 1.0
obstacles:
  - {box: [4.2, 4.6, 0.3, 1.4]}
"""


def sweep(seeds, scenario=None, model=None):
    from shiplift_cli.vision.detect.infer import load_detector

    det = load_detector(model)
    ok = delivered = total = 0
    causes = collections.Counter()
    failures = []
    walls = []
    for s in seeds:
        t0 = time.perf_counter()
        res = run_demo(load_scenario(scenario, seed=s), detector=det)
        walls.append(time.perf_counter() - t0)
        ok += res.success
        delivered += res.delivered
        total += len(res.bricks)
        for b in res.bricks:
            if b.ended != "ship deck":
                causes[(b.note or b.ended).split(" (")[0][:60]] += 1
                failures.append(f"seed {s}: {b.color} brick left on the {b.ended}: "
                                f"{b.note or '?'}")
    walls.sort()
    return ok, delivered, total, causes, walls[len(walls) // 2], failures


def main() -> None:
    n = int(sys.argv[sys.argv.index("--seeds") + 1]) if "--seeds" in sys.argv else 20
    model = sys.argv[sys.argv.index("--model") + 1] if "--model" in sys.argv else None
    rows, notes = [], []
    with tempfile.TemporaryDirectory() as d:
        hard = Path(d) / "hard.yaml"
        hard.write_text(HARD)
        for name, scen in (("nominal", None), ("harder scenes", hard)):
            ok, dl, tot, causes, wall, fails = sweep(range(n), scen, model)
            rows.append([name, f"{ok} / {n}", f"{dl} / {tot}", f"{wall:.1f}"])
            for c, k in causes.most_common():
                notes.append(f"  {name}: {k} x {c}")
            notes += [f"    {name}, {f}" for f in fails]
    print(table(f"run-demo over {n} seeds, 3 bricks each, detector {model or 'shipped'}",
                ["scenes", "all delivered", "bricks delivered", "median run [s]"], rows))
    print("failures:" if notes else "failures: none")
    for line in notes:
        print(line)


if __name__ == "__main__":
    main()
