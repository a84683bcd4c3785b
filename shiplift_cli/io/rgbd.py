"""RGB-D frames of a RealSense-style recording: colour, depth, intrinsics, detections.

Pose estimation needs, per colour frame, the depth image taken with it in the colour camera's
pixels, the colour camera's K and (for ``estimate-pose``) the boxes that ``shiplift detect``
recorded for it. The streams are matched by ``header.stamp`` in one pass over the file: a colour
frame is paired with the depth frame nearest in time within ``tol_s`` (default: half the slower
stream's period, from their first stamps) and with the ``Detection2DArray`` of the same stamp
(nearest within ``tol_s``), using the latest ``CameraInfo``. Depth that is not aligned to colour
(its own camera_info: realsense-ros ``depth/image_rect_raw``, the SDK's ``Depth_0``) is
registered into the colour camera (:func:`depth_registrar`: the extrinsic from /tf_static, or
``H_c_d``). Only a few frames are buffered, so recordings of any
length stream. A colour frame without a partner is yielded with ``error``
set (a per-frame failure); a recording without one of the needed topics raises
:class:`~shiplift_cli.errors.FileFormatError`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileFormatError
from ._image import camera_info_from_msg, depth_m, image_from_msg
from ._mcap import McapContents, RosTime, iter_mcap
from ._streams import find_cameras, image_encodings, nearest_topic
from ._summary import damage_reason, mcap_topics
from ._tf import tf_between, tf_entries
from .register import register_depth

__all__ = ["RgbdFrame", "iter_rgbd", "pick_rgbd_topics", "boxes_from_detections",
           "depth_registrar", "sync_tolerance", "stream_period"]

DETECTION_TYPE = "vision_msgs/Detection2DArray"
INFO_TYPE = "sensor_msgs/CameraInfo"


@dataclass(frozen=True)
class RgbdFrame:
    """One colour frame, with what pose estimation needs where the input has it: the one frame
    type of every reader (recordings, image files and folders, the live camera).

    color_bgr : (H, W, 3) uint8; depth_m : (H, W) float32 z-depth [m] (0 = no return), None for
    a colour-only input; K : (3, 3) intrinsics [px] or None; t_s : log time [s] (an image
    folder: the index); boxes : (N, 4) x0 y0 x1 y1 [px] recorded detections (None when not
    asked for); classes, scores : per box; error : why the frame cannot be used.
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
    stamp_s: float = 0.0                  # the colour image's header stamp [s] (a RosTime: exact)
    frame_id: str = ""                    # its optical frame
    D: np.ndarray | None = None           # the colour camera's distortion coefficients
    camera: str = ""                      # the camera's namespace
    H_m_c: np.ndarray | None = None       # camera pose in map_frame from /tf, when asked for
    gap_s: float | None = None            # no depth partner: the nearest depth's distance [s]
    tol_s: float | None = None            # ... and the tolerance it was outside of [s]
    source: Path | None = None            # the input it came from (colour-only readers)
    t_ns: int | None = None               # its exact log time [ns] (recordings, live)
    encoding: str = ""                    # the image's encoding (rgb8, jpeg, png, ...)


def pick_rgbd_topics(topics: dict, color: str | None, depth: str | None, detections: bool,
                     encodings: dict | None = None, info: str | None = None) -> list:
    """[(colour, depth, camera_info, detections or None, depth camera_info of unaligned depth
    or None, camera name), ...] for every camera with depth
    (:func:`shiplift_cli.io.find_cameras`), or FileFormatError naming what is missing."""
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


def stream_period(stamps) -> float | None:
    """Median step of a stream's stamps [s] (None with fewer than two distinct ones)."""
    d = np.diff(np.sort(np.asarray(stamps, dtype=float)))
    d = d[d > 0]
    return float(np.median(d)) if d.size else None


def sync_tolerance(*streams, fallback: float = 0.02) -> float:
    """Default pairing tolerance [s]: half the period of the slower stream (median stamp
    step), ``fallback`` when no stream has two stamps."""
    periods = [p for p in map(stream_period, streams) if p is not None]
    return 0.5 * max(periods) if periods else fallback


def depth_registrar(H_c_d=None):
    """``register(depth_m, depth CameraInfo, colour CameraInfo, tf, depth frame, colour frame)``:
    depth into the colour camera (:func:`shiplift_cli.io.register.register_depth`) with the
    depth-to-colour extrinsic ``H_c_d`` (4, 4), or when None the one /tf (/tf_static) holds
    between the two cameras' frames."""

    def register(depth, di, ci, tf, depth_frame, colour_frame):
        H = H_c_d if H_c_d is not None else tf_between(tf, colour_frame, depth_frame)
        if H is None:
            raise FileFormatError(f"depth in {depth_frame!r} is not aligned to colour in "
                                  f"{colour_frame!r} and /tf does not connect the two; pass "
                                  "--depth-to-color x,y,z,roll,pitch,yaw")
        return register_depth(depth, di.K, ci.K, H, (ci.width, ci.height))

    return register


