"""The ``shiplift`` command: groups of subcommands, one module each, and the error boundary.

``main`` maps library errors to one line on stderr and exit code 2 (1 for internal failures),
shows ShipliftWarnings in yellow, and prints tracebacks only with ``--debug``. Heavy libraries
(torch, open3d, cv2) are imported inside the commands, so ``shiplift --help`` stays fast.
"""

from __future__ import annotations

import errno
import re
import sys
import warnings

import typer

try:  # typer >= 0.20 vendors click as typer._click
    from typer._click.exceptions import ClickException
except ImportError:  # pragma: no cover
    from click import ClickException

from shiplift_cli import __version__

from . import _common, arm, arm_hw, batch, compensate, dataset, demo, nav, pose, record, stewart, vision, wave

app = typer.Typer(
    name="shiplift",
    help="Autonomous load handling between ship and shore: waves, Stewart platform, arms, "
    "vision and the whole demo. Every stage reads and writes files (MCAP, NumPy, CSV); "
    "'-' means stdin/stdout, so stages chain in a shell.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts carry units in brackets ([m], [s]): no markup
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(wave.app, name="wave")
app.add_typer(stewart.app, name="stewart")
arm_hw.register(arm.app)  # connect, play, record on a real or simulated Dynamixel bus
app.add_typer(arm.app, name="arm")
app.command("compensate")(compensate.compensate)
app.command("record")(record.record)
app.add_typer(dataset.app, name="dataset")
app.command("train")(vision.train)
app.command("detect")(vision.detect)
app.command("evaluate")(vision.evaluate)
app.command("estimate-pose")(pose.estimate_pose)
app.add_typer(nav.app, name="nav")
app.command("run-demo")(demo.run_demo)
app.add_typer(batch.app, name="batch")


def _first_lines_as_short_help(t: typer.Typer) -> None:
    """List each command by its docstring's whole first paragraph: click would cut it at the
    first word that ends in a period, and ours cite 'eq. 38' and 'Fig. 12'."""
    def unset(v):
        return v is None or type(v).__name__ == "DefaultPlaceholder"

    def first(text):
        text = getattr(text, "value", text)
        return " ".join((text or "").strip().split("\n\n")[0].split()) or None

    for ci in t.registered_commands:
        if unset(ci.short_help):
            ci.short_help = first(ci.help if not unset(ci.help) else
                                  (ci.callback.__doc__ if ci.callback else None))
    for gi in t.registered_groups:
        sub = gi.typer_instance
        if sub is None:
            continue
        if unset(gi.short_help):
            gi.short_help = first(gi.help if not unset(gi.help) else sub.info.help)
        _first_lines_as_short_help(sub)


_first_lines_as_short_help(app)
_state = {"debug": False}


def _version(value: bool):
    if value:
        typer.echo(f"shiplift {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
    verbose: bool = typer.Option(False, "--verbose", help="Print progress lines on stderr even "
                                 "when it is not a terminal."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
):
    _state["debug"] = debug
    _common.settings["verbose"] = verbose


def _show_warning(message, category, filename, lineno, file=None, line=None):
    from shiplift_cli.errors import ShipliftWarning

    from ._common import err_console

    if issubclass(category, ShipliftWarning) or _state["debug"]:
        err_console.print(f"[yellow]warning:[/yellow] {message}", markup=True, highlight=False,
                          soft_wrap=True)


def _number_lists(cmd, args: list[str]) -> list[str]:
    """``--start 7,4.8`` as ``--start 7 4.8``: an option that takes several numbers (a tuple,
    click's nargs > 1) takes them comma- or space-separated in one word too (``--pose
    "0.3 0 0.2 0 0 0"``), as ``--q`` does."""
    if not any("," in a or " " in a.strip() for a in args):  # the usual case costs nothing
        return args
    nargs, out, i = {}, [], 0
    while i < len(args):
        a = args[i]
        sub = getattr(cmd, "commands", {}).get(a)
        if sub is not None and not nargs:  # the next command down the path
            cmd = sub
            nargs = {o: p.nargs for p in sub.params if getattr(p, "nargs", 1) > 1 and
                     getattr(p, "opts", None) for o in p.opts}
        elif a in nargs and i + 1 < len(args) and ("," in args[i + 1] or
                                                    " " in args[i + 1].strip()):
            words = re.split(r"\s*,\s*|\s+", args[i + 1].strip())
            if len(words) != nargs[a]:
                raise ClickException(f"Invalid value for '{a}': give {nargs[a]} numbers, "
                                     f"space- or comma-separated; got {len(words)} in "
                                     f"{args[i + 1]!r}")
            out += [a, *words]
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _no_nan(cmd, args: list[str]) -> None:
    """``--hs nan`` is refused as not a number: a ranged option's check compares, and NaN
    fails every comparison, so it read 'should be less than or equal to 100'."""
    if not any(a.rpartition("=")[2].strip().lower().lstrip("+-") == "nan" for a in args):
        return  # the usual case costs nothing
    ranged: dict = {}
    for i, a in enumerate(args):
        sub = getattr(cmd, "commands", {}).get(a)
        if sub is not None:
            cmd = sub
            ranged = {o: p for p in sub.params if getattr(p, "opts", None) and (
                getattr(p, "min", None) is not None or getattr(p, "max", None) is not None)
                for o in p.opts}
            continue
        name, eq, value = a.partition("=")
        if not eq:
            value = args[i + 1] if i + 1 < len(args) else ""
        p = ranged.get(name)
        if p is not None and value.strip().lower().lstrip("+-") == "nan":
            lo, hi = p.min, p.max
            want = (f"from {lo:g} to {hi:g}" if lo is not None and hi is not None else
                    f">= {lo:g}" if lo is not None else f"<= {hi:g}")
            raise ClickException(f"Invalid value for '{name}': {value} is not a number; give "
                                 f"one {want}")


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns (and, as a console script, exits with) the exit code."""
    from rich.markup import escape

    from shiplift_cli.errors import ShipliftError

    from ._common import err_console

    args = sys.argv[1:] if argv is None else list(argv)
    _state["debug"] = "--debug" in args
    _common.settings["verbose"] = "--verbose" in args
    _common.settings["stdout_by"] = None
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    code = 0
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            cmd = typer.main.get_command(app)  # built once: `app(...)` would build it again
            _no_nan(cmd, args)
            rv = cmd(args=_number_lists(cmd, args), prog_name="shiplift", standalone_mode=False)
            if isinstance(rv, int):  # click returns typer.Exit's code when not standalone
                code = rv
    except typer.Exit as exc:
        code = exc.exit_code
    except typer.Abort:
        err_console.print("aborted")
        code = 130
    except ClickException as exc:  # usage errors: bad option, missing argument
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            # a group without its command: the help on stdout, one line on stderr
            sys.stdout.write(ctx.get_help() + "\n")
            cmds = ", ".join(sorted(getattr(ctx.command, "commands", {}) or ()))
            err_console.print(f"[red]error:[/red] '{ctx.command_path}' needs a command"
                              + (f": {escape(cmds)}" if cmds else ""), markup=True,
                              highlight=False, soft_wrap=True)
            return 2
        where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        err_console.print(f"[red]error:[/red] {escape(exc.format_message())}{where}", markup=True,
                          highlight=False, soft_wrap=True)
        code = 2
    except ShipliftError as exc:
        if _state["debug"]:
            err_console.print_exception()
        from rich.markup import escape

        msg = str(exc).replace("\n", " ")
        if exc.exit_code == 130:  # Interrupted: the message says what was stopped
            err_console.print(msg, markup=False, highlight=False, soft_wrap=True)
        else:  # escaped: "pip install 'shiplift[live]'" stays whole
            err_console.print(f"[red]error:[/red] {escape(msg)}", markup=True, highlight=False,
                              soft_wrap=True)
        code = exc.exit_code
    except BrokenPipeError:  # the reader stopped early (| head): no error, and no report
        code = 0
        _common.release_reports(False)
    except KeyboardInterrupt:
        err_console.print("interrupted")
        code = 130
    except MemoryError:  # last resort: the commands estimate their sizes before allocating
        err_console.print("[red]error:[/red] out of memory; ask for less (shorter --duration, "
                          "lower --rate, fewer --points or --components)", markup=True,
                          highlight=False, soft_wrap=True)
        code = 2
    except OSError as exc:  # last resort: a file or device the commands did not check first
        why = exc.strerror or exc
        if exc.filename is None and exc.errno in (errno.ENOSPC, errno.EFBIG):
            # no file named: stdout (a table to `> /dev/full`); files are named by their writers
            line = _stdout_full(why)
        else:
            where = exc.filename if exc.filename is not None else "a file or device"
            line = f"{where}: {why}; check the path, its permissions and the free space"
        err_console.print(f"[red]error:[/red] {line}", markup=True, highlight=False,
                          soft_wrap=True)
        code = 2
    except Exception as exc:  # internal failure
        if _state["debug"]:
            err_console.print_exception()
        else:
            err_console.print(f"[red]internal error:[/red] {type(exc).__name__}: {escape(str(exc))} "
                              "(rerun with --debug for the traceback, and please report it)",
                              markup=True, highlight=False, soft_wrap=True)
        code = 1
    finally:
        warnings.showwarning = old_show
        if code == 0 and _common.settings["stdout_by"]:
            code = _flush_stdout(code)  # the data is out before its report is
        _common.release_reports(code == 0)
        _common.settings["stdout_by"] = None  # nothing of this run leaks into the next
    return code if isinstance(code, int) else 1


def _flush_stdout(code: int) -> int:
    """Flush what is buffered for stdout: a reader that stopped (``| head``) is no error; a
    full disk (``-o - > /dev/full``) is one line, exit 2."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _common.release_reports(False)
    except OSError as exc:
        if code == 0:
            _common.err_console.print(f"error: {_stdout_full(exc.strerror)}", highlight=False,
                                      soft_wrap=True)
            return 2
    return code


def _stdout_full(why) -> str:
    return f"stdout: cannot be written ({why}); nothing complete was written there"


def _sigterm_as_interrupt() -> None:
    """SIGTERM stops a run as Ctrl-C does: devices stopped, outputs not left half-written."""
    import signal

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):  # pragma: no cover - not the main thread
        pass


def entry() -> None:  # console script
    import os

    _sigterm_as_interrupt()
    code = _flush_stdout(main())  # data still buffered for stdout fails here, not at exit
    try:  # never a second message from the interpreter's own flush at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
