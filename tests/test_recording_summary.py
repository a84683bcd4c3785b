"""What a recording holds, read without decoding (``io._summary``), against the mcap library's
own reader on rosbag2's real test recordings; figures saved atomically (``io._figures``)."""

import collections
import shutil
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from shiplift_cli.errors import FileFormatError
from shiplift_cli.io import Trajectory, save_figure, write_trajectory
from shiplift_cli.io._summary import damage_reason, mcap_topics, summary_topics

BAGS = sorted((Path(__file__).parent / "data" / "rosbag2").glob("*.mcap"))


def _truth(path):
    """Topic -> 'pkg/Type' and topic -> message count, by the mcap library reading every
    message (not the summary)."""
    topics, counts = {}, collections.Counter()
    with open(path, "rb") as f:
        for schema, channel, _ in make_reader(f).iter_messages():
            parts = schema.name.split("/")
            topics[channel.topic] = f"{parts[0]}/{parts[-1]}"
            counts[channel.topic] += 1
    return topics, dict(counts)


@pytest.mark.parametrize("path", BAGS, ids=lambda p: p.stem.split("__")[-1])
def test_real_recordings_summary_matches_every_message(path):
    topics, counts = summary_topics(str(path))
    t_true, c_true = _truth(path)
    assert counts == c_true                        # per topic, from the statistics record
    # the summary also lists channels with no message (e.g. /events/write_split)
    assert {k: v for k, v in topics.items() if k in t_true} == t_true
    assert mcap_topics(str(path)) == topics


def test_a_recording_without_channels_in_its_summary_is_scanned(tmp_path):
    """A writer that repeats no channel or schema in its summary (the mcap library allows it):
    the topics come from one pass over the data section, decoding nothing."""
    from mcap.writer import IndexType, Writer

    p = tmp_path / "s.mcap"
    with open(p, "wb") as f:
        w = Writer(f, index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
                   use_statistics=False, use_chunking=False)
        w.start("ros2", "test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        for k, topic in enumerate(("/a", "/b")):
            cid = w.register_channel(topic, "cdr", sid)
            w.add_message(cid, log_time=k, data=b"\x00\x01\x00\x00\x01\x00\x00\x00\x00",
                          publish_time=k)
        w.finish()
    assert summary_topics(str(p)) is None
    assert mcap_topics(str(p)) == {"/a": "std_msgs/String", "/b": "std_msgs/String"}


def test_damaged_recordings_name_the_byte(tmp_path):
    src = tmp_path / "full.mcap"
    write_trajectory(src, Trajectory(np.arange(3000) * 0.01, np.zeros((3000, 6))))
    data = src.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert summary_topics(str(cut)) is None        # no footer to trust
    with pytest.raises(FileFormatError) as e:
        mcap_topics(str(cut))
    msg = str(e.value)
    assert msg.startswith(f"{cut}: truncated at byte ") and msg.endswith(f" of {len(data) // 2}")
    at = int(msg.split("at byte ")[1].split()[0])
    assert 0 < at <= len(data) // 2
    assert damage_reason(str(cut), 17) == f"truncated at byte 17 of {len(data) // 2}"
    # the end intact, the middle overwritten: corrupt, not truncated
    bad = bytearray(data)
    bad[len(bad) // 2: len(bad) // 2 + 64] = b"\xff" * 64
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(bytes(bad))
    assert damage_reason(str(corrupt), 5) == f"corrupt at byte 5 of {len(data)}"
    # its summary is intact, so the topics still come from it
    assert mcap_topics(str(corrupt)) == {"/ship/deck_pose": "geometry_msgs/PoseStamped"}
    # a summary section that is damaged too: the scan finds the damage
    tail = bytearray(data)
    tail[-200:-8] = b"\x00" * 192
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(tail))
    assert summary_topics(str(broken)) is None


def test_a_file_that_is_only_the_magic_counts_as_complete(tmp_path):
    from shiplift_cli.io._mcap import MCAP_MAGIC

    p = tmp_path / "m.mcap"
    p.write_bytes(MCAP_MAGIC)
    assert damage_reason(str(p), 0) == "corrupt at byte 0 of 8"
    p.write_bytes(MCAP_MAGIC[:5])
    assert damage_reason(str(p), 0) == "truncated at byte 0 of 5"


def test_a_bag_copied_under_another_name_reads_the_same(tmp_path):
    p = tmp_path / "talker copy.mcap"
    shutil.copy(BAGS[0], p)
    assert mcap_topics(str(p)) == mcap_topics(str(BAGS[0]))


@pytest.mark.parametrize("name,magic", [("a.png", b"\x89PNG"), ("a.PDF", b"%PDF"),
                                        ("a.svg", b"<?xml"), ("noext", b"\x89PNG")])
def test_save_figure_writes_the_suffix_format_and_closes_it(tmp_path, name, magic):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    other = plt.figure()                 # the current figure is another one
    save_figure(fig, tmp_path / name)
    assert (tmp_path / name).read_bytes().startswith(magic)
    assert not plt.fignum_exists(fig.number) and plt.fignum_exists(other.number)
    plt.close(other)
    assert [p.name for p in tmp_path.iterdir()] == [name]   # no temporary left beside it
