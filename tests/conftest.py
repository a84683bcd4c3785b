"""Shared test helpers: run the CLI as a user would, in-process or as a subprocess."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class CliResult:
    code: int
    stdout: bytes
    stderr: str

    @property
    def out(self) -> str:
        return self.stdout.decode("utf-8", errors="replace")


class _Std(io.TextIOWrapper):
    pass


def run_cli(*args, stdin: bytes = b"") -> CliResult:
    """Run ``shiplift ARGS`` in-process through the same entry point as the console script."""
    from shiplift_cli.commands import _common
    from shiplift_cli.commands import main as main_mod

    out_b, err_b = io.BytesIO(), io.StringIO()
    out = io.TextIOWrapper(out_b, encoding="utf-8", write_through=True)
    inp = io.TextIOWrapper(io.BufferedReader(io.BytesIO(stdin)), encoding="utf-8")
    old = sys.stdout, sys.stderr, sys.stdin, _common.err_console
    sys.stdout, sys.stderr, sys.stdin = out, err_b, inp
    _common.err_console = _common._Console(file=err_b, width=200, highlight=False)
    try:
        code = main_mod.main([str(a) for a in args])
    finally:
        sys.stdout, sys.stderr, sys.stdin, _common.err_console = old
    return CliResult(code, out_b.getvalue(), err_b.getvalue())


def run_shell(cmd: str, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    """Run a shell pipeline with the venv's ``shiplift`` first on PATH."""
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    return subprocess.run(cmd, shell=True, cwd=cwd, env=env, capture_output=True, timeout=timeout)


@pytest.fixture
def cli():
    return run_cli


def boxes_msg(boxes, stamp: dict | None = None, t: float | None = None,
              frame_id: str = "camera_color_optical_frame") -> dict:
    """A ``vision_msgs/Detection2DArray`` dict of pixel boxes (x0, y0, x1, y1), no class
    hypotheses: the recorded detections the pose tests feed ``estimate-pose``."""
    from shiplift_cli.io import header

    hdr = header(t, frame_id) if stamp is None else {"stamp": stamp, "frame_id": frame_id}
    return {"header": hdr, "detections": [{
        "header": hdr, "results": [], "id": str(i),
        "bbox": {"center": {"position": {"x": (b[0] + b[2]) / 2, "y": (b[1] + b[3]) / 2},
                            "theta": 0.0},
                 "size_x": b[2] - b[0], "size_y": b[3] - b[1]}} for i, b in enumerate(boxes)]}