def iter_rgbd(path, *, color: str | None = None, depth: str | None = None,
              info: str | None = None, detections: bool = False,
              depth_scale: float = 0.001, tol_s: float | None = None, H_c_d=None,
              map_frame: str | None = None, max_pending: int = 64) -> Iterator[RgbdFrame]:
    """Stream the RGB-D frames of an MCAP recording (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The recording (a file: its summary says which streams it has).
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
        colour and depth streams (:func:`sync_tolerance` of their first stamps).
    H_c_d : (4, 4) array or None
        Pose of an unaligned depth camera in the colour camera; None: from /tf (/tf_static).
    map_frame : str or None
        Also give each frame ``H_m_c``, the camera's pose in this frame from /tf as it was
        when the frame was paired (None where /tf does not connect them).
    """
    if Path(path).is_dir():
        raise FileFormatError("RGB-D input must be an MCAP recording (colour, aligned depth, "
                              "camera_info), not an image folder")
    path = str(path)
    topics = mcap_topics(path)
    index = [0]
    for cam in pick_rgbd_topics(topics, color, depth, detections, image_encodings(path), info):
        pairing = _Pairing(topics, cam, depth_scale, tol_s, depth_registrar(H_c_d), map_frame,
                           index)
        yield from pairing.run(path, max_pending)


def _aligned(di, ci) -> bool:
    return di.width == ci.width and di.height == ci.height and np.allclose(di.K, ci.K)


