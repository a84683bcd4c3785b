"""Shared CLI plumbing: consoles, error mapping, warnings, progress bars.

Commands stay thin: parse options, call one library function, format its result. Library
exceptions become one line on stderr here (``main.run``), never in the commands themselves.
"""

from __future__ import annotations

import io
import math
import sys
from contextlib import contextmanager

import typer
from rich.console import Console

try:  # typer >= 0.29 carries its own copy of click; the click package has its context
    from typer._click import core as click_core
    from typer._click import globals as click_globals
except ImportError:  # pragma: no cover - older typer on the click package
    from click import core as click_core
    from click import globals as click_globals

class _Console(Console):
    """rich's Console, but a pipe closed early (``| head``) ends the run as the end of a
    pipeline: BrokenPipeError, which ``main`` turns into exit 0, not rich's silent exit 1; and
    no emoji codes, so a path or value such as ``:smile:.npz`` is printed as it is."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("emoji", False)
        super().__init__(*args, **kwargs)

    def on_broken_pipe(self) -> None:
        self.quiet = True
        raise BrokenPipeError


err_console = _Console(stderr=True, highlight=False)
settings = {"verbose": False, "stdout_by": None}  # the root's --verbose; what writes to stdout


def say(text: str) -> None:
    """A progress line: on stderr when it is a terminal or with --verbose, else nowhere, so a
    failing run gives a script exactly one stderr line (the error) and stdout stays data."""
    if settings["verbose"] or err_console.is_terminal:
        err_console.print(text, highlight=False, soft_wrap=True, markup=False)


_held: list[Console] = []  # reports of commands whose data goes to stdout


def console_for(output: str | None = None) -> Console:
    """Where human-readable text goes: stdout, or stderr when stdout carries data (``-o -``).

    On stderr the report is held until the command has succeeded (:func:`release_reports`), so
    that a run whose data cannot be written (``-o - > /dev/full``) gives a script exactly one
    stderr line, the error."""
    if (output is not None and str(output) == "-") or settings.get("stdout_by"):
        c = _Console(file=io.StringIO(), highlight=False, width=err_console.width,
                    force_terminal=err_console.is_terminal, color_system=err_console.color_system)
        _held.append(c)
        return c
    return _Console(highlight=False)


def release_reports(ok: bool) -> None:
    """Write the held reports to stderr when the command succeeded; drop them when it failed."""
    for c in _held:
        if ok:
            sys.stderr.write(c.file.getvalue())
    _held.clear()
    sys.stderr.flush()


def only_with(condition: bool, when: str, *names: str) -> None:
    """Refuse options the user gave (on the command line) that apply only ``when`` (e.g. "with
    --live"), when ``condition`` does not hold: a silently ignored option is a wrong result the
    user does not see. ``names`` are the parameters' Python names."""
    ParameterSource = click_core.ParameterSource
    ctx = click_globals.get_current_context(silent=True)
    if ctx is None or condition:
        return
    given = [p.opts[0] for p in ctx.command.params if p.name in names and
             ctx.get_parameter_source(p.name) in (ParameterSource.COMMANDLINE,
                                                   ParameterSource.ENVIRONMENT)]
    if given:
        from shiplift_cli.errors import InputError

        raise InputError(f"{' and '.join(given)} {'apply' if len(given) > 1 else 'applies'} only "
                         f"{when}; drop {'them' if len(given) > 1 else 'it'}")


DEPTH_SCALE = typer.Option(0.001, "--depth-scale", max=1.0,
                           help="Metres per unit of integer depth (RealSense 16UC1: 0.001; "
                           "> 0, at most 1); 32FC1 depth is in metres already.")


LIVE_NAMES = ("frames", "duration", "width", "height", "fps", "serial")


def positive(name: str, value: float | None, *, allow_zero: bool = False) -> float | None:
    """Check a numeric option: finite and > 0 (or >= 0), else a BadParameter naming it."""
    if value is None:
        return None
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        need = ">= 0" if allow_zero else "> 0"
        raise typer.BadParameter(f"must be a finite number {need}, got {value}", param_hint=name)
    return value


def finite(name: str, value: float | None) -> float | None:
    if value is not None and not math.isfinite(value):
        raise typer.BadParameter(f"must be a finite number, got {value}", param_hint=name)
    return value


@contextmanager
def progress(description: str, total: float | None, *, console: Console | None = None):
    """A rich progress bar on stderr (hidden when stderr is not a terminal). Yields an advance fn."""
    from rich.progress import (
        BarColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    con = console or err_console
    bar = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                   TimeElapsedColumn(), TimeRemainingColumn(), console=con, transient=True,
                   disable=not con.is_terminal)
    with bar:
        task = bar.add_task(description, total=total)
        yield lambda n=1: bar.advance(task, n)


def stdout_is_data(output) -> bool:
    return output is not None and str(output) == "-"


def flush_stdout():
    try:
        sys.stdout.flush()
    except BrokenPipeError:  # pragma: no cover
        pass


# ---- a live camera (``detect --live``, ``estimate-pose --live``): the options and their opening
LIVE = typer.Option(False, "--live", help="Read a connected RealSense camera instead of files "
                    "(extra hw); stops after --frames or --duration, or on Ctrl-C.")
LIVE_FRAMES = typer.Option(None, "--frames", min=1, help="--live: stop after this many frames.")
LIVE_DURATION = typer.Option(10.0, "--duration", help="--live: stop after this long [s].")
LIVE_WIDTH = typer.Option(640, "--width", min=1, help="--live: colour width [px] (640x480: the "
                          "shipped camera model and the detector's training size).")
LIVE_HEIGHT = typer.Option(480, "--height", min=1, help="--live: colour height [px].")
LIVE_FPS = typer.Option(30, "--fps", min=1, help="--live: frame rate [Hz].")
SERIAL_HELP = ("Serial number of the camera to use; 'sim' (or sim:SEED) streams its simulated "
               "twin (rendered bricks, the L515's intrinsics and depth units), no camera needed.")
LIVE_SERIAL = typer.Option(None, "--serial", help="--live: " + SERIAL_HELP[0].lower()
                           + SERIAL_HELP[1:])


def open_live_camera(stack, width: int, height: int, fps: int, serial: str | None,
                     frames: int | None, duration: float):
    """Start the RealSense camera (or its twin, serial ``sim``) in ``stack``; returns (source,
    its frame iterator)."""
    from shiplift_cli.hw.realsense.sim import camera_source

    positive("--duration", duration)
    cam = stack.enter_context(camera_source(width, height, fps, serial))
    return cam, stop_on_ctrl_c(cam.frames(frames, duration))


def stop_on_ctrl_c(items):
    """Yield ``items`` until Ctrl-C: the item in hand is finished first and the stream then ends
    normally, so what a live run wrote is kept (SIGINT is restored afterwards)."""
    import signal

    stop: list = []
    try:
        old = signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    except ValueError:  # not the main thread: leave Ctrl-C as it is
        yield from items
        return
    try:
        for item in items:
            if stop:
                return
            yield item
            if stop:
                return
    finally:
        signal.signal(signal.SIGINT, old)


# ---- --live-view: stream to the Foxglove app while the command runs (shiplift_cli/io/live.py)
LIVE_VIEW = typer.Option(None, "--live-view", metavar="[HOST:]PORT",
                         help="Stream every message of the recording, as it happens, to the "
                         "Foxglove app over a WebSocket server on this address (Foxglove's "
                         "default: 127.0.0.1:8765; extra live); works without -o too.")
LIVE_WAIT = typer.Option(0.0, "--live-wait", min=0.0, help="With --live-view: wait up to this "
                         "long [s] for a Foxglove client to subscribe before starting, so it "
                         "sees the run from its first message.")
LIVE_SPEED = typer.Option(1.0, "--speed", help="With --live-view: replay the simulated run at "
                          "this many times real time (without --live-view it runs as fast as "
                          "it can).")


def open_live_view(address: str | None, *, speed: float = 1.0, tab: str | None = None):
    """Start the live view on ``address`` (None: no live view, returns None) and print how to
    connect (``tab``: the layout's tab for this command); it stops when the command ends.
    Errors (port in use, extra missing) exit 2 here, before the command has done any work."""
    if address is None:
        if speed != 1.0:
            raise typer.BadParameter("only with --live-view", param_hint="--speed")
        return None
    positive("--speed", speed)
    import atexit

    from shiplift_cli.io.live import LiveView, parse_address

    view = LiveView(*parse_address(address))
    ctx = _click_context()
    def close():
        err_console.print(view.summary(), highlight=False, soft_wrap=True, markup=False)
        view.close()

    if ctx is not None:
        ctx.call_on_close(close)
    else:  # pragma: no cover - library use outside the CLI
        atexit.register(close)
    err_console.print(view.connection_line(tab), highlight=False, soft_wrap=True, markup=False)
    return view


def live_writer(live):
    """An MCAP writer that only streams to ``live`` (for loops that record after the run):
    same encoder as the recording; closed when the command ends."""
    from shiplift_cli.io import open_mcap_writer

    ctx = _click_context()
    w = ctx.with_resource(open_mcap_writer(None, live=live))
    ctx.call_on_close(live.drain)  # closes run last first: the deferred work ends before w
    return w


def live_camera_writer(view, wait: float, extra=()):
    """The live-only writer of a ``--live`` command's ``--live-view`` (None without a view),
    after waiting up to ``wait`` s for a client to subscribe to the camera's colour topics and
    the ``extra`` (topic, type) pairs the command adds."""
    if view is None:
        return None
    from shiplift_cli.hw.realsense.ros import RosTopics

    t = RosTopics()
    if wait > 0:
        view.advertise_all([("/tf_static", "tf2_msgs/TFMessage"),
                            (t.color_image, "sensor_msgs/Image"),
                            (t.color_info, "sensor_msgs/CameraInfo"), *extra])
        view.wait_for_client(wait)
    return live_writer(view)


def _click_context():
    """The running command's click context (typer >= 0.22 has its own copy of click)."""
    return click_globals.get_current_context(silent=True)


def pose6(text: str, option: str):
    """x,y,z,roll,pitch,yaw [m, rad] from an option (commas or spaces), shape (6,); a
    BadParameter naming ``option`` unless it is six finite numbers."""
    import numpy as np

    try:
        v = np.array([float(x) for x in text.replace(",", " ").split()])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (6,) or not np.all(np.isfinite(v)):
        raise typer.BadParameter(f"give six numbers x,y,z,roll,pitch,yaw [m, rad], got "
                                 f"{text!r}", param_hint=option)
    return v


def _claim_stdout(option: str, path) -> None:
    """One output per run may be stdout (``-``); the reports then go to stderr
    (:func:`console_for`), so that stdout carries only that output."""
    if str(path) != "-":
        return
    from shiplift_cli.errors import InputError

    if settings.get("stdout_by"):
        raise InputError(f"{option} -: {settings['stdout_by']} already writes to stdout; give "
                         "one of them a file name")
    settings["stdout_by"] = f"{option} -"


def _not_an_input(option: str, path) -> None:
    """Refuse an output that is the same file as another argument of the command (an input,
    or a second output): writing it would replace what the run reads, or one output the
    other."""
    import os

    ctx = click_globals.get_current_context(silent=True)
    if ctx is None or str(path) == "-" or not os.path.isfile(path):
        return
    same = []
    for prm in ctx.command.params:
        values = ctx.params.get(prm.name)
        for v in values if isinstance(values, (list, tuple)) else [values]:
            if isinstance(v, (str, os.PathLike)) and str(v) != "-" and os.path.isfile(v) \
                    and os.path.samefile(v, path):
                same.append(prm)
    if len(same) > 1:  # the output's own parameter, and another one
        from shiplift_cli.errors import InputError

        other = next((q for q in same if option not in getattr(q, "opts", ())), same[-1])
        name = other.opts[0] if getattr(other, "param_type_name", "") == "option" \
            else other.name.upper()
        raise InputError(f"{option} {path}: is also {name}, which this run reads or writes; "
                         "give the output another file name")


def check_outputs(*specs) -> None:
    """Check every output of a command before it does any work (see ``io.check_output``).

    Each spec is ``(option, path, kind)`` with kind ``"figure"`` (matplotlib's suffixes),
    ``"image"`` (png/jpg), ``"binary"`` (no terminal for ``-``), ``"dir"`` (an output folder),
    a tuple of suffixes, or ``None`` (any file)."""
    from shiplift_cli.io import IMAGE_OUTPUT_SUFFIXES, check_output, check_output_dir

    for option, path, kind in specs:
        if path is None:
            continue
        _claim_stdout(option, path)
        if kind != "dir":
            _not_an_input(option, path)
        if kind == "dir":
            check_output_dir(path, option)
        elif kind == "figure":
            check_output(path, option, figure=True)
        elif kind == "image":
            check_output(path, option, suffixes=IMAGE_OUTPUT_SUFFIXES)
        elif kind == "binary":
            check_output(path, option, binary=True)
        else:
            check_output(path, option, suffixes=kind)


def check_series_output(option: str, path, fmt: str | None = None) -> str:
    """The format of a series output (npz, mcap or csv, see ``io.output_format``), checked with
    its path before any work; binary formats are refused on a terminal."""
    from shiplift_cli.io import output_format

    out_fmt = output_format(path, fmt)
    check_outputs((option, path, "binary" if out_fmt in ("npz", "mcap") else None))
    return out_fmt


def check_samples(n: int, duration: float, rate: float, at_least: int) -> None:
    """Refuse a series of ``n`` samples too short to mean anything (``--duration 1 --rate
    1e-9`` is one sample), naming both options."""
    if n < at_least:
        raise typer.BadParameter(f"--duration {duration:g} s at --rate {rate:g} Hz gives {n} "
                                 f"sample{'s' if n != 1 else ''}; ask for at least {at_least} "
                                 "(a higher --rate or a longer --duration)", param_hint="--rate")


MEMORY_CAP = 2 * 1024**3  # [bytes] the most one array of a command's result may take


def check_size(what: str, amount: float, cap: float, unit: str, fix: str) -> None:
    """Refuse a request whose estimated size (samples x values x bytes, rows, cycles...) is
    above ``cap`` before anything is allocated, naming the figure and the fix."""
    if not math.isfinite(amount) or amount > cap:
        raise typer.BadParameter(f"{what} comes to {amount:.3g} {unit}, above the cap of "
                                 f"{cap:.3g} {unit}; {fix}")



DXL_BAUDS = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)


def dxl_baud(value: int | None) -> int | None:
    """``--baud``: one of the Dynamixel X-series bus rates [bit/s] (their Baud_Rate table)."""
    if value is not None and value not in DXL_BAUDS:
        raise typer.BadParameter(f"{value} is not a Dynamixel bus rate; use one of "
                                 f"{', '.join(map(str, DXL_BAUDS))} bit/s")
    return value
