"""Cameras of a recording, found by message type and encoding, not by a topic-name suffix.

A camera is a colour image topic with, when the file has them, its depth image topic and the
``CameraInfo`` topics of both. Colour and depth are told apart by the encoding of their first
message (depth: ``16UC1``, ``mono16``, ``32FC1``; see :mod:`shiplift_cli.io._image`), and only
when that is unknown (an unindexed stream) by the name (``depth`` in it). Colour and depth pair
by namespace: the depth topic sharing the longest leading path with the colour topic, the
aligned one first. That one rule covers

* realsense-ros: ``<ns>/color/image_raw`` with ``<ns>/aligned_depth_to_color/image_raw``, or the
  unaligned ``<ns>/depth/image_rect_raw``; ``<ns>/color/camera_info``;
* the RealSense SDK's bag layout (converted to ROS 2): ``/device_0/sensor_1/Color_0/image/data``
  with ``/device_0/sensor_0/Depth_0/image/data`` and ``.../info/camera_info``;
* any ``<camera>/rgb/...`` + ``<camera>/depth/...`` naming, and a file with one colour and one
  depth topic whatever their names.

Each CameraInfo topic goes with the image topic it shares the longest leading path with.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._image import image_kind
from ._msgdefs import canonical

__all__ = ["CameraStream", "find_cameras", "topic_matches", "image_encodings", "classify_images",
           "image_topics", "nearest_topic", "IMAGE_TYPES", "INFO_TYPE"]

IMAGE_TYPES = ("sensor_msgs/Image", "sensor_msgs/CompressedImage")
INFO_TYPE = "sensor_msgs/CameraInfo"


@dataclass(frozen=True)
class CameraStream:
    """One camera of a recording: topics of colour, depth and their camera_infos (None when the
    file has none), and whether the depth is already registered to the colour image."""

    color: str
    depth: str | None = None
    color_info: str | None = None
    depth_info: str | None = None
    aligned: bool = True

    @property
    def name(self) -> str:
        """The camera's namespace (``/camera/camera``, ``/device_0``), for summaries."""
        if self.depth is None:
            return self.color.rsplit("/", 2)[0] or self.color
        return "/" + "/".join(_segments(self.color)[:_common(self.color, self.depth)]) \
            if _common(self.color, self.depth) else self.color


def _segments(topic: str) -> list[str]:
    return [s for s in topic.split("/") if s]


def _common(a: str, b: str) -> int:
    """Leading path segments ``a`` and ``b`` share."""
    n = 0
    for x, y in zip(_segments(a), _segments(b)):
        if x != y:
            break
        n += 1
    return n


def topic_matches(topic: str, name: str) -> bool:
    """Whether ``topic`` is ``name`` or ends with its whole path segments:
    ``/camera/camera/color/image_raw`` matches ``color/image_raw``; ``.../aligned_depth_to_color/
    image_raw`` does not."""
    want = name.strip("/")
    return topic.strip("/") == want or topic.endswith("/" + want)


def image_encodings(path) -> dict:
    """Image topic -> encoding (``format`` for CompressedImage) of its first message, from an
    indexed MCAP's summary and one message per topic; {} when that is not cheap (a stream, a
    damaged file). Never raises."""
    try:
        from mcap.reader import make_reader
        from mcap_ros2._dynamic import generate_dynamic


        out = {}
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                return {}
            for ch in summary.channels.values():
                sch = summary.schemas.get(ch.schema_id)
                if sch is None or canonical(sch.name) not in IMAGE_TYPES or ch.topic in out:
                    continue
                for _, _, msg in reader.iter_messages(topics=[ch.topic]):
                    dec = generate_dynamic(sch.name, sch.data.decode())[sch.name]
                    m = dec(msg.data)
                    out[ch.topic] = str(getattr(m, "encoding", None) or getattr(m, "format", ""))
                    break
        return out
    except Exception:  # noqa: BLE001 - planning only: names decide instead
        return {}


def classify_images(topics: dict, encodings: dict | None = None) -> dict:
    """Image topic -> ``"color"``, ``"depth"``, ``"mono"`` or ``"unknown"``: by the encoding when
    known, else by the name."""
    encodings = encodings or {}
    out = {}
    for t, ty in topics.items():
        if ty not in IMAGE_TYPES:
            continue
        enc = encodings.get(t)
        low = t.lower()
        if ty == IMAGE_TYPES[1]:
            depthy = "compresseddepth" in (enc or "").lower() or "16uc1" in (enc or "").lower() \
                or (enc is None and "depth" in low)
            out[t] = "depth" if depthy else "color"
        elif enc is not None:
            out[t] = image_kind(enc)
        elif "depth" in low:
            out[t] = "depth"
        elif "infra" in low or "/ir/" in low:
            out[t] = "mono"
        else:
            out[t] = "color"
    return out


def _best(cands: list[str], near: str) -> str | None:
    """The candidate sharing the longest leading path with ``near``; aligned depth first."""
    if not cands:
        return None
    return sorted(cands, key=lambda c: (-_common(c, near), "aligned" not in c, c))[0]


def find_cameras(topics: dict, encodings: dict | None = None, *, color: str | None = None,
                 depth: str | None = None, info: str | None = None) -> list[CameraStream]:
    """The cameras of a recording (topic -> canonical type), sorted by colour topic.

    ``color``, ``depth``, ``info`` select topics by name (a topic or its trailing segments, see
    :func:`topic_matches`); a selected colour topic is still never a depth stream. Depth pairs
    with a colour topic only when they share a namespace (or the file has one of each).
    """
    kinds = classify_images(topics, encodings)
    colours = sorted(t for t, k in kinds.items() if k == "color")
    depths = sorted(t for t, k in kinds.items() if k == "depth")
    infos = sorted(t for t, ty in topics.items() if ty == INFO_TYPE)
    if color:
        colours = [t for t in colours if topic_matches(t, color)]
    if depth:
        depths = [t for t in depths if topic_matches(t, depth)]
    if info:
        infos = [t for t in infos if topic_matches(t, info)]
    out = []
    for c in colours:
        d = _best(depths, c)
        if d is not None and _common(c, d) == 0 and not (
                depth or (len(colours) == 1 and len(depths) == 1)):
            d = None  # another camera's depth
        ci = _best(infos, c) if infos else None
        di = None
        if d is not None:
            di = _best([i for i in infos if _common(i, d) > _common(i, c)], d)
        # registered already: named so (realsense-ros), or no depth camera_info to differ by;
        # otherwise the reader compares the two camera_infos
        aligned = d is None or "aligned" in d.lower() or di is None
        out.append(CameraStream(c, d, ci, di, aligned))
    return out


def image_topics(topics: dict, name: str | None = None, encodings: dict | None = None) -> list:
    """The image topics to detect on, sorted: every colour stream, or those matching ``name``
    (:func:`topic_matches`; infrared/mono ones too when named). Depth is never among them."""
    kinds = classify_images(topics, encodings)
    if name:
        return sorted(t for t, k in kinds.items() if k in ("color", "mono", "unknown")
                      and topic_matches(t, name))
    return sorted(t for t, k in kinds.items() if k in ("color", "unknown"))


def nearest_topic(cands, topic: str) -> str | None:
    """Of ``cands``, the one sharing the longest leading path with ``topic`` (a camera's
    detections, its camera_info); None when there is none, or several share nothing with it."""
    cands = sorted(cands)
    if not cands:
        return None
    best = _best(cands, topic)
    return best if _common(best, topic) > 0 or len(cands) == 1 else None