class _Pairing:
    """The frames of one camera (see :func:`iter_rgbd`): colour frames wait in ``pending``
    until depth (and detections) up to their stamp plus the tolerance have arrived, then are
    paired with the nearest; ``index`` counts on across cameras."""

    def __init__(self, topics, cam, depth_scale, tol_s, register, map_frame, index):
        self.col, self.dep, self.info, self.det, self.dinfo, self.name = cam
        self.topics, self.depth_scale, self.register = topics, depth_scale, register
        self.map_frame, self.index = map_frame, index
        self.tf_topics = [t for t, ty in topics.items() if ty == "tf2_msgs/TFMessage"]
        self.tf: dict = {}                # child -> (parent, H_parent_child), as /tf came
        self.tol = None if tol_s is None else int(round(tol_s * 1e9))
        self.first = {"colour": [], "depth": []}  # the first stamps, for the default tolerance
        self.ci = self.di = None                  # latest colour / depth CameraInfo
        self.pending: deque = deque()  # (stamp_ns, log_time_ns, msg, CameraInfo at arrival)
        self.depths: deque = deque()   # (stamp_ns, msg)
        self.dets: deque = deque()     # (stamp_ns, msg)
        self.dropped_depth = None      # stamp of the newest depth frame let go (for the gap)
        self.seen = {"depth": -1, "det": -1}

    def tolerance(self, final: bool) -> int | None:
        if self.tol is None and (final or min(map(len, self.first.values())) >= 6):
            self.tol = int(round(sync_tolerance(*(np.array(v) * 1e-9 for v in
                                                  self.first.values())) * 1e9))
        return self.tol

    def run(self, path: str, max_pending: int) -> Iterator[RgbdFrame]:
        contents = McapContents({}, {})
        want = [t for t in (self.col, self.dep, self.info, self.det, self.dinfo) if t] + (
            self.tf_topics if self.dinfo or self.map_frame else [])
        for m in iter_mcap(path, topics=want, contents=contents):
            self.take(m)
            yield from self.ready(False, max_pending)
        if contents.damaged_at is not None:
            raise FileFormatError(f"{damage_reason(path, contents.damaged_at)} "
                                  f"({self.index[0]} frames before it not used)")
        yield from self.ready(True, max_pending)

    def take(self, m) -> None:
        """File one message where it belongs."""
        if m.topic == self.info:
            self.ci = camera_info_from_msg(m.msg)
            return
        if m.topic == self.dinfo:
            self.di = camera_info_from_msg(m.msg)
            return
        if m.topic in self.tf_topics:
            self.tf.update(tf_entries(m.msg))
            return
        stamp = _ns(m.msg.header.stamp)
        if m.topic == self.col:
            self.pending.append((stamp, m.log_time_ns, m.msg, self.ci))
            if len(self.first["colour"]) < 8:
                self.first["colour"].append(stamp)
        elif m.topic == self.dep:
            self.depths.append((stamp, m.msg))
            self.seen["depth"] = max(self.seen["depth"], stamp)
            if len(self.first["depth"]) < 8:
                self.first["depth"].append(stamp)
        elif m.topic == self.det:
            self.dets.append((stamp, m.msg))
            self.seen["det"] = max(self.seen["det"], stamp)
        if not self.pending:  # nothing waits: keep only the newest partners
            while len(self.depths) > 4:
                self.dropped_depth = self.depths.popleft()[0]
            while len(self.dets) > 4:
                self.dets.popleft()

    def ready(self, final: bool, max_pending: int) -> Iterator[RgbdFrame]:
        """The waiting colour frames whose partners can no longer come (all of them at the
        end, or the oldest when too many wait), each paired; old partners dropped."""
        pending = self.pending
        while pending:
            s = pending[0][0]
            tol = self.tolerance(final or len(pending) > max_pending)
            waiting = tol is None or self.seen["depth"] < s + tol or (
                self.det is not None and self.seen["det"] < s + tol)
            if waiting and not final and len(pending) <= max_pending:
                return
            tol = self.tolerance(True)
            yield self.emit(pending.popleft(), tol)
            head = pending[0][0] if pending else s
            while len(self.depths) > 1 and self.depths[0][0] < head - tol:
                self.dropped_depth = self.depths.popleft()[0]
            while len(self.dets) > 1 and self.dets[0][0] < head - tol:
                self.dets.popleft()

    def emit(self, entry, tol: int) -> RgbdFrame:
        """One colour frame with its depth (registered when unaligned) and detections."""
        stamp, log_ns, cmsg, ci = entry
        ci = self.ci if ci is None else ci  # a camera_info that came after the frame
        col, k = self.col, None if ci is None else ci.K
        i = self.index[0]
        self.index[0] += 1
        t = log_ns * 1e-9

        def bad(why: str, **kw) -> RgbdFrame:
            return RgbdFrame(i, t, col, None, None, k, error=why, **kw)

        try:
            bgr, _ = image_from_msg(cmsg, self.topics[col])
        except ValueError as exc:
            return bad(f"{col} frame {i}: {exc}")
        if bgr.ndim != 3:
            return bad(f"{col} frame {i}: not a colour image")
        if k is None:
            return bad(f"frame {i}: no camera_info yet")
        pair = _nearest(self.depths, stamp, tol)
        if pair is None:
            seen = [s_ for s_, _ in self.depths] + (
                [] if self.dropped_depth is None else [self.dropped_depth])
            gap = min((abs(s_ - stamp) for s_ in seen), default=None)
            return bad(f"frame {i}: no depth frame within {tol * 1e-6:.0f} ms" +
                       ("" if gap is None else f" (nearest {gap * 1e-6:.0f} ms away)") +
                       "; --sync-tolerance", camera=self.name,
                       gap_s=None if gap is None else gap * 1e-9, tol_s=tol * 1e-9)
        try:
            dm = self.depth_of(pair[1], ci, cmsg)
        except ValueError as exc:
            return bad(f"{self.dep} frame {i}: {exc}")
        if dm.shape[:2] != bgr.shape[:2]:
            return bad(f"frame {i}: depth {dm.shape[:2]} is not aligned to colour "
                       f"{bgr.shape[:2]} and {self.dep} has no camera_info to register it with")
        fid = str(cmsg.header.frame_id)
        more = {"stamp_s": RosTime(stamp), "frame_id": fid, "camera": self.name,
                "D": ci.D if ci.D is not None and ci.D.size in (4, 5, 8, 12, 14) else None,
                "H_m_c": tf_between(self.tf, self.map_frame, fid)
                if self.map_frame and self.tf else None}
        if self.det is None:
            return RgbdFrame(i, t, col, bgr, dm, k, **more)
        dpair = _nearest(self.dets, stamp, tol)
        if dpair is None:
            return bad(f"frame {i}: no recorded detections")
        return RgbdFrame(i, t, col, bgr, dm, k, *boxes_from_detections(dpair[1]), **more)

    def depth_of(self, dmsg, ci, cmsg) -> np.ndarray:
        """Depth [m] float32 of a depth message, registered into the colour camera when its
        camera_info says it is not aligned (raises naming the fix if no extrinsic)."""
        dimg, _ = image_from_msg(dmsg, self.topics[self.dep])
        dm = depth_m(dimg, self.depth_scale)
        di = self.di
        if di is not None and not _aligned(di, ci):
            dm = self.register(dm, di, ci, self.tf, di.frame_id or str(dmsg.header.frame_id),
                               ci.frame_id or str(cmsg.header.frame_id)).astype(np.float32)
        return dm
