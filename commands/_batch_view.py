"""Rendering of ``shiplift batch``: a live progress display from the engine's events and the
final summary table (the library reports, this module prints)."""

from __future__ import annotations

from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table
from rich.text import Text

from ._common import settings

MAX_ROWS = 40


def _mean_rate(task) -> float | None:
    """Items per second since the bar started (rich's windowed speed jumps when a worker
    reports a burst of frames at once)."""
    if not task.elapsed or not task.completed:
        return None
    return task.completed / task.elapsed


class _Rate(ProgressColumn):
    """Items per second of a task ("12.3 frames/s")."""

    def render(self, task) -> Text:
        unit = task.fields.get("unit", "")
        rate = _mean_rate(task)
        return Text(f"{rate:,.1f} {unit}/s" if rate else f"- {unit}/s", style="cyan")


class _Eta(ProgressColumn):
    """Time left at the mean rate so far."""

    def render(self, task) -> Text:
        rate = _mean_rate(task)
        if task.total is None or not rate or task.completed >= task.total:
            return Text("eta -:--", style="dim")
        left = int((task.total - task.completed) / rate)
        return Text(f"eta {left // 3600}:{left // 60 % 60:02d}:{left % 60:02d}", style="dim")


class _Count(ProgressColumn):
    def render(self, task) -> Text:
        total = f"/{task.total:,.0f}" if task.total is not None else ""
        return Text(f"{task.completed:,.0f}{total} {task.fields.get('unit', '')}")


class BatchView:
    """Context manager whose ``on_event`` drives a files bar and a frames bar on ``console``
    (hidden when it is not a terminal); failures are printed as they happen, like every
    progress line only on a terminal or with ``shiplift --verbose`` (a script sees the one
    error line; the summary table on stdout lists every input's reason)."""

    def __init__(self, console: Console, spec):
        self.console, self.spec = console, spec
        self.progress = Progress(TextColumn("{task.description:>7}"), BarColumn(), _Count(),
                                 _Rate(), TimeElapsedColumn(), _Eta(),
                                 console=console, transient=True,
                                 disable=not console.is_terminal)
        self._files = self._frames = None

    def __enter__(self):
        self.progress.__enter__()
        return self

    def __exit__(self, *exc):
        return self.progress.__exit__(*exc)

    def on_event(self, ev) -> None:
        p = self.progress
        if ev.kind == "plan":
            if ev.skipped and (self.console.is_terminal or settings["verbose"]):
                p.console.print(f"{ev.skipped} input(s) already done: skipped (--force redoes "
                                "them)")
            self._files = p.add_task("files", total=ev.files, unit="files")
            self._frames = p.add_task("frames", total=ev.expected_frames, unit="frames")
        elif ev.kind == "frames" and self._frames is not None:
            p.advance(self._frames, ev.frames)
        elif ev.kind == "done" and self._files is not None:
            p.advance(self._files, 1)
            row = ev.row
            if row.status != "ok" and (self.console.is_terminal or settings["verbose"]):
                p.console.print(f"[yellow]{row.status}:[/yellow] {ev.item.label}: {row.reason}",
                                markup=True, highlight=False, soft_wrap=True)


def summary_table(summary, spec) -> Table:
    """Per-input rows (failures first when there are many) and a totals caption."""
    counts = spec.counts if spec.counts != "-" else None
    tab = Table(title=f"shiplift batch {summary.task}: {summary.out_dir}", title_justify="left")
    tab.add_column("input")
    tab.add_column("status")
    tab.add_column("frames", justify="right")
    if counts:
        tab.add_column(counts, justify="right")
    tab.add_column("failures", justify="right")
    tab.add_column("s", justify="right")
    tab.add_column("output / reason", overflow="fold")
    rows = list(summary.rows)
    if len(rows) > MAX_ROWS:
        bad = [r for r in rows if summary.status_of(r) in ("failed", "error")]
        rows = (bad + [r for r in rows if r not in bad])[:MAX_ROWS]
    style = {"ok": "green", "skipped": "dim", "failed": "yellow", "error": "red"}
    for r in rows:
        st = summary.status_of(r)
        cells = [r.input.rsplit("/", 1)[-1], f"[{style[st]}]{st}[/]", f"{r.frames:,}"]
        if counts:
            cells.append(f"{r.detections:,}")
        cells += [f"{r.failures:,}", f"{r.seconds:.2f}", r.output if r.status == "ok" else r.reason]
        tab.add_row(*cells)
    n = len(summary.rows)
    more = f" ({n - len(rows)} more in the manifest)" if n > len(rows) else ""
    where = {"serial": "in this process", "processes": f"{summary.workers} worker processes",
             "dask": f"dask, {summary.workers} workers"}[summary.engine]
    thr = f" x {summary.threads} threads" if summary.threads else ""
    if not summary.ran:
        where, thr = "nothing left to run", ""
    tab.caption = (f"{n} inputs{more}: {summary.count('ok')} ok, {summary.count('skipped')} "
                   f"skipped, {summary.count('failed')} failed, {summary.count('error')} errors; "
                   f"{summary.frames_run:,} frames in {summary.seconds:.1f} s "
                   f"({summary.fps:,.1f} frames/s), {where}{thr}; manifest {summary.manifest}")
    tab.caption_justify = "left"
    return tab
