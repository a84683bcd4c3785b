"""Frames of one input: the image messages of an MCAP recording, or the files of an image folder.

Images come out as OpenCV-style arrays: (H, W, 3) uint8 in BGR order for colour, (H, W) for
``mono8`` / ``mono16`` / ``16UC1`` / ``32FC1`` (depth [m], float32). ``sensor_msgs/msg/Image``
in rgb8, bgr8, rgba8, bgra8 and those is converted with numpy alone; ``CompressedImage`` and
image files need OpenCV (the ``vision`` extra). A frame that cannot be decoded is yielded
with ``error`` set (the rest of the recording goes on); a recording with no image topic or a
damaged file raises :class:`~shiplift_cli.errors.FileFormatError`, whose message becomes the
manifest's reason.
"""

from __future__ import annotations

from collections.abc import Iterator

from ..errors import FileFormatError
from ..io import McapContents, image_encodings, iter_mcap
from ..io import image_topics as _image_topics
from ..io._image import image_from_msg, load_image
from ..io._streams import IMAGE_TYPES
from ..io._summary import damage_reason, mcap_topics, summary_topics
from ..io.rgbd import RgbdFrame
from ._inputs import InputItem, list_images

__all__ = ["image_topics", "iter_frames", "expected_frames", "IMAGE_TYPES"]



def image_topics(topics: dict, suffix: str | None = None,
                 encodings: dict | None = None) -> list[str]:
    """The image topics to process, sorted: :func:`shiplift_cli.io.image_topics` (every colour
    stream, or those whose names end with the whole segments of ``suffix``; never depth)."""

    return _image_topics(topics, suffix, encodings)


def _no_images(topics: dict, suffix: str | None) -> FileFormatError:
    imgs = sorted(t for t, ty in topics.items() if ty in IMAGE_TYPES)
    if imgs:
        return FileFormatError(f"no image topic ending with {suffix!r} (image topics: "
                               f"{', '.join(imgs)}); pass --topic")
    shown = ", ".join(sorted(topics)[:6]) or "none"
    return FileFormatError(f"no image topics (sensor_msgs/Image or CompressedImage); topics: {shown}")


def expected_frames(item: InputItem, suffix: str | None = None) -> int | None:
    """How many frames ``item`` holds, when that is cheap to know (an indexed MCAP's statistics,
    an image folder's file count); None otherwise. Never raises."""
    try:
        if item.kind == "images":
            return len(list_images(item.path))

        found = summary_topics(item.path)
        if found is None:
            return None
        topics, counts = found
        return sum(counts.get(t, 0) for t in image_topics(topics, suffix,
                                                           image_encodings(item.path)))
    except Exception:  # noqa: BLE001 - planning only: unknown is fine
        return None


def _iter_folder(item: InputItem) -> Iterator[RgbdFrame]:
    for i, p in enumerate(list_images(item.path)):
        try:
            im = load_image(p)
        except FileFormatError as exc:
            yield RgbdFrame(i, float(i), p.name, None, None, None,
                            error=f"{p.name}: {str(exc).split(': ', 1)[-1]}")
            continue
        yield RgbdFrame(i, float(i), p.name, im, None, None, encoding=p.suffix.lower().lstrip("."))


def iter_frames(item: InputItem, suffix: str | None = None) -> Iterator[RgbdFrame]:
    """Stream the frames of one input in file order, colour only (``depth_m`` and ``K`` None;
    ``t_s`` the log time, an image folder's index; ``topic`` the MCAP topic or file name;
    ``color_bgr`` None when ``error`` says why not).

    Parameters
    ----------
    item : InputItem
        An MCAP recording or an image folder.
    suffix : str, optional
        Image topic suffix (MCAP only); see :func:`image_topics`.

    Raises
    ------
    FileFormatError
        Not an MCAP, no image topic, or damaged (truncated or corrupt): raised once the frames
        before the damage have been yielded, so a task that writes atomically leaves no output.
    """
    if item.kind == "images":
        yield from _iter_folder(item)
        return

    topics = mcap_topics(item.path)
    chosen = image_topics(topics, suffix, image_encodings(item.path))
    if not chosen:
        raise _no_images(topics, suffix)
    contents = McapContents({}, {})
    i = 0
    # iter_mcap warns about damage too; the batch engine filters that warning (DAMAGE_WARNING)
    # once per worker, since the reason below goes into the manifest
    for m in iter_mcap(item.path, topics=chosen, contents=contents):
        t = m.log_time_ns * 1e-9
        try:
            im, enc = image_from_msg(m.msg, m.msgtype)
        except ValueError as exc:
            yield RgbdFrame(i, t, m.topic, None, None, None, error=f"{m.topic} frame {i}: {exc}")
        else:
            yield RgbdFrame(i, t, m.topic, im, None, None, encoding=enc, t_ns=m.log_time_ns)
        i += 1
    if contents.damaged_at is not None:
        raise FileFormatError(f"{damage_reason(item.path, contents.damaged_at)} "
                              f"({i} frames before it not used)")
