"""What a recording holds, without decoding it: its topics and types, message counts, damage.

An indexed MCAP says so in its summary (read in milliseconds); a stream, a truncated file or one
written without a summary is scanned once, decoding nothing.
"""

from __future__ import annotations

import os
import warnings

from ..errors import FileFormatError
from ._mcap import MCAP_MAGIC, McapContents, iter_mcap
from ._msgdefs import canonical

__all__ = ["mcap_topics", "summary_topics", "damage_reason", "DAMAGE_WARNING"]

# iter_mcap's warning on a damaged file; the batch reports it as the input's reason instead
DAMAGE_WARNING = r".*: (truncated|corrupt).* at byte \d+"


def mcap_topics(path: str) -> dict:
    """Topic -> canonical message type of a recording: from its summary when it has one, else
    from one pass that decodes nothing. Raises FileFormatError on a damaged file."""
    found = summary_topics(path)
    return found[0] if found is not None else _scan(path)


def summary_topics(path: str):
    """(topics, image message counts) from an indexed file's summary, or None."""
    from mcap.reader import make_reader


    try:
        with open(path, "rb") as f:
            f.seek(-8, os.SEEK_END)
            if f.read(8) != MCAP_MAGIC:
                return None  # truncated or unindexed stream: no footer to trust
            f.seek(0)
            summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - any reader failure: fall back to a stream scan
        return None
    if summary is None or not summary.channels:
        return None
    topics = {}
    for ch in summary.channels.values():
        sch = summary.schemas.get(ch.schema_id)
        topics[ch.topic] = canonical(sch.name) if sch else "?"
    counts = {}
    if summary.statistics is not None:
        for cid, n in summary.statistics.channel_message_counts.items():
            ch = summary.channels.get(cid)
            if ch is not None:
                counts[ch.topic] = counts.get(ch.topic, 0) + int(n)
    return topics, counts


def damage_reason(path: str, at: int) -> str:
    """``corrupt at byte N of SIZE`` (the file ends as an MCAP should) or ``truncated ...``."""
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        f.seek(max(0, size - 8))
        complete = f.read(8) == MCAP_MAGIC
    what = "corrupt" if complete else "truncated"
    return f"{what} at byte {at} of {size}"


def _scan(path: str) -> dict:
    """Topics of a file without a usable summary: one pass that decodes nothing."""

    contents = McapContents({}, {})
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=DAMAGE_WARNING)
        for _ in iter_mcap(path, topics=(), contents=contents):
            pass
    if contents.damaged_at is not None:
        raise FileFormatError(f"{path}: {damage_reason(path, contents.damaged_at)}")
    return contents.topics
