"""Frames for ``shiplift detect``: image files, folders of images, MCAP recordings; and the
``vision_msgs/Detection2DArray`` message of a result.

:func:`iter_frames` yields :class:`~shiplift_cli.io.rgbd.RgbdFrame` (an image to detect on,
colour only: ``depth_m`` and ``K`` are None; ``topic`` is "" for an image file) or
:class:`Problem` (one
message about one thing that could not be read: a missing file, a recording without an image
topic, an unsupported encoding, a corrupt frame), so a caller reports each problem once and goes
on with the rest. A truncated or damaged recording keeps its frames before the damage and
raises a ShipliftWarning (from :func:`shiplift_cli.io.iter_mcap`) that the CLI shows.

MCAP image topics are found by type and encoding (:func:`shiplift_cli.io.image_topics`): every
colour stream, never depth; a topic name given selects by its trailing path segments
(``color/image_raw`` matches ``/camera/camera/color/image_raw``, not
``.../aligned_depth_to_color/image_raw``). Decoding is :func:`shiplift_cli.io.decode_image`'s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ShipliftError
from ..io import (
    IMAGE_SUFFIXES,
    McapContents,
    RosTime,
    classify_images,
    decode_image,
    image_encodings,
    image_kind,
    iter_mcap,
    stamp_to_s,
)
from ..io import image_topics as _image_topics
from ..io._streams import IMAGE_TYPES
from ..io._summary import summary_topics
from ..io.rgbd import RgbdFrame
from .detect.yolo_data import load_image

__all__ = ["Problem", "iter_frames", "expand_inputs", "nothing_found", "detection_array_msg",
           "detections_topic", "image_topics", "decode_image_msg", "IMAGE_TYPES", "live_frames"]



@dataclass(frozen=True)
class Problem:
    """Something that could not be read, as one line for the user."""

    source: Path
    message: str
    fatal_for_source: bool = False  # nothing of this source can be processed


def expand_inputs(inputs: Sequence) -> list[Path]:
    """Image files, MCAP files, the images and MCAPs inside folders (sorted), ``-`` (an MCAP
    stream on stdin)."""
    out = []
    for p in map(Path, inputs):
        if str(p) == "-":  # an MCAP stream on stdin
            out.append(p)
        elif p.is_dir():
            out += sorted(q for q in p.iterdir()
                          if q.is_file() and q.suffix.lower() in (*IMAGE_SUFFIXES, ".mcap"))
        else:
            out.append(p)
    return out


def nothing_found(inputs: Sequence) -> str:
    """Why :func:`expand_inputs` found no file: a folder is read one level deep, so for
    images deeper down (a dataset's ``images/<split>/``) it names a folder that holds some."""
    for d in (Path(p) for p in inputs if Path(p).is_dir()):
        for pattern in ("*/*", "*/*/*"):  # bounded: a home folder is not walked
            q = next((q for q in d.glob(pattern) if q.suffix.lower() in IMAGE_SUFFIXES), None)
            if q is not None:
                return (f"no images or MCAP files directly in {d} (a folder is read one level "
                        f"deep); give the folder that holds them, e.g. {q.parent}, or score a "
                        "dataset with 'shiplift evaluate'")
    return "no images or MCAP files found in the given folders"


def image_topics(topics: dict, name: str | None = None, encodings: dict | None = None) -> list:
    """The colour image topics of ``topics`` (name -> type) to detect on: every colour stream,
    or those ending with the whole segments of ``name``; never depth
    (:func:`shiplift_cli.io.image_topics`)."""

    return _image_topics(topics, name, encodings)


def detections_topic(image_topic: str) -> str:
    """The topic next to an image topic: ``/camera/color/image_raw`` -> ``/camera/color/detections``."""
    parts = image_topic.rstrip("/").split("/")
    if parts[-1] == "compressed":
        parts = parts[:-1]
    return "/".join(parts[:-1] + ["detections"]) if len(parts) > 1 else "/detections"


def decode_image_msg(msg, msgtype: str) -> np.ndarray:
    """(H, W, 3) uint8 BGR (the detector's order) from a decoded Image or CompressedImage
    (:func:`shiplift_cli.io.decode_image`); LookupError for a depth or unknown encoding, ValueError
    for a corrupt frame."""

    if msgtype != IMAGE_TYPES[1] and image_kind(msg.encoding) == "depth":
        raise LookupError(f"encoding {msg.encoding!r} is a depth image, not colour")
    im = decode_image(msg, msgtype, order="bgr")
    if im.ndim == 2:
        im = np.repeat(im[..., None], 3, axis=2) if im.dtype == np.uint8 else None
        if im is None:
            raise LookupError("a 16-bit single-channel image is not colour")
    return im


def _iter_mcap_frames(path: Path, suffix: str) -> Iterator[RgbdFrame | Problem]:
    found = None if str(path) == "-" else summary_topics(str(path))
    topics = None if found is None else found[0]
    want = None
    if topics is not None:
        want = image_topics(topics, suffix, image_encodings(path))
        if not want:
            yield Problem(path, _no_topic(topics, suffix), True)
            return
    contents = McapContents({}, {})
    bad_topics: set[str] = set()
    n = 0
    picked: dict[str, bool] = {}
    try:
        for m in iter_mcap(path, want, contents=contents):
            if m.topic not in picked:  # a stream: the first message tells its kind
                enc = {m.topic: str(getattr(m.msg, "encoding", None) or
                                    getattr(m.msg, "format", ""))}
                picked[m.topic] = m.topic in image_topics({m.topic: m.msgtype}, suffix, enc) \
                    and classify_images({m.topic: m.msgtype}, enc).get(m.topic) != "depth"
            if not picked[m.topic] or m.topic in bad_topics:
                continue
            hdr = m.msg.header
            try:
                im = decode_image_msg(m.msg, m.msgtype)
            except LookupError as exc:  # the whole topic has it: say it once
                bad_topics.add(m.topic)
                yield Problem(path, f"{m.topic}: {exc}; topic skipped")
                continue
            except (ValueError, AttributeError) as exc:
                yield Problem(path, f"{m.topic}: corrupt frame at {m.log_time_ns} ns ({exc}); "
                              "skipped")
                continue
            yield RgbdFrame(n, m.log_time_ns * 1e-9, m.topic, im, None, None,
                            stamp_s=stamp_to_s(hdr.stamp), frame_id=str(hdr.frame_id),
                            source=path, t_ns=m.log_time_ns)
            n += 1
    except ShipliftError as exc:
        yield Problem(path, str(exc), True)
        return
    if want is None and not any(picked.values()):
        yield Problem(path, _no_topic(contents.topics, suffix), True)


def _no_topic(topics: dict, name: str | None) -> str:
    imgs = [t for t, ty in topics.items() if ty in IMAGE_TYPES]
    hint = f" (image topics: {', '.join(sorted(imgs))}; pass --topic)" if imgs else ""
    what = f"colour image topic ending in '{name}'" if name else "colour image topic"
    return f"no {what}{hint}"


def iter_frames(inputs: Sequence, topic_suffix: str | None = None
                ) -> Iterator[RgbdFrame | Problem]:
    """Frames of every input (see the module docstring), in order, with problems in between."""

    for p in expand_inputs(inputs):
        if str(p) == "-":
            yield from _iter_mcap_frames(p, topic_suffix)
        elif not p.exists():
            yield Problem(p, "no such file or folder", True)
        elif p.suffix.lower() == ".mcap":
            yield from _iter_mcap_frames(p, topic_suffix)
        elif p.suffix.lower() in IMAGE_SUFFIXES:
            try:
                yield RgbdFrame(0, 0.0, "", load_image(p), None, None, source=p)
            except FileFormatError as exc:
                yield Problem(p, str(exc).split(": ", 1)[-1], True)
        else:
            yield Problem(p, f"not an image or MCAP file (suffix {p.suffix or 'none'}; images: "
                          f"{', '.join(IMAGE_SUFFIXES)})", True)


def detection_array_msg(dets, stamp: dict, frame_id: str) -> dict:
    """``vision_msgs/Detection2DArray`` dict of :class:`~.infer.Detections` (centre and size in
    pixels, class name as ``class_id``, score in [0, 1])."""
    hdr = {"stamp": stamp, "frame_id": frame_id}
    pose = {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "covariance": [0.0] * 36}
    out = []
    for k, d in enumerate(dets):
        x1, y1, x2, y2 = d.box
        out.append({"header": hdr,
                    "results": [{"hypothesis": {"class_id": d.name, "score": float(d.score)},
                                 "pose": pose}],
                    "bbox": {"center": {"position": {"x": (x1 + x2) / 2, "y": (y1 + y2) / 2},
                                        "theta": 0.0},
                             "size_x": x2 - x1, "size_y": y2 - y1},
                    "id": str(k)})
    return {"header": hdr, "detections": out}


def live_frames(rgbd, source: str, topic: str, frame_id: str = "camera_color_optical_frame"
                ) -> Iterator[RgbdFrame]:
    """The live RGB-D frames for ``detect --live``, stamped with their log time.

    ``rgbd`` yields :class:`shiplift_cli.hw.realsense.ros.CameraFrame`\\ s; each goes through
    ``CameraFrame.rgbd``, the one conversion to :class:`shiplift_cli.io.rgbd.RgbdFrame`.
    """
    src = Path(source)
    for f in rgbd:
        fr = f.rgbd(topic, frame_id)  # the one conversion of a camera frame (RGB -> BGR)
        t_ns = int(round(fr.t_s * 1e9))
        yield dataclasses.replace(fr, source=src, t_ns=t_ns, stamp_s=RosTime(t_ns))
