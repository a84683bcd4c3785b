"""Mutation testing of the core packages with mutmut: the share of mutants the suite kills.

For each package, a copy of the repository's tracked files in a scratch folder (so runs of
different packages do not share mutmut's ``mutants/`` cache and the work tree stays clean), a
``[tool.mutmut]`` section that mutates only that package and runs only its tests, ``mutmut run``,
then the results counted per status. Not run in CI (``make bench`` skips it: it takes from
minutes (spatial) to hours (all of them) on two cores).

    python benchmarks/mutation.py spatial            # one package
    python benchmarks/mutation.py spatial waves --jobs 2
    python benchmarks/mutation.py --all              # every package below (long)
    python benchmarks/mutation.py spatial --keep /tmp/mut  # keep the scratch copy to inspect
                                                     # survivors: cd /tmp/mut/spatial &&
                                                     # mutmut show <name>

Targets (issue 31): killed >= 85 % on spatial, waves, stewart, arm and io, >= 70 % on the rest.
Killed share = killed / (all mutants - not checked); a timeout counts as killed (mutmut's own
convention: the mutant broke the code), "no tests" as survived (no test runs that code).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: package -> (files to mutate, the tests that hold them, target killed share)
PACKAGES = {
    "spatial": (["shiplift_cli/spatial/*"], ["tests/test_spatial.py"], 0.85),
    "waves": (["shiplift_cli/waves/_s*"], ["tests/test_waves.py"], 0.85),
    "stewart": (["shiplift_cli/stewart/_[a-o]*", "shiplift_cli/stewart/_limits.py"],
                ["tests/test_stewart_fk.py", "tests/test_stewart_geometry.py",
                 "tests/test_stewart_kinematics.py", "tests/test_stewart_limits.py",
                 "tests/test_stewart_fk_robust.py", "tests/test_stewart_fk_cli.py",
                 "tests/test_stewart_cli.py"], 0.85),
    "arm": (["shiplift_cli/arm/*"], ["tests/test_arm_ik.py", "tests/test_arm_kinematics.py",
                                     "tests/test_arm_model.py", "tests/test_arm_trajectory.py",
                                     "tests/test_arm_cli.py", "tests/test_arm_hints_cli.py"],
            0.85),
    # io without live.py (a WebSocket server, held by tests/test_live.py's timing tests)
    "io": (["shiplift_cli/io/_*", "shiplift_cli/io/register.py", "shiplift_cli/io/rgbd.py"],
           ["tests/test_io.py", "tests/test_mcap_chunk.py", "tests/test_mcap_writing.py",
            "tests/test_image_codec.py", "tests/test_streams.py", "tests/test_register.py",
            "tests/test_real_recordings.py", "tests/test_config_pose.py", "tests/test_series.py",
            "tests/test_recording_summary.py", "tests/test_yaml_config.py",
            "tests/test_rgbd_pairing.py"], 0.85),
    "nav-planning": (["shiplift_cli/nav/_planner.py", "shiplift_cli/nav/_costmap.py",
                      "shiplift_cli/nav/_map.py"],
                     ["tests/test_nav_plan.py", "tests/test_nav_map.py"], 0.70),
    "pose": (["shiplift_cli/vision/pose/__init__.py"],
             ["tests/test_pose.py", "tests/test_pose_render.py", "tests/test_pose_not_a_brick.py"],
             0.70),
    "metrics": (["shiplift_cli/vision/detect/metrics.py"], ["tests/test_detector_metrics.py"], 0.70),
}

KILLED = {"killed", "timeout", "segfault", "caught by type check"}
SKIPPED = {"not checked", "skipped"}


def _copy_repo(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def _config(mutate: list[str], tests: list[str], jobs: int) -> str:
    def arr(xs):
        return "[" + ", ".join(f'"{x}"' for x in xs) + "]"

    # the whole package is copied (its modules import each other); only `mutate` is mutated
    return (f"\n[tool.mutmut]\nsource_paths = [\"shiplift_cli\"]\n"
            f"only_mutate = {arr(mutate)}\n"
            f"also_copy = [\"calib\", \"commands\", \"datasets\", \"examples\"]\n"
            f"pytest_add_cli_args_test_selection = {arr(tests)}\n"
            f"pytest_add_cli_args = [\"-x\", \"-q\", \"-p\", \"no:cacheprovider\"]\n")


def _single_threaded() -> dict:
    """The environment for mutmut: one thread per math and image library. mutmut forks each
    mutant's test run from a process that has run the whole suite once, and a forked child of a
    parent whose thread pools had started can hang on them: torch's OpenMP pool at the first
    parallel op (measured: a 512x512 matmul in the child never returns), OpenCV's when
    ``io.swap_rb`` resizes it (py-spy: hung children sat idle in swap_rb, which calls
    cv2.setNumThreads; with OPENCV_FOR_THREADS_NUM=1 those mutants ran to the end). Each hung
    mutant ran into mutmut's timeout and counted as killed. (shiplift's own process pools spawn.)"""
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               OPENCV_FOR_THREADS_NUM="1")
    return env


def run_package(name: str, scratch: Path, jobs: int) -> dict:
    mutate, tests, target = PACKAGES[name]
    work = scratch / name
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    _copy_repo(work)
    with open(work / "pyproject.toml", "a") as f:
        f.write(_config(mutate, tests, jobs))
    mutmut = [sys.executable, "-m", "mutmut"]
    t0 = time.perf_counter()
    run = subprocess.run([*mutmut, "run", "--max-children", str(jobs)], cwd=work,
                         capture_output=True, text=True, env=_single_threaded())
    wall = time.perf_counter() - t0
    res = subprocess.run([*mutmut, "results", "--all", "true"], cwd=work, capture_output=True,
                         text=True)
    counts: dict[str, int] = {}
    survivors = []
    for line in res.stdout.splitlines():
        if ": " not in line:
            continue
        mutant, status = line.strip().rsplit(": ", 1)
        counts[status] = counts.get(status, 0) + 1
        if status not in KILLED | SKIPPED:
            survivors.append(mutant)
    if not counts:
        sys.exit(f"{name}: mutmut gave no results (exit {run.returncode}):\n"
                 f"{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
    checked = sum(n for s, n in counts.items() if s not in SKIPPED)
    killed = sum(n for s, n in counts.items() if s in KILLED)
    return {"package": name, "mutants": sum(counts.values()), "checked": checked,
            "killed": killed, "share": killed / checked if checked else float("nan"),
            "target": target, "wall_s": wall, "counts": counts, "survivors": survivors}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("packages", nargs="*", metavar="PACKAGE",
                    help=f"some of: {', '.join(PACKAGES)}")
    ap.add_argument("--all", action="store_true", help="every package (hours on two cores)")
    ap.add_argument("--jobs", type=int, default=1, help="mutants tested at once")
    ap.add_argument("--keep", type=Path, help="keep the scratch copies here")
    args = ap.parse_args(argv)
    names = list(PACKAGES) if args.all else args.packages
    if not names:   # `make bench` runs every script bare: this one is too long for it
        print(f"mutation testing is not run by make bench; name some of {', '.join(PACKAGES)}"
              ", or give --all")
        return 0
    if set(names) - set(PACKAGES):
        ap.error(f"name some of {', '.join(PACKAGES)}, or give --all")
    sys.path.insert(0, str(Path(__file__).parent))
    from _util import load_line, table, verdict

    scratch = args.keep or Path(tempfile.mkdtemp(prefix="shiplift-mutmut-"))
    rows = []
    try:
        for name in names:
            r = run_package(name, scratch, args.jobs)
            rows.append([name, r["mutants"], r["checked"], r["killed"],
                         f"{100 * r['share']:.1f}", f">= {100 * r['target']:.0f}",
                         verdict(r["share"] >= r["target"]), f"{r['wall_s']:.0f}",
                         ", ".join(f"{k} {v}" for k, v in sorted(r["counts"].items()))])
            for s in r["survivors"]:
                print(f"{name}: survived: {s}")
    finally:
        if args.keep is None:
            shutil.rmtree(scratch, ignore_errors=True)
    print(table("mutmut: killed share per package (killed + timeouts over the mutants checked)",
                ["package", "mutants", "checked", "killed", "killed %", "target", "",
                 "wall s", "by status"], rows))
    not_run = [p for p in PACKAGES if p not in names]
    if not_run:
        print(f"not run here: {', '.join(not_run)}")
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
