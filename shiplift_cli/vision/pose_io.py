r"""Inputs and outputs of ``shiplift estimate-pose``: images, depth, camera YAML, boxes, MCAP frames.

Inputs
------
* Colour: any image OpenCV reads (PNG, JPEG), returned RGB. Depth: a 16-bit PNG (RealSense
  16UC1, millimetres: ``depth_scale = 0.001`` m per unit) or a float TIFF/EXR in metres; 0 = none.
* Camera: a ROS ``camera_info`` YAML, read by :func:`shiplift_cli.vision.camera.load_camera`.
* Boxes, by file name: ``.jsonl`` / ``.ndjson`` JSON lines (``shiplift detect``): one object per
  line, either one detection (``{"box": [x0, y0, x1, y1], "class": "red", "score": 0.9}``, also
  ``xyxy`` / ``bbox_xyxy``, and ``name`` or ``class_id`` for the class) or one image as
  ``shiplift detect`` writes it (``{"source": "...", "detections": [{"box", "score",
  "class_id", "name"}, ...]}``; lines whose ``source`` / ``image`` names another file are
  skipped); ``.txt`` YOLO labels (``class cx cy w h``,
  normalised); ``.json`` COCO (``images`` + ``annotations`` with ``bbox`` = [x, y, w, h] px, the
  image matched by file name, ``iscrowd`` ones skipped).
* MCAP: the frames of the one RGB-D reader (:func:`shiplift_cli.io.rgbd.iter_rgbd`: every
  camera, found by type and encoding; unaligned depth registered) with the
  ``vision_msgs/Detection2DArray`` detections of the same stamp, as
  :class:`shiplift_cli.io.rgbd.RgbdFrame`\ s.

Outputs: one JSON object per detection
(:func:`shiplift_cli.vision.perception.pose_record`), or MCAP (:func:`write_results`):
``geometry_msgs/PoseArray`` of the estimated bricks, a ``/tf`` entry per brick (child frame
``brick_<i>_<colour>``) and a ``vision_msgs/Detection2DArray`` whose hypotheses carry colour,
confidence and pose.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ShipliftWarning
from ..io import (
    MCAP_MAGIC,
    header,
    is_stdio,
    iter_mcap,
    nearest_topic,
    open_input,
    pose_array_msg,
    pose_msg,
    stamp_to_s,
    tf_msg,
)
from ..io._image import load_image, swap_rb
from ..io._summary import mcap_topics
from ..io.rgbd import boxes_from_detections, iter_rgbd, stream_period
from .classes import COLOURS
from .detect.yolo_data import read_yolo_labels

__all__ = ["Detection", "read_rgb", "read_depth", "read_boxes", "iter_mcap_frames",
           "draw_axes", "write_results"]


@dataclass(frozen=True)
class Detection:
    """A detection box (x0, y0, x1, y1) [px], its class label and score."""

    box: tuple
    label: str = ""
    score: float = 1.0


def read_rgb(path) -> np.ndarray:
    """A colour image as (H, W, 3) uint8 RGB."""
    return swap_rb(load_image(path))


def read_depth(path, depth_scale: float = 0.001) -> np.ndarray:
    """Aligned depth [m]: integer images times ``depth_scale`` [m per unit], floats as metres."""
    p = Path(path)
    d = load_image(p, depth=True)
    if d.ndim != 2:
        raise FileFormatError(f"{p}: depth must be one channel (16UC1), got {d.shape[2]} channels")
    if np.issubdtype(d.dtype, np.integer):
        return d.astype(float) * depth_scale
    return d.astype(float)


def _det_from_obj(o: dict, where: str) -> Detection:
    for key in ("box", "xyxy", "bbox_xyxy", "box_xyxy"):
        if key in o:
            b = o[key]
            break
    else:
        if "bbox" in o:  # COCO style x, y, w, h
            x, y, w, h = o["bbox"]
            b = (x, y, x + w, y + h)
        else:
            raise FileFormatError(f"{where}: a detection needs 'box' [x0, y0, x1, y1] px")
    try:
        box = tuple(float(v) for v in b)
    except (TypeError, ValueError):
        box = ()
    if len(box) != 4 or not all(math.isfinite(v) for v in box):
        raise FileFormatError(f"{where}: box must be 4 finite numbers, got {b!r}")
    if not (box[2] > box[0] and box[3] > box[1]):
        raise FileFormatError(f"{where}: box {list(b)!r} is [x0, y0, x1, y1] with x1 > x0 and "
                              "y1 > y0; for x, y, width, height use the key 'bbox'")
    label = next((o[k] for k in ("class", "label", "class_name", "name") if k in o),
                 o.get("class_id", ""))
    if isinstance(label, int) and 0 <= label < len(COLOURS):
        label = COLOURS[label]
    return Detection(box, str(label), float(o.get("score", o.get("confidence", 1.0))))


def read_boxes(path, image_name: str, width: int, height: int) -> list[Detection]:
    """Detections for one image from JSON lines, YOLO txt or COCO JSON (see the module doc)."""
    p = Path(path)
    if not p.is_file():
        raise FileFormatError(f"{p}: no such detections file; check the path")
    text = p.read_text(errors="replace")
    suf = p.suffix.lower()
    out: list[Detection] = []
    if suf == ".txt":  # the training labels' reader: class ids, NaN and sizes checked

        return [Detection(tuple(r[1:]), COLOURS[int(r[0])])
                for r in read_yolo_labels(p, width, height, len(COLOURS))]
    if suf == ".json":
        try:
            coco = json.loads(text)
            cats = {c["id"]: c.get("name", str(c["id"])) for c in coco.get("categories", [])}
            ids = [im["id"] for im in coco["images"]
                   if Path(im["file_name"]).name == Path(image_name).name]
        except (ValueError, KeyError, TypeError) as exc:
            raise FileFormatError(f"{p}: not a COCO JSON file ({exc})") from None
        if not ids:
            raise FileFormatError(f"{p}: no COCO image named {Path(image_name).name}")
        for a in coco.get("annotations", []):
            if a.get("image_id") == ids[0] and not a.get("iscrowd", 0):
                d = _det_from_obj(a, str(p))
                out.append(Detection(d.box, str(cats.get(a.get("category_id"), "")),
                                     float(a.get("score", 1.0))))
        return out
    for i, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            o = json.loads(line)
        except ValueError:
            raise FileFormatError(f"{p}:{i}: not a JSON line") from None
        if not isinstance(o, dict):
            raise FileFormatError(f"{p}:{i}: expected a JSON object per line")
        if "detections" in o:  # one image per line, as 'shiplift detect' writes
            img = o.get("source", o.get("image", o.get("file", "")))
            if img and Path(str(img)).name != Path(image_name).name:
                continue
            out.extend(_det_from_obj(d, f"{p}:{i}") for d in o["detections"])
        else:
            img = o.get("image", "")
            if img and Path(str(img)).name != Path(image_name).name:
                continue
            out.append(_det_from_obj(o, f"{p}:{i}"))
    return out


# ---------------------------------------------------------------------- MCAP input
def _boxes_of(msg) -> tuple:
    """:class:`Detection`\\ s of a decoded ``vision_msgs/Detection2DArray``."""

    boxes, classes, scores = boxes_from_detections(msg)
    return tuple(Detection(tuple(map(float, b)), c, s) for b, c, s in zip(boxes, classes, scores))


def recorded_detections(src, topic: str | None = None) -> list:
    """(topic, stamp [s], (Detection, ...)) per image of a detections file or ``-`` (topic:
    the Detection2DArray's, or for JSON lines the image's), sniffed from its
    first bytes: MCAP (``Detection2DArray`` on ``topic``, or any topic but ``/bricks/...``) or
    the JSON lines of ``shiplift detect -o -`` (one image per line, matched by the image's
    header stamp ``stamp_ns``, else its log time ``t_ns``), so
    ``shiplift detect rec.mcap -o - | shiplift estimate-pose rec.mcap --detections -`` works."""

    f = open_input(src)
    name = "stdin" if is_stdio(src) else str(src)
    try:
        if f.peek(8)[:8].startswith(MCAP_MAGIC):
            return [(m.topic, stamp_to_s(m.msg.header.stamp), _boxes_of(m.msg))
                    for m in iter_mcap(src, stream=f)
                    if m.msgtype == "vision_msgs/Detection2DArray" and (
                        m.topic == topic if topic else not m.topic.startswith("/bricks/"))]
        out = []
        for i, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                o = json.loads(line)
            except ValueError:
                raise FileFormatError(f"{name}:{i}: neither MCAP nor JSON lines from "
                                      "'shiplift detect'") from None
            ns = o.get("stamp_ns", o.get("t_ns")) if isinstance(o, dict) else None
            if ns is None or "detections" not in o or (topic and o.get("topic") != topic):
                continue  # an image file's line, or another topic
            out.append((str(o.get("topic", "")), int(ns) * 1e-9,
                        tuple(_det_from_obj(d, f"{name}:{i}") for d in o["detections"])))
        return out
    finally:
        if not is_stdio(src):
            f.close()


def _recorded_in(path, topic: str | None) -> dict:
    """{topic: [(stamp [s], (Detection, ...)), ...]} of the Detection2DArray messages of a
    recording (``topic``, or any topic but this command's own ``/bricks/...``): one pass that
    decodes only those topics."""

    types = mcap_topics(str(path))
    want = [t for t, ty in types.items() if ty == "vision_msgs/Detection2DArray" and (
        t == topic if topic else not t.startswith("/bricks/"))]
    dets: dict = {}
    # none recorded: read everything once, so the warnings name the topics that were skipped
    # (a service-event channel may be where the user expected them)
    for m in iter_mcap(path, topics=want or None):
        if m.topic in want:
            dets.setdefault(m.topic, []).append((stamp_to_s(m.msg.header.stamp),
                                                 _boxes_of(m.msg)))
    return dets


def iter_mcap_frames(path, *, depth_scale: float = 0.001, map_frame: str = "map",
                     tolerance_s: float | None = None, color: str | None = None,
                     depth: str | None = None, info: str | None = None,
                     detections_topic: str | None = None, detections_path=None,
                     H_c_d=None) -> Iterator:
    """Frames of a recording: for every camera (:func:`shiplift_cli.io.find_cameras`, or the
    one ``color``/``depth``/``info`` select), each colour image with the depth of the nearest
    header stamp within ``tolerance_s`` (default: half the slower stream's period) and the
    detections of the same stamp, the camera_info and H_m_c from /tf.

    The frames come from the one RGB-D reader (:func:`shiplift_cli.io.rgbd.iter_rgbd`:
    streamed, unaligned depth registered with ``H_c_d`` or /tf_static). Detections are the
    ``vision_msgs/Detection2DArray`` messages of the camera's namespace (any topic but this
    command's own ``/bricks/...``, or ``detections_topic``) of the recording or of
    ``detections_path`` (:func:`recorded_detections`). A colour frame without a partner is
    skipped, and a ShipliftWarning per camera says how many and why. ``-`` (stdin) is spooled
    to a temporary file first (the reader finds the streams in the file's summary).
    """
    import contextlib
    import shutil
    import tempfile


    with contextlib.ExitStack() as stack:
        if is_stdio(path):
            tmp = stack.enter_context(tempfile.TemporaryDirectory())
            path = Path(tmp) / "stdin.mcap"
            with open(path, "wb") as f:
                shutil.copyfileobj(open_input("-"), f)
        if detections_path is not None:
            dets: dict = {}
            for topic, t, boxes in recorded_detections(detections_path, detections_topic):
                dets.setdefault(topic, []).append((t, boxes))
        else:
            dets = _recorded_in(path, detections_topic)
        if not dets:
            raise FileFormatError(f"{path}: no vision_msgs/Detection2DArray topic with "
                                  "detections; run 'shiplift detect' on it first")
        frames = iter_rgbd(path, color=color, depth=depth, info=info, depth_scale=depth_scale,
                           tol_s=tolerance_s, H_c_d=H_c_d, map_frame=map_frame)
        yield from _with_detections(path, frames, dets, tolerance_s)


def _with_detections(path, frames, dets: dict, tolerance_s: float | None):
    """The paired RGB-D frames with the detections of their camera's topic at the nearest stamp
    (``boxes``, ``classes``, ``scores`` set); the per-camera warning of what was skipped."""
    import warnings


    stamps = {t: np.array([x[0] for x in v]) for t, v in dets.items()}
    det_of: dict = {}
    tally: dict = {}   # camera -> [frames, no depth, no detections, nearest gap, tol, topic]
    for fr in frames:
        tt = tally.setdefault(fr.camera or fr.topic, [0, 0, 0, np.inf, None, fr.topic])
        tt[0] += 1
        if fr.error is not None:
            if fr.tol_s is not None:           # no depth partner within the tolerance
                tt[1] += 1
                tt[3] = min(tt[3], fr.gap_s if fr.gap_s is not None else np.inf)
                tt[4] = f"{fr.tol_s * 1e3:.0f}"
                continue
            raise FileFormatError(f"{path}: {fr.error}")
        if fr.topic not in det_of:
            det_of[fr.topic] = nearest_topic(dets, fr.topic)
            if det_of[fr.topic] is None:
                warnings.warn(f"{path}: no detections for camera {fr.camera}; skipped",
                              ShipliftWarning, stacklevel=3)
        topic = det_of[fr.topic]
        if topic is None:
            continue
        j = int(np.argmin(np.abs(stamps[topic] - fr.stamp_s)))
        tol = tolerance_s if tolerance_s is not None else 0.5 * _period_of(stamps[topic])
        if abs(stamps[topic][j] - fr.stamp_s) > tol:
            tt[2] += 1
            continue
        found = dets[topic][j][1]
        yield replace(fr, boxes=np.asarray([d.box for d in found], float).reshape(-1, 4),
                      classes=tuple(d.label for d in found),
                      scores=tuple(d.score for d in found))
    for cam, (n, no_depth, no_det, gap, tol_ms, _) in tally.items():
        if no_depth or no_det:
            why = []
            if no_depth:
                why.append(f"{no_depth} without depth within {tol_ms} ms (nearest "
                           f"{gap * 1e3:.0f} ms away; --sync-tolerance)")
            if no_det:
                why.append(f"{no_det} without detections")
            warnings.warn(f"{path}: camera {cam}: {n} colour frames, " + "; ".join(why) +
                          ": skipped", ShipliftWarning, stacklevel=3)


def _period_of(stamps) -> float:
    p = stream_period(stamps)
    return p if p is not None else 0.04


# ---------------------------------------------------------------------- outputs
def draw_axes(rgb, K, results, length: float = 0.04) -> np.ndarray:
    """A copy of rgb (H, W, 3) with each estimate's x (red), y (green), z (blue) axes and box."""
    import cv2

    img = np.ascontiguousarray(rgb[..., ::-1]).copy()  # BGR for OpenCV drawing
    K = np.asarray(K, dtype=float)
    for r in results:
        x0, y0, x1, y1 = (int(round(v)) for v in r.box)
        if not r.ok:
            cv2.rectangle(img, (x0, y0), (x1, y1), (128, 128, 128), 1)
            cv2.putText(img, r.reason, (x0, max(10, y0 - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                        (128, 128, 128), 1, cv2.LINE_AA)
            continue
        pts = r.H_c_b @ np.array([[0, 0, 0, 1], [length, 0, 0, 1], [0, length, 0, 1],
                                  [0, 0, length, 1]], dtype=float).T
        if np.any(pts[2] <= 0):
            continue
        uv = (K @ (pts[:3] / pts[2]))[:2].T
        o = tuple(int(round(v)) for v in uv[0])
        for k, col in zip(range(1, 4), ((0, 0, 255), (0, 200, 0), (255, 0, 0))):
            cv2.line(img, o, tuple(int(round(v)) for v in uv[k]), col, 2, cv2.LINE_AA)
        cv2.rectangle(img, (x0, y0), (x1, y1), (255, 255, 255), 1)
        cv2.putText(img, f"{r.colour} {r.confidence:.2f}", (x0, max(10, y0 - 3)),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return img[..., ::-1].copy()


def write_results(writer, t: float, frame_id: str, results, *, map_frame: str = "map",
                  topic: str = "/bricks") -> None:
    """Write one frame's estimates: PoseArray, /tf and a Detection2DArray with colour/confidence.

    PoseArray and /tf are in the map when every estimate has ``H_m_b`` (the frame id is
    ``map_frame``), else in the camera frame ``frame_id``; the Detection2DArray (pixel boxes) is
    always in ``frame_id``, each hypothesis carrying H_c_b.
    """

    good = [r for r in results if r.ok]
    in_map = bool(good) and all(r.H_m_b is not None for r in good)
    parent = map_frame if in_map else frame_id
    Hs = [r.H_m_b if in_map else r.H_c_b for r in good]
    writer.write(f"{topic}/poses", "geometry_msgs/PoseArray",
                 pose_array_msg(t, parent, np.array(Hs).reshape(-1, 4, 4)), t)
    if good:
        writer.write("/tf", "tf2_msgs/TFMessage",
                     tf_msg(t, [(parent, f"brick_{i}_{r.colour}", H)
                                for i, (r, H) in enumerate(zip(good, Hs))]), t)
    dets = []  # pixel boxes: in the camera's optical frame, with the pose in it (H_c_b)
    for i, r in enumerate(good):
        x0, y0, x1, y1 = r.box
        dets.append({
            "header": header(t, frame_id),
            "results": [{"hypothesis": {"class_id": r.colour, "score": float(r.confidence)},
                         "pose": {"pose": pose_msg(r.H_c_b), "covariance": [0.0] * 36}}],
            "bbox": {"center": {"position": {"x": (x0 + x1) / 2, "y": (y0 + y1) / 2},
                                "theta": 0.0},
                     "size_x": x1 - x0, "size_y": y1 - y0},
            "id": f"brick_{i}_{r.colour}",
        })
    writer.write(f"{topic}/detections", "vision_msgs/Detection2DArray",
                 {"header": header(t, frame_id), "detections": dets}, t)
