import subprocess
import sys
import time

from conftest import run_cli


def test_help_lists_groups():
    r = run_cli("--help")
    assert r.code == 0
    assert "wave" in r.out


def test_version():
    r = run_cli("--version")
    assert r.code == 0 and r.out.startswith("shiplift ")


def test_unknown_command_exits_2():
    r = run_cli("nope")
    assert r.code == 2
    assert "Traceback" not in r.stderr


def test_help_is_fast_and_light():
    code = ("import sys, time; t = time.perf_counter(); "
            "from shiplift_cli.commands.main import main; main(['--help']); "
            "heavy = [m for m in ('torch', 'open3d', 'cv2', 'onnxruntime') if m in sys.modules]; "
            "print(repr(heavy), time.perf_counter() - t, file=sys.stderr)")
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    assert p.returncode == 0, p.stderr
    heavy = p.stderr.strip().splitlines()[-1].split("]")[0] + "]"
    assert heavy == "[]"
    assert wall < 2.0  # generous for loaded CI machines; README reports the measured figure


def test_missing_extra_names_the_install_command():
    import pytest

    from shiplift_cli.errors import MissingExtraError, ShipliftError, require

    with pytest.raises(MissingExtraError, match=r"pip install 'shiplift\[vision\]'") as exc:
        require("surely_not_installed_module_xyz", "vision")
    assert isinstance(exc.value, ShipliftError) and exc.value.exit_code == 2


def test_debug_shows_traceback_and_plain_run_does_not(tmp_path):
    bad = tmp_path / "junk.npz"
    bad.write_bytes(b"PK\x03\x04garbage")
    plain = run_cli("wave", "stats", bad)
    assert plain.code == 2 and "Traceback" not in plain.stderr
    assert len(plain.stderr.strip().splitlines()) == 1
    dbg = run_cli("--debug", "wave", "stats", bad)
    assert dbg.code == 2 and "Traceback" in dbg.stderr


def test_help_shows_units_in_brackets():
    r = run_cli("wave", "generate", "--help")
    assert r.code == 0
    assert "Significant wave height Hs [m]" in r.out and "Sample rate [Hz]" in r.out


def test_typer_exit_codes_reach_the_shell():
    """A command's typer.Exit(n) is the process's exit code (click returns it, not raises)."""
    import typer
    from shiplift_cli.commands import main as main_mod

    @main_mod.app.command("_exit_probe", hidden=True)
    def _probe(code: int = 3):
        raise typer.Exit(code)

    try:
        assert run_cli("_exit_probe", "--code", 3).code == 3
        assert run_cli("_exit_probe", "--code", 0).code == 0
    finally:
        main_mod.app.registered_commands.pop()


def test_no_help_text_shows_markup_escapes():
    """Help is plain text (rich_markup_mode=None): a '\\[' escape would show up literally."""
    import typer.main
    from shiplift_cli.commands.main import app

    def walk(cmd, path):
        yield path
        for name, sub in getattr(cmd, "commands", {}).items():
            yield from walk(sub, [*path, name])

    paths = list(walk(typer.main.get_command(app), []))
    assert len(paths) > 30
    for path in paths:
        r = run_cli(*path, "--help")
        assert r.code == 0, path
        assert "\\[" not in r.out, (path, [ln for ln in r.out.splitlines() if "\\[" in ln])
