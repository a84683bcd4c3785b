"""ROS 2 message definitions (``ros2msg`` text) for the MCAP schemas shiplift writes.

The definitions are copied from the ROS 2 Humble interface packages (builtin_interfaces,
std_msgs, geometry_msgs, sensor_msgs, tf2_msgs, nav_msgs, vision_msgs 4.x) with every nested type
fully qualified. :func:`schema_text` concatenates a type with its dependencies in the layout
rosbag2 uses (``====`` separator lines and ``MSG: pkg/Type`` headers), so files open in Foxglove
and ``ros2 bag`` without conversion. Add a type by adding an entry to ``MSGDEFS``.
"""

from __future__ import annotations

import re

MSGDEFS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose",
    "geometry_msgs/PoseArray": "std_msgs/Header header\ngeometry_msgs/Pose[] poses",
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance",
    "geometry_msgs/Vector3Stamped": "std_msgs/Header header\ngeometry_msgs/Vector3 vector",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular",
    "geometry_msgs/TwistStamped": "std_msgs/Header header\ngeometry_msgs/Twist twist",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform"
    ),
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms",
    "sensor_msgs/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort"
    ),
    "sensor_msgs/Image": (
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n"
        "uint32 step\nuint8[] data"
    ),
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data",
    "sensor_msgs/RegionOfInterest": (
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify"
    ),
    "sensor_msgs/CameraInfo": (
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
        "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
        "uint32 binning_y\nsensor_msgs/RegionOfInterest roi"
    ),
    "nav_msgs/MapMetaData": (
        "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\n"
        "geometry_msgs/Pose origin"
    ),
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data",
    "nav_msgs/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses",
    "vision_msgs/Point2D": "float64 x\nfloat64 y",
    "vision_msgs/Pose2D": "vision_msgs/Point2D position\nfloat64 theta",
    "vision_msgs/BoundingBox2D": "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y",
    "vision_msgs/ObjectHypothesis": "string class_id\nfloat64 score",
    "vision_msgs/ObjectHypothesisWithPose": (
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose"
    ),
    "vision_msgs/Detection2D": (
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox2D bbox\nstring id"
    ),
    "vision_msgs/Detection2DArray": "std_msgs/Header header\nvision_msgs/Detection2D[] detections",
}

_TYPE = re.compile(r"^([a-z_0-9]+/[A-Za-z0-9]+)")


def canonical(name: str) -> str:
    """``geometry_msgs/msg/PoseStamped`` -> ``geometry_msgs/PoseStamped``."""
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) == 3 else name


def _deps(name: str) -> list[str]:
    out: list[str] = []
    for line in MSGDEFS[name].splitlines():
        m = _TYPE.match(line.strip())
        if m:
            out.append(m.group(1))
    return out


def schema_text(name: str) -> str:
    """The full ``ros2msg`` schema of ``name`` with its dependencies, as MCAP stores it."""
    name = canonical(name)
    if name not in MSGDEFS:
        raise KeyError(f"unknown message type {name}; add it to shiplift_cli.io._msgdefs.MSGDEFS")
    seen: list[str] = []

    def visit(n: str) -> None:
        for d in _deps(n):
            if d not in seen:
                seen.append(d)
                visit(d)

    visit(name)
    parts = [MSGDEFS[name]]
    for d in seen:
        parts.append("=" * 80 + f"\nMSG: {d}\n" + MSGDEFS[d])
    return "\n".join(parts) + "\n"


def ros2_name(name: str) -> str:
    """``geometry_msgs/PoseStamped`` -> ``geometry_msgs/msg/PoseStamped`` (the schema name)."""
    pkg, typ = canonical(name).split("/")
    return f"{pkg}/msg/{typ}"
