"""The RealSense camera's twin: :class:`SimRealsense` streams as
:class:`~shiplift_cli.hw.realsense.device.RealsenseSource` does (rgb8 colour, z16 depth aligned
to it in the L515's 0.25 mm units, colour intrinsics, the device's name and serial), from a
scene the dataset renderer draws (paper IV-A): bricks on a floor seen from the recipe's camera
poses. The serial ``sim`` (``sim:SEED`` for another scene) picks it wherever a live camera is
read: ``record``, ``detect --live``, ``estimate-pose --live`` (:func:`camera_source`).

One scene is drawn per stream; each frame renders it again with fresh sensor noise, paced on
the wall clock at the frame rate. A frame that renders late is stamped when it was captured and
the frame number counts the periods passed, as a camera that drops frames numbers them. The
depth is rendered in the colour camera, so it is aligned already and the colour-to-depth
extrinsics are the identity (a real L515's are a few millimetres; this twin has no depth
camera of its own).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterator

import numpy as np

from ...errors import DeviceError, InputError
from ...spatial import H_inv
from ...vision import CameraModel, load_camera, load_recipe, render
from ...vision.synth.scene import sample_scene
from .device import RealsenseSource  # pyrealsense2 is loaded when a camera starts
from .ros import CameraFrame, CameraStatic, Intrinsics

__all__ = ["SimRealsense", "camera_source", "parse_sim_serial", "DEPTH_SCALE"]

#: Metres per depth unit, as an L515 reports it (``get_depth_scale``).
DEPTH_SCALE = 0.00025
DEVICE = "Intel RealSense L515 (simulated)"
MAX_DRAWS = 20  # scenes drawn at most for one with a brick at least half in view


def _camera(width: int, height: int):
    """The shipped colour camera at ``width`` px (its horizontal field of view), cropped or
    extended to ``height`` about the image centre: any stream size works, as a sensor mode."""
    base = load_camera()
    s = width / base.width
    K = base.K.copy()
    K[:2] *= s
    K[:2, 2] += 0.5 * s - 0.5  # pixel centres at integer coordinates
    K[1, 2] += (height - base.height * s) / 2
    return CameraModel(width, height, K, base.D, base.distortion_model, base.name)


def parse_sim_serial(serial: str | None) -> int | None:
    """The scene seed of a twin's serial (``sim`` -> 0, ``sim:7`` -> 7), or None for a real
    camera's serial. Raises InputError for a ``sim:`` that is not a seed >= 0."""
    if serial is None or not (serial == "sim" or serial.startswith("sim:")):
        return None
    _, _, seed = serial.partition(":")
    if not seed:
        return 0
    try:
        s = int(seed)
    except ValueError:
        s = -1
    if s < 0:
        raise InputError(f"--serial {serial}: give sim or sim:SEED with a whole SEED >= 0 "
                         "(the simulated camera's scene)")
    return s


def camera_source(width: int, height: int, fps: int, serial: str | None):
    """The live camera for ``serial``: the twin for ``sim``/``sim:SEED``, else the RealSense
    camera (that serial, or the only one connected)."""
    seed = parse_sim_serial(serial)
    if seed is not None:
        return SimRealsense(width, height, fps, seed=seed)
    return RealsenseSource(width, height, fps, serial)


class SimRealsense:
    """A simulated RealSense camera (a context manager, the interface of
    :class:`~shiplift_cli.hw.realsense.device.RealsenseSource`).

    Parameters
    ----------
    width, height, fps : int  Colour stream [px], [Hz]: the shipped camera's horizontal field
        of view at any size (640x480 is the shipped camera itself).
    seed : int  The scene (bricks, floor, lamp, camera pose, sensor) drawn from the recipe.
    recipe : path, optional  A dataset recipe (``datasets/bricks.yaml`` by default).
    clock, sleep : the wall clock [s] and its sleep (tests pass their own).
    """

    def __init__(self, width: int = 640, height: int = 480, fps: int = 30, *, seed: int = 0,
                 recipe=None, clock=time.time, sleep=time.sleep):
        if width <= 0 or height <= 0 or fps <= 0:
            raise InputError(f"stream size and rate must be > 0, got {width}x{height}@{fps}")
        self.width, self.height, self.fps = int(width), int(height), int(fps)
        self.seed, self.recipe_path = int(seed), recipe
        self.clock, self.sleep = clock, sleep
        self.depth_scale = DEPTH_SCALE
        self.intrinsics: Intrinsics | None = None
        self.static = CameraStatic(device=DEVICE, serial=f"sim:{self.seed}")
        self._view = None

    def __enter__(self) -> SimRealsense:
        cam = _camera(self.width, self.height)
        rng = np.random.default_rng(self.seed)
        recipe = load_recipe(self.recipe_path)
        for _ in range(MAX_DRAWS):  # a scene with a brick in view: the camera looks at the load
            scene, H_w_c, csens, dsens = sample_scene(recipe, cam, rng)
            csens = dataclasses.replace(csens, jpeg_quality=0)  # a camera streams raw rgb8
            views = render(scene, cam, H_w_c, rng, csens, dsens).objects
            if any(v.kind == "brick" and v.visible_fraction >= 0.5 for v in views):
                break
        K, D = cam.K, cam.D[:5]
        self.intrinsics = Intrinsics(cam.width, cam.height, float(K[0, 0]), float(K[1, 1]),
                                     float(K[0, 2]), float(K[1, 2]), "brown_conrady",
                                     tuple(float(c) for c in np.pad(D, (0, 5 - D.size))))
        self._view = (scene, cam, H_w_c, csens, dsens, rng)
        return self

    def __exit__(self, *exc) -> None:
        self._view = None

    def bricks(self) -> list[tuple[str, np.ndarray]]:
        """The truth a real camera cannot give: (colour, H_c_b) of every brick of the scene,
        in the colour optical frame."""
        scene, _, H_w_c, *_ = self._view
        H_c_w = H_inv(H_w_c)
        return [(o.color, H_c_w @ o.H_w_o) for o in scene.objects if o.kind == "brick"]

    def _capture(self, k: int, t: float) -> CameraFrame:
        scene, cam, H_w_c, csens, dsens, rng = self._view
        f = render(scene, cam, H_w_c, rng, csens, dsens)
        units = np.minimum(f.depth_mm.astype(np.uint32) * round(1e-3 / DEPTH_SCALE), 65535)
        return CameraFrame(t, f.rgb, units.astype(np.uint16), DEPTH_SCALE, self.intrinsics, k)

    def frames(self, count: int | None = None, duration: float | None = None
               ) -> Iterator[CameraFrame]:
        """Yield frames until ``count`` frames or those captured within ``duration`` [s] (or
        forever), one per frame period at most."""
        if self._view is None:
            raise DeviceError("the camera is not started; use SimRealsense as a context")
        period = 1.0 / self.fps
        t0 = self.clock()
        n, k = 0, 0
        while (count is None or n < count) and (duration is None or k * period < duration):
            wait = t0 + k * period - self.clock()
            if wait > 0:
                self.sleep(wait)
            yield self._capture(k, t0 + k * period)
            n += 1
            k = max(k + 1, math.ceil((self.clock() - t0) / period))  # late: periods dropped
