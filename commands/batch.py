"""``shiplift batch``: one task over many recordings, resumable, on a process pool or a cluster."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import DEPTH_SCALE, check_outputs, console_for, err_console, positive

app = typer.Typer(help="Run detection and pose estimation over many recordings (MCAP files or "
                  "image folders): one output per input plus manifest.jsonl, resumable, on "
                  "--workers local processes or a --dask cluster.", no_args_is_help=True)

INPUTS = typer.Argument(..., help="MCAP recordings, or folders: searched for .mcap files, and a "
                        "folder holding images is one input.", show_default=False)
OUT = typer.Option(..., "--out", "-o", help="Output folder: one file per input and "
                   "manifest.jsonl.", show_default=False)
WORKERS = typer.Option(1, "--workers", "-j", min=1, help="Local worker processes (1 = in this "
                       "process); with --dask local, the cluster's size.")
THREADS = typer.Option(None, "--threads", min=1, help="Intra-op threads per worker; default "
                       "cores // workers.")
DASK = typer.Option(None, "--dask", help="Run on a dask cluster: its scheduler address "
                    "(tcp://HOST:8786), or 'local' for a LocalCluster here. Needs the "
                    "'cluster' extra.")
TOPIC = typer.Option(None, "--topic", help="Colour image topic or its trailing segments, e.g. "
                     "color/image_raw; default: every colour stream (depth never, found by "
                     "encoding).")
FORCE = typer.Option(False, "--force", help="Redo every input, even finished ones.")
KEEP_GOING = typer.Option(False, "--keep-going", help="Go on past an input that fails and "
                          "run the rest (the exit code is still 2); default: stop at it.")
RETRY = typer.Option(False, "--retry-failed", help="Also redo inputs that failed before "
                     "(unchanged bad inputs are skipped by default).")
REPORT = typer.Option(None, "--report", help="Write a figure (png/pdf/svg) of each input's "
                      "counts over time.")
MODEL = typer.Option(None, "--model", help="Detector model (.onnx, or .safetensors with "
                     "--backend torch); default the shipped one.")
BACKEND = typer.Option(None, "--backend", help="Detector backend: onnx, torch or cv2.")
CONF = typer.Option(None, "--conf", min=0.0, max=1.0, show_default=False,
                    help="Detection confidence threshold; default: the model's operating "
                    "confidence (see 'shiplift detect --help'), 0.25 for the shipped model.")
def _pose_method(value: str) -> str:
    """--method checked when the command line is read, before any input runs."""
    from shiplift_cli.vision.pose import METHODS

    if value not in METHODS:
        raise typer.BadParameter(f"use one of {', '.join(METHODS)}, got {value!r}")
    return value


METHOD = typer.Option("robust", "--method", callback=_pose_method,
                      help="Pose method: robust or paper (Algorithm 2).")
DEPTH_TOPIC = typer.Option(None, "--depth-topic", help="Depth image topic or its trailing "
                           "segments; default: each camera's own (16UC1/mono16/32FC1 in its "
                           "namespace, aligned_depth_to_color first).")
INFO_TOPIC = typer.Option(None, "--info-topic", help="Colour camera_info topic or its trailing "
                          "segments; default: each camera's own.")
SYNC_TOL = typer.Option(None, "--sync-tolerance", help="Largest header-stamp difference of a "
                        "colour and a depth frame that pair [s]; default: half the slower "
                        "stream's period.")
DEPTH_TO_COLOR = typer.Option(None, "--depth-to-color", help="Unaligned depth: the depth "
                              "camera's pose in the colour camera as 'x,y,z,roll,pitch,yaw' in "
                              "m and rad (ZYX); default from /tf_static.")


def _run(task: str, inputs: list[Path], out: Path, options: dict, workers: int,
         threads: int | None, dask: str | None, force: bool, retry_failed: bool,
         report: Path | None, keep_going: bool = False) -> None:
    from shiplift_cli.batch import MANIFEST_NAME, get_task, run_batch

    from ._batch_view import BatchView, summary_table

    spec = get_task(task)
    check_outputs(("--out", out, "dir"), ("--report", report, "figure"))
    options = {k: v for k, v in options.items() if v is not None}
    if isinstance(options.get("depth_scale"), (int, float)):
        positive("--depth-scale", options["depth_scale"])
    before = {p for p in (out, out / MANIFEST_NAME, out / ".manifest.lock") if p.exists()}
    try:
        with BatchView(err_console, spec) as view:
            summary = run_batch(spec, inputs, out, options=options, workers=workers,
                                threads=threads, dask=dask, resume=not force,
                                retry_failed=retry_failed, keep_going=keep_going,
                                on_event=view.on_event)
    except BaseException:
        _undo_setup(out, before)
        raise
    if summary.stopped_at is not None and not any(summary.status_of(r) == "ok"
                                                  for r in summary.rows):
        _undo_setup(out, before, nothing_done=True)  # the error line says it all
    con = console_for()
    con.print(summary_table(summary, spec))
    if report is not None:
        from shiplift_cli.batch._report import report_figure
        from shiplift_cli.io import save_figure

        save_figure(report_figure(summary, spec.counts if spec.counts != "-" else "mean level"),
                    report)
        con.print(f"wrote {report}")
    _exit_status(summary)


def _exit_status(summary) -> None:
    """Exit 2 with one line when an input failed: the one the batch stopped at, or how many."""
    from shiplift_cli.errors import ShipliftError

    bad = [r for r in summary.rows if summary.status_of(r) in ("failed", "error")]
    if summary.stopped_at is not None:
        row = next(r for r in bad if r.input == summary.stopped_at)
        left = summary.not_run
        why = row.reason
        for named in (f"{row.input}: ", f"{Path(row.input).name}: "):  # named once, not twice
            why = why[len(named):] if why.startswith(named) else why
        raise ShipliftError(f"{Path(row.input).name}: {why}; stopped there"
                            + (f", {left} inputs not run" if left else "")
                            + " (--keep-going runs the others)")
    if summary.rows and not any(summary.status_of(r) in ("ok", "skipped") for r in summary.rows):
        raise ShipliftError(f"no input could be processed; reasons in {summary.manifest}")
    if bad:
        raise ShipliftError(f"{len(bad)} of {len(summary.rows)} inputs failed "
                            f"({', '.join(Path(r.input).name for r in bad[:3])}"
                            f"{', ...' if len(bad) > 3 else ''}); reasons in {summary.manifest}")


def _undo_setup(out: Path, before: set, *, nothing_done: bool = False) -> None:
    """A batch that failed before processing any input (bad backend, model, dask address or
    option) leaves no manifest, lock or empty --out folder that it created; nor does one that
    stopped at its first input (``nothing_done``: its manifest would hold only that failure,
    which the error line names, and nothing to resume)."""
    import contextlib

    from shiplift_cli.batch import MANIFEST_NAME, read_manifest

    manifest = out / MANIFEST_NAME
    with contextlib.suppress(OSError):
        if manifest not in before and manifest.exists() and (nothing_done or
                                                             not read_manifest(manifest)):
            manifest.unlink()
        if (out / ".manifest.lock") not in before and not manifest.exists():
            (out / ".manifest.lock").unlink(missing_ok=True)
        if out not in before:
            out.rmdir()  # only when empty


def _rgbd_sync(sync_tolerance: float | None, depth_to_color: str | None) -> dict:
    """The pairing and registration options of the RGB-D tasks, checked, as JSON-ready values."""
    import math

    from ._common import pose6

    if sync_tolerance is not None and not (math.isfinite(sync_tolerance) and sync_tolerance > 0):
        raise typer.BadParameter(f"must be > 0 s, got {sync_tolerance}",
                                 param_hint="--sync-tolerance")
    eta = None if depth_to_color is None else [float(v) for v in
                                               pose6(depth_to_color, "--depth-to-color")]
    return {"sync_tolerance": sync_tolerance, "depth_to_color": eta}


@app.command()
def detect(inputs: list[Path] = INPUTS, out: Path = OUT, workers: int = WORKERS,
           threads: int | None = THREADS, dask: str | None = DASK, topic: str | None = TOPIC,
           model: Path | None = MODEL, backend: str | None = BACKEND, conf: float | None = CONF,
           force: bool = FORCE, keep_going: bool = KEEP_GOING,
           retry_failed: bool = RETRY, report: Path | None = REPORT):
    """Detect bricks in every colour frame of many recordings (JSON lines per input)."""
    _run("detect", inputs, out, {"topic": topic, "model": str(model) if model else None,
                                 "backend": backend, "conf": conf},
         workers, threads, dask, force, retry_failed, report, keep_going)


@app.command("estimate-pose")
def estimate_pose(inputs: list[Path] = INPUTS, out: Path = OUT, workers: int = WORKERS,
                  threads: int | None = THREADS, dask: str | None = DASK,
                  topic: str | None = TOPIC, method: str = METHOD,
                  depth_topic: str | None = DEPTH_TOPIC, info_topic: str | None = INFO_TOPIC,
                  depth_scale: float = DEPTH_SCALE,
                  sync_tolerance: float | None = SYNC_TOL,
                  depth_to_color: str | None = DEPTH_TO_COLOR,
                  detections: Path | None = typer.Option(
                      None, "--detections", help="Output folder of a 'shiplift batch detect' "
                      "run to take the boxes from; default: a Detection2DArray topic in each "
                      "recording."),
                  force: bool = FORCE, keep_going: bool = KEEP_GOING, retry_failed: bool = RETRY,
                  report: Path | None = REPORT):
    """Estimate brick poses from RGB-D recordings and their detections (recorded, or from a
    batch detect run)."""
    if detections is not None and not detections.is_dir():
        raise typer.BadParameter(f"{detections}: not a folder", param_hint="--detections")
    _run("estimate-pose", inputs, out, {"topic": topic, "method": method,
                                        "depth_topic": depth_topic, "info_topic": info_topic,
                                        "depth_scale": depth_scale,
                                        **_rgbd_sync(sync_tolerance, depth_to_color),
                                        "detections_dir": str(detections.resolve())
                                        if detections else None},
         workers, threads, dask, force, retry_failed, report, keep_going)


@app.command()
def pipeline(inputs: list[Path] = INPUTS, out: Path = OUT, workers: int = WORKERS,
             threads: int | None = THREADS, dask: str | None = DASK, topic: str | None = TOPIC,
             model: Path | None = MODEL, backend: str | None = BACKEND, conf: float | None = CONF,
             method: str = METHOD, depth_topic: str | None = DEPTH_TOPIC,
             info_topic: str | None = INFO_TOPIC,
             depth_scale: float = DEPTH_SCALE, sync_tolerance: float | None = SYNC_TOL,
             depth_to_color: str | None = DEPTH_TO_COLOR, force: bool = FORCE,
             keep_going: bool = KEEP_GOING,
             retry_failed: bool = RETRY, report: Path | None = REPORT):
    """Detect bricks and estimate their poses in every RGB-D frame of many recordings."""
    _run("pipeline", inputs, out, {"topic": topic, "model": str(model) if model else None,
                                   "backend": backend, "conf": conf, "method": method,
                                   "depth_topic": depth_topic, "info_topic": info_topic,
                                   "depth_scale": depth_scale,
                                   **_rgbd_sync(sync_tolerance, depth_to_color)},
         workers, threads, dask, force, retry_failed, report, keep_going)


@app.command("frame-stats")
def frame_stats(inputs: list[Path] = INPUTS, out: Path = OUT, workers: int = WORKERS,
                threads: int | None = THREADS, dask: str | None = DASK,
                topic: str | None = TOPIC, force: bool = FORCE, keep_going: bool = KEEP_GOING,
                retry_failed: bool = RETRY,
                report: Path | None = REPORT):
    """Per-frame size and channel statistics of every image stream (a health check, no model)."""
    _run("frame-stats", inputs, out, {"topic": topic}, workers, threads, dask, force,
         retry_failed, report, keep_going)


# the -O keys of the built-in tasks: what their commands above pass
TASK_OPTIONS = {"detect": ("topic", "model", "backend", "conf"),
                "estimate-pose": ("topic", "method", "depth_topic", "depth_scale",
                                  "detections_dir", "sync_tolerance", "depth_to_color"),
                "pipeline": ("topic", "model", "backend", "conf", "method", "depth_topic",
                             "depth_scale", "sync_tolerance", "depth_to_color"),
                "frame-stats": ("topic",)}


def _parse_options(pairs: list[str]) -> dict:
    import json

    opts = {}
    for p in pairs:
        key, sep, val = p.partition("=")
        if not sep or not key.strip():
            raise typer.BadParameter(f"expected KEY=VALUE, got {p!r}", param_hint="--option")
        try:
            opts[key.strip()] = json.loads(val)
        except ValueError:
            opts[key.strip()] = val
    return opts


def _check_values(task: str, opts: dict) -> None:
    """-O values of a built-in task through the parameters of 'batch TASK' itself: the same
    types, ranges and choices as its own options (conf=5 is refused as --conf 5 is)."""
    import json
    import math

    from typer.main import get_command

    from shiplift_cli.errors import InputError

    from ._common import click_core

    cmd = get_command(app).commands[task]
    ctx = click_core.Context(cmd)
    params = {p.name: p for p in cmd.params}
    for key, val in opts.items():
        p = params.get(key)
        if p is None or val is None:
            continue
        try:
            v = p.process_value(ctx, json.dumps(val) if isinstance(val, (list, dict)) else val)
        except Exception as exc:  # click's BadParameter (typer's copy), with its message
            raise InputError(f"-O {key}={val!r}: {getattr(exc, 'message', exc)}") from None
        if isinstance(v, float) and not math.isfinite(v):
            raise InputError(f"-O {key}={val!r}: must be a finite number")


@app.command("run")
def run_task(task: str = typer.Argument(..., help="A task name (detect, estimate-pose, pipeline, "
                                        "frame-stats) or 'package.module:SPEC', a TaskSpec of "
                                        "your own.", show_default=False),
             inputs: list[Path] = INPUTS, out: Path = OUT, workers: int = WORKERS,
             threads: int | None = THREADS, dask: str | None = DASK,
             option: list[str] = typer.Option([], "--option", "-O", help="Task option KEY=VALUE "
                                              "(VALUE as JSON when it parses), repeatable."),
             force: bool = FORCE, keep_going: bool = KEEP_GOING,
           retry_failed: bool = RETRY, report: Path | None = REPORT):
    """Run any registered task, or your own TaskSpec given by import path, over many inputs."""
    from shiplift_cli.batch import TaskSpec, register_task
    from shiplift_cli.batch._tasks import resolve
    from shiplift_cli.errors import InputError

    if ":" in task:
        spec = resolve(task)
        if not isinstance(spec, TaskSpec):
            raise InputError(f"{task} is not a shiplift.batch TaskSpec")
        register_task(spec, replace=True)
        task = spec.name
    opts = _parse_options(option)
    if task in TASK_OPTIONS:  # a built-in task: its options are known (a TaskSpec's are not)
        from shiplift_cli.io import check_keys

        check_keys(opts, TASK_OPTIONS[task], f"batch run {task} -O", error=InputError)
        _check_values(task, opts)
    _run(task, inputs, out, opts, workers, threads, dask, force, retry_failed, report, keep_going)
