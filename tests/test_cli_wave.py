"""The wave commands as a user runs them: exit codes, files, one-line errors."""

import numpy as np
import pytest
from conftest import ROOT, run_cli, run_shell

from shiplift_cli.io import read_trajectory


def test_spectrum_table_plot_and_file(tmp_path):
    r = run_cli("wave", "spectrum", "--hs", 4, "--tp", 8, "--plot", tmp_path / "s.png",
                "-o", tmp_path / "s.npz")
    assert r.code == 0, r.stderr
    assert "omega_p = 0.7854" in r.out and "4 sqrt(m0) = 4 m" in r.out
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"
    z = np.load(tmp_path / "s.npz")
    assert {"omega", "S_pm", "S_jonswap", "meta"} <= set(z.files)


@pytest.mark.parametrize("fmt", ["npz", "mcap", "csv"])
def test_generate_formats(tmp_path, fmt):
    out = tmp_path / f"deck.{fmt}"
    r = run_cli("wave", "generate", "--duration", 5, "--rate", 20, "--seed", 3, "-o", out)
    assert r.code == 0, r.stderr
    tr = read_trajectory(out)
    assert len(tr) == 101 and tr.twist is not None
    assert tr.meta["seed"] == 3 and tr.meta["scale_xyz"] == 0.01


