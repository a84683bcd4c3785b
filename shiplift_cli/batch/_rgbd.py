"""RGB-D frames of a RealSense-style recording: colour, depth, intrinsics, detections.

Pose estimation needs, per colour frame, the depth image taken with it in the colour camera's
pixels, the colour camera's K and (for ``estimate-pose``) the boxes that ``shiplift detect``
recorded for it. The streams are matched by ``header.stamp`` in one pass over the file: a colour
frame is paired with the depth frame nearest in time within ``tol_s`` (default: half the slower
stream's period, from their first stamps) and with the ``Detection2DArray`` of the same stamp
(nearest within ``tol_s``), using the latest ``CameraInfo``. Depth that is not aligned to colour
(its own camera_info: realsense-ros ``depth/image_rect_raw``, the SDK's ``Depth_0``) is
registered into the colour camera (:func:`shiplift_cli.vision.pose_io.depth_registrar`: the
extrinsic from /tf_static, or ``H_c_d``). Only a few frames are buffered, so recordings of any
length stream. A colour frame without a partner is yielded with ``error``
set (a per-frame failure); a recording without one of the needed topics raises
:class:`~shiplift_cli.errors.FileFormatError`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import FileFormatError
from ._frames import damage_reason, image_from_msg, mcap_topics
from ._inputs import InputItem

__all__ = ["RgbdFrame", "iter_rgbd", "pick_rgbd_topics", "boxes_from_detections"]

DETECTION_TYPE = "vision_msgs/Detection2DArray"
INFO_TYPE = "sensor_msgs/CameraInfo"


@dataclass(frozen=True)
class RgbdFrame:
    """One colour frame with what pose estimation needs.

    color_bgr : (H, W, 3) uint8; depth_m : (H, W) float32 z-depth [m] (0 = no return);
    K : (3, 3) intrinsics [px]; boxes : (N, 4) x0 y0 x1 y1 [px] recorded detections (None when
    not asked for); classes, scores : per box; error : why the frame cannot be used.
    """

    index: int
    t_s: float
    topic: str
    color_bgr: np.ndarray | None
    depth_m: np.ndarray | None
    K: np.ndarray | None
    boxes: np.ndarray | None = None
    classes: tuple[str, ...] = ()
    scores: tuple[float, ...] = ()
    error: str | None = None
    stamp_s: float = 0.0                  # the colour image's header stamp [s]
    frame_id: str = ""                    # its optical frame
    D: np.ndarray | None = None           # the colour camera's distortion coefficients
    camera: str = ""                      # the camera's namespace
    H_m_c: np.ndarray | None = None       # camera pose in map_frame from /tf, when asked for
    gap_s: float | None = None            # no depth partner: the nearest depth's distance [s]
    tol_s: float | None = None            # ... and the tolerance it was outside of [s]


def pick_rgbd_topics(topics: dict, color: str | None, depth: str | None, detections: bool,
                     encodings: dict | None = None, info: str | None = None) -> list:
    """[(colour, depth, camera_info, detections or None, depth camera_info of unaligned depth
    or None, camera name), ...] for every camera with depth
    (:func:`shiplift_cli.io.find_cameras`), or FileFormatError naming what is missing."""
    from ..io import find_cameras, nearest_topic

    cams = find_cameras(topics, encodings, color=color, depth=depth, info=info)
    if not cams:
        raise FileFormatError("no colour image topic" + (f" ending with {color!r}" if color else "")
                              + f"; topics: {', '.join(sorted(topics)[:6]) or 'none'}")
    with_depth = [c for c in cams if c.depth is not None]
    if not with_depth:
        raise FileFormatError(f"no aligned depth topic for {', '.join(c.color for c in cams)}"
                              + (f" ending with {depth!r}" if depth else "")
                              + " (an image in 16UC1, mono16 or 32FC1); pass --depth-topic")
    out = []
    dets = [t for t, ty in topics.items() if ty == DETECTION_TYPE and not t.startswith("/bricks/")]
    for c in with_depth:
        if c.color_info is None:
            raise FileFormatError(f"no sensor_msgs/CameraInfo topic for {c.color}'s K; pass "
                                  "--info-topic")
        det = None
        if detections:
            det = nearest_topic(dets, c.color)
            if det is None:
                raise FileFormatError("no vision_msgs/Detection2DArray topic for "
                                      f"{c.color}: record detections first (shiplift detect) "
                                      "or run 'shiplift batch pipeline'")
        # unaligned depth keeps its own camera_info: frames whose K differs are refused
        out.append((c.color, c.depth, c.color_info, det, None if c.aligned else c.depth_info,
                    c.name))
    return out


def boxes_from_detections(msg) -> tuple[np.ndarray, tuple[str, ...], tuple[float, ...]]:
    """(N, 4) x0 y0 x1 y1 boxes, class ids and scores of a decoded ``Detection2DArray``."""
    boxes, classes, scores = [], [], []
    for d in msg.detections:
        cx, cy = d.bbox.center.position.x, d.bbox.center.position.y
        w, h = d.bbox.size_x, d.bbox.size_y
        boxes.append((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
        hyp = d.results[0].hypothesis if d.results else None
        classes.append(str(hyp.class_id) if hyp else "")
        scores.append(float(hyp.score) if hyp else 0.0)
    return np.asarray(boxes, float).reshape(-1, 4), tuple(classes), tuple(scores)


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _nearest(buf, t: int, tol: int):
    best = None
    for s, v in buf:
        if abs(s - t) <= tol and (best is None or abs(s - t) < abs(best[0] - t)):
            best = (s, v)
    return best


def iter_rgbd(item: InputItem, *, color: str | None = None, depth: str | None = None,
              info: str | None = None, detections: bool = False,
              depth_scale: float = 0.001, tol_s: float | None = None, H_c_d=None,
              map_frame: str | None = None, max_pending: int = 64) -> Iterator[RgbdFrame]:
    """Stream the RGB-D frames of an MCAP recording (see the module docstring).

    Parameters
    ----------
    color, depth, info : str
        Topics (or their trailing segments) of the colour image, the aligned depth and the
        colour camera_info; default: every camera of the file
        (:func:`shiplift_cli.io.find_cameras`), one after the other.
    detections : bool
        Also pair each frame with the boxes of a recorded ``Detection2DArray`` topic.
    depth_scale : float
        Metres per unit of an integer depth image (RealSense 16UC1: 0.001) [m]; 32FC1 is
        already in metres.
    tol_s : float or None
        Largest stamp difference for a pair [s]; None: half the period of the slower of the
        colour and depth streams (:func:`shiplift_cli.vision.pose_io.sync_tolerance` of their
        first stamps).
    H_c_d : (4, 4) array or None
        Pose of an unaligned depth camera in the colour camera; None: from /tf (/tf_static).
    map_frame : str or None
        Also give each frame ``H_m_c``, the camera's pose in this frame from /tf as it was
        when the frame was paired (None where /tf does not connect them).
    """
    if item.kind != "mcap":
        raise FileFormatError("RGB-D input must be an MCAP recording (colour, aligned depth, "
                              "camera_info), not an image folder")
    from ..io import image_encodings

    topics = mcap_topics(item.path)
    index = [0]
    for cam in pick_rgbd_topics(topics, color, depth, detections, image_encodings(item.path),
                                info):
        yield from _iter_camera(item, topics, cam, depth_scale, tol_s, H_c_d, map_frame,
                                max_pending, index)


def _aligned(di, ci) -> bool:
    return di.width == ci.width and di.height == ci.height and np.allclose(di.K, ci.K)


def _iter_camera(item, topics, cam, depth_scale, tol_s, H_c_d, map_frame, max_pending, index):
    """The frames of one camera (see :func:`iter_rgbd`); ``index`` counts on across cameras."""
    from ..io import McapContents, camera_info_from_msg, iter_mcap
    from ..vision.pose_io import depth_registrar, lookup_tf, sync_tolerance, tf_entries

    col, dep, info, det, dinfo, name = cam
    tf_topics = [t for t, ty in topics.items() if ty == "tf2_msgs/TFMessage"]
    tf: dict = {}                       # child -> (parent, H_parent_child), as /tf came
    register = depth_registrar(H_c_d)
    tol_box = [None if tol_s is None else int(round(tol_s * 1e9))]
    first = {"colour": [], "depth": []}  # the first stamps, for the default tolerance
    info_d = [None]
    pending: deque = deque()  # (stamp_ns, log_time_ns, msg, CameraInfo at arrival)
    depths: deque = deque()   # (stamp_ns, msg)
    dets: deque = deque()     # (stamp_ns, msg)
    seen = {"depth": -1, "det": -1}
    ci_now = None

    def tolerance(final: bool) -> int | None:
        if tol_box[0] is None and (final or min(map(len, first.values())) >= 6):
            tol_box[0] = int(round(sync_tolerance(*(np.array(v) * 1e-9 for v in
                                                    first.values())) * 1e9))
        return tol_box[0]

    def emit(entry) -> RgbdFrame:
        stamp, log_ns, cmsg, ci = entry
        ci = ci_now if ci is None else ci  # a camera_info that came after the frame, same stamp
        k = None if ci is None else ci.K
        tol = tolerance(True)
        i = index[0]
        index[0] += 1
        t = log_ns * 1e-9
        try:
            bgr, _ = image_from_msg(cmsg, topics[col])
        except ValueError as exc:
            return RgbdFrame(i, t, col, None, None, k, error=f"{col} frame {i}: {exc}")
        if bgr.ndim != 3:
            return RgbdFrame(i, t, col, None, None, k, error=f"{col} frame {i}: not a colour image")
        if k is None:
            return RgbdFrame(i, t, col, None, None, None, error=f"frame {i}: no camera_info yet")
        pair = _nearest(depths, stamp, tol)
        if pair is None:
            gap = min((abs(s_ - stamp) for s_, _ in depths), default=None)
            return RgbdFrame(i, t, col, None, None, k, error=f"frame {i}: no depth frame within "
                             f"{tol * 1e-6:.0f} ms" + ("" if gap is None else
                                                       f" (nearest {gap * 1e-6:.0f} ms away)") +
                             "; --sync-tolerance", camera=name,
                             gap_s=None if gap is None else gap * 1e-9, tol_s=tol * 1e-9)
        try:
            dimg, _ = image_from_msg(pair[1], topics[dep])
        except ValueError as exc:
            return RgbdFrame(i, t, col, None, None, k, error=f"{dep} frame {i}: {exc}")
        dm = dimg.astype(np.float32) if dimg.dtype == np.float32 else \
            dimg.astype(np.float32) * np.float32(depth_scale)
        di = info_d[0]
        if di is not None and not _aligned(di, ci):   # raises naming the fix if no extrinsic
            dm = register(dm, di, ci, tf, di.frame_id or str(pair[1].header.frame_id),
                          ci.frame_id or str(cmsg.header.frame_id)).astype(np.float32)
        if dm.shape[:2] != bgr.shape[:2]:
            return RgbdFrame(i, t, col, None, None, k, error=f"frame {i}: depth {dm.shape[:2]} "
                             f"is not aligned to colour {bgr.shape[:2]} and {dep} has no "
                             "camera_info to register it with")
        fid = str(cmsg.header.frame_id)
        more = {"stamp_s": stamp * 1e-9, "frame_id": fid, "camera": name,
                "D": ci.D if ci.D is not None and ci.D.size in (4, 5, 8, 12, 14) else None,
                "H_m_c": lookup_tf(tf, map_frame, fid) if map_frame and tf else None}
        if det is None:
            return RgbdFrame(i, t, col, bgr, dm, k, **more)
        dpair = _nearest(dets, stamp, tol)
        if dpair is None:
            return RgbdFrame(i, t, col, None, None, k, error=f"frame {i}: no recorded detections")
        boxes, classes, scores = boxes_from_detections(dpair[1])
        return RgbdFrame(i, t, col, bgr, dm, k, boxes, classes, scores, **more)

    def ready(final: bool) -> Iterator[RgbdFrame]:
        while pending:
            s = pending[0][0]
            tol = tolerance(final or len(pending) > max_pending)
            waiting = tol is None or seen["depth"] < s + tol or (
                det is not None and seen["det"] < s + tol)
            if waiting and not final and len(pending) <= max_pending:
                return
            tol = tolerance(True)
            yield emit(pending.popleft())
            head = pending[0][0] if pending else s
            while len(depths) > 1 and depths[0][0] < head - tol:
                depths.popleft()
            while len(dets) > 1 and dets[0][0] < head - tol:
                dets.popleft()

    contents = McapContents({}, {})
    want = [t for t in (col, dep, info, det, dinfo) if t] + (
        tf_topics if dinfo or map_frame else [])
    for m in iter_mcap(item.path, topics=want, contents=contents):
        if m.topic == info:
            ci_now = camera_info_from_msg(m.msg)
            continue
        if m.topic == dinfo:
            info_d[0] = camera_info_from_msg(m.msg)
            continue
        if m.topic in tf_topics:
            tf.update(tf_entries(m.msg))
            continue
        stamp = _ns(m.msg.header.stamp)
        if m.topic == col:
            pending.append((stamp, m.log_time_ns, m.msg, ci_now))
            if len(first["colour"]) < 8:
                first["colour"].append(stamp)
        elif m.topic == dep:
            depths.append((stamp, m.msg))
            seen["depth"] = max(seen["depth"], stamp)
            if len(first["depth"]) < 8:
                first["depth"].append(stamp)
        elif m.topic == det:
            dets.append((stamp, m.msg))
            seen["det"] = max(seen["det"], stamp)
        if not pending:  # nothing waits: keep only the newest partners
            while len(depths) > 4:
                depths.popleft()
            while len(dets) > 4:
                dets.popleft()
        yield from ready(False)
    if contents.damaged_at is not None:
        raise FileFormatError(f"{damage_reason(item.path, contents.damaged_at)} "
                              f"({index[0]} frames before it not used)")
    yield from ready(True)
