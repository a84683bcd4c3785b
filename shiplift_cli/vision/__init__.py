"""Vision: synthetic RGB-D rendering, datasets, the brick detector and pose estimation.

Rendering (issue 5), for the detector, the pose estimator and the demo's simulated camera::

    from shiplift_cli.vision import load_camera, make_scene, look_down_pose, render
    cam = load_camera()                                    # RealSense L515 colour, 640x480
    scene = make_scene([(brick_pose_on_floor(0.5, 0.0, 0.3), "red")])
    color, depth = sample_sensors(load_recipe())         # typical L515-like noise
    frame = render(scene, cam, look_down_pose(0.6, np.radians(50)), rng, color, depth)
    frame.rgb, frame.depth_mm, frame.instance, frame.objects[0].H_c_o

Datasets: ``open_dataset(DIR).load(k)`` gives a :class:`Sample` (rgb, depth_mm, instance,
camera, H_w_c, objects with H_c_b, class, visible fraction, bbox, ignore).

Heavy libraries (open3d, cv2) are imported inside the functions that need them.
"""

from .camera import CameraModel, default_camera_path, load_camera
from .classes import COLOURS
from .synth.dataset import (
                      BrickLabel,
                      Dataset,
                      Sample,
                      generate_dataset,
                      make_example,
                      open_dataset,
                      split_counts,
)
from .synth.recipe import Recipe, default_recipe_path, load_recipe
from .synth.render import Frame, ObjectView, canonical_brick_pose, render
from .synth.scene import (
                      BRICK_COLORS,
                      ColorSensor,
                      DepthSensor,
                      Ground,
                      Light,
                      Scene,
                      SceneObject,
                      brick_pose_on_floor,
                      look_down_pose,
                      make_scene,
                      sample_scene,
                      sample_sensors,
)
from .synth.shapes import BRICK_2X4, Shape, box, brick_corners_b, cylinder, duplo

__all__ = [
    "CameraModel", "default_camera_path", "load_camera",
    "BrickLabel", "Dataset", "Sample", "generate_dataset", "make_example", "open_dataset",
    "split_counts",
    "Recipe", "default_recipe_path", "load_recipe",
    "Frame", "ObjectView", "canonical_brick_pose", "render",
    "BRICK_COLORS", "COLOURS", "ColorSensor", "DepthSensor", "Ground", "Light", "Scene",
    "SceneObject", "brick_pose_on_floor", "look_down_pose", "make_scene", "sample_scene",
    "sample_sensors",
    "sample_sensors",
    "BRICK_2X4", "Shape", "box", "brick_corners_b", "cylinder", "duplo",
]