def test_generate_mcap_has_the_topics_counts_and_the_npz_values(tmp_path):
    """Read back with the mcap library itself: one pose and one twist per sample at 20 Hz, and
    the same motion as the npz written by the same command."""
    from mcap.reader import make_reader

    from shiplift_cli.io._series import POSE_TOPIC, TWIST_TOPIC

    for fmt in ("npz", "mcap"):
        assert run_cli("wave", "generate", "--duration", 5, "--rate", 20, "--seed", 3, "-o",
                       tmp_path / f"d.{fmt}").code == 0
    with open(tmp_path / "d.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        times = {POSE_TOPIC: [], TWIST_TOPIC: []}
        for _, ch, msg in reader.iter_messages():
            times[ch.topic].append(msg.log_time)
    ch = summary.channels
    assert {ch[c].topic: n for c, n in summary.statistics.channel_message_counts.items()} == \
        {POSE_TOPIC: 101, TWIST_TOPIC: 101}
    assert {ch[c].topic: summary.schemas[ch[c].schema_id].name for c in ch} == {
        POSE_TOPIC: "geometry_msgs/msg/PoseStamped", TWIST_TOPIC: "geometry_msgs/msg/TwistStamped"}
    for t in times.values():
        np.testing.assert_array_equal(t, np.arange(101) * 50_000_000)
    a, b = read_trajectory(tmp_path / "d.npz"), read_trajectory(tmp_path / "d.mcap")
    np.testing.assert_allclose(b.t, a.t, atol=1e-9)
    np.testing.assert_allclose(b.pose, a.pose, atol=1e-9)
    np.testing.assert_allclose(b.twist, a.twist, atol=1e-9)
    assert np.ptp(a.pose[:, 2]) > 0.005      # it moves (heave of Hs 4 m x 1e-2)


def test_generate_same_seed_same_bytes(tmp_path):
    for name in ("a", "b"):
        assert run_cli("wave", "generate", "--duration", 3, "--seed", 7, "-o",
                       tmp_path / f"{name}.npz").code == 0
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()


def test_generate_plot(tmp_path):
    r = run_cli("wave", "generate", "--duration", 5, "-o", tmp_path / "d.npz",
                "--plot", tmp_path / "d.png")
    assert r.code == 0, r.stderr
    import cv2

    im = cv2.imread(str(tmp_path / "d.png"))
    assert im is not None and im.shape[0] > 300 and im.shape[1] > 300
    # curves drawn: some pixels neither white nor the few axis greys
    assert len(np.unique(im.reshape(-1, 3), axis=0)) > 20


def test_stats_recovers_hs(tmp_path):
    out = tmp_path / "deck.mcap"
    assert run_cli("wave", "generate", "--duration", 1200, "--rate", 10, "--heading-deg", 0,
                   "--seed", 2, "-o", out).code == 0
    r = run_cli("wave", "stats", out, "--plot", tmp_path / "st.png")
    assert r.code == 0, r.stderr
    hs = float(r.out.split("Hs = 4 std(heave) = ")[1].split()[0])
    assert hs == pytest.approx(4.0, rel=0.08)
    assert (tmp_path / "st.png").exists()


@pytest.mark.parametrize("args,needle", [
    (["--hs", "0"], "--hs"),
    (["--hs", "-2"], "--hs"),
    (["--tp", "nan"], "--tp"),
    (["--duration", "0"], "--duration"),
    (["--rate", "-1"], "--rate"),
    (["--components", "0"], "--components"),
    (["--gamma", "0.5"], "--gamma"),
    (["--gamma", "lots"], "--gamma"),
    (["--spectrum", "bretschneider"], "spectrum"),
    (["--spacing", "log"], "spacing"),
])
def test_generate_bad_input(tmp_path, args, needle):
    out = tmp_path / "x.npz"
    r = run_cli("wave", "generate", "-o", out, *args)
    assert r.code == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_generate_bad_suffix(tmp_path):
    r = run_cli("wave", "generate", "-o", tmp_path / "x.txt")
    assert r.code == 2 and ".txt" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_stats_bad_file(tmp_path):
    p = tmp_path / "junk.mcap"
    p.write_bytes(b"\x00" * 100)
    r = run_cli("wave", "stats", p)
    assert r.code == 2 and "junk.mcap" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_options_that_do_not_apply_are_refused(tmp_path):
    """gamma and the normalisation shape JONSWAP only; the overlay options need --plot."""
    r = run_cli("wave", "generate", "-o", tmp_path / "g.npz", "--spectrum", "pm", "--gamma", "5")
    assert r.code == 2 and "--gamma" in r.stderr and "jonswap" in r.stderr
    assert list(tmp_path.iterdir()) == []
    src = tmp_path / "d.npz"
    assert run_cli("wave", "generate", "-o", src, "--duration", "5", "--rate", "10").code == 0
    for args in (["--spectrum", "foo"], ["--gamma", "2"], ["--hs", "2"]):
        r = run_cli("wave", "stats", src, *args)
        assert r.code == 2 and args[0] in r.stderr and "--plot" in r.stderr, args
        assert len(r.stderr.strip().splitlines()) == 1
    r = run_cli("wave", "stats", src, "--spectrum", "foo", "--plot", tmp_path / "s.png")
    assert r.code == 2 and "pm or jonswap" in r.stderr and not (tmp_path / "s.png").exists()


def test_stats_refuses_damaged_meta(tmp_path):
    """Meta that is not JSON would silently drop scale_xyz (translations 100x off)."""
    src = tmp_path / "d.npz"
    assert run_cli("wave", "generate", "-o", src, "--duration", "5", "--rate", "10").code == 0
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["meta"] = np.array("{not json")
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    r = run_cli("wave", "stats", bad)
    assert r.code == 2 and "bad.npz" in r.stderr and "meta" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_pipe_generate_to_stats():
    """generate -o - | stats - : MCAP through a real pipe (subprocesses, as a shell runs it)."""
    p = run_shell("shiplift wave generate --duration 120 --rate 20 -o - | shiplift wave stats -")
    assert p.returncode == 0, p.stderr.decode()
    assert b"Hs = 4 std(heave)" in p.stdout


def test_example_pipeline(tmp_path):
    p = run_shell(f"bash {ROOT / 'examples' / 'wave_pipeline.sh'} {tmp_path}")
    assert p.returncode == 0, p.stderr.decode()
    assert (tmp_path / "deck_spectrum.png").exists()
    assert read_trajectory(tmp_path / "deck.mcap").t.size == 30001
    assert (tmp_path / "deck.csv").read_text().startswith("# meta:")
