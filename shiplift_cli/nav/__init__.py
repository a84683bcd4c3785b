"""Mobile-robot navigation for the UiAbot (paper III-A, Fig. 3 a/d, Fig. 16 i-j), Nav2-style.

* maps: Nav2 map_server YAML + PGM/PNG (:func:`load_map`, :func:`save_map`), the shipped port
  (:func:`build_port_map`, ``load_map("port")``);
* costmap: static layer + sensed obstacles + Nav2 inflation (:func:`inflate`);
* global planner: optimal 8-connected search + cost-bounded smoothing (:func:`plan`);
* local controller: Regulated Pure Pursuit (:func:`rpp_command`);
* robot: :class:`UiAbot` from ``calib/uiabot.yaml``, differential-drive kinematics;
* simulation: laser, obstacle layer, replanning and recovery (:func:`drive_to`);
* recording: ROS 2 message dicts of a drive and the robot's fixed frames (:func:`drive_messages`).
"""

from ._costmap import (
    FREE_SPACE,
    INSCRIBED,
    LETHAL,
    MAX_NON_OBSTACLE,
    NO_INFORMATION,
    Costmap,
    add_lethal,
    inflate,
    inflation_cost,
)
from ._map import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    Area,
    Box,
    Circle,
    GridGeometry,
    OccupancyMap,
    load_map,
    occupancy_from_image,
    read_pgm,
    save_map,
    write_pgm,
)
from ._planner import NoPathError, Path, path_cost, plan, plan_astar, traversal_cost
from ._port import PORT_AREAS, PORT_OBSTACLE_SPOTS, build_port_map, port_map_path
from ._record import ARM_FRAME, CAMERA_FRAME, OPTICAL_FRAME, drive_messages, static_tf, transform_msg
from ._robot import (
    LaserSpec,
    UiAbot,
    integrate_pose,
    limit_twist,
    load_uiabot,
    twist_from_wheel_speeds,
    wheel_speeds_from_twist,
)
from ._rpp import RPPCommand, RPPParams, arc_collides, rpp_command
from ._sensor import mark_and_clear, scan
from ._sim import DriveParams, DriveResult, NavEvent, RobotState, World, drive_to

__all__ = [
    "FREE_SPACE", "INSCRIBED", "LETHAL", "MAX_NON_OBSTACLE", "NO_INFORMATION", "Costmap",
    "add_lethal", "inflate", "inflation_cost",
    "FREE", "OCCUPIED", "UNKNOWN", "Area", "Box", "Circle", "GridGeometry", "OccupancyMap",
    "load_map", "occupancy_from_image", "read_pgm", "save_map", "write_pgm",
    "NoPathError", "Path", "path_cost", "plan", "plan_astar", "traversal_cost",
    "PORT_AREAS", "PORT_OBSTACLE_SPOTS", "build_port_map", "port_map_path",
    "ARM_FRAME", "CAMERA_FRAME", "OPTICAL_FRAME", "drive_messages", "static_tf", "transform_msg",
    "LaserSpec", "UiAbot", "integrate_pose", "limit_twist", "load_uiabot",
    "twist_from_wheel_speeds", "wheel_speeds_from_twist",
    "RPPCommand", "RPPParams", "arc_collides", "rpp_command",
    "mark_and_clear", "scan",
    "DriveParams", "DriveResult", "NavEvent", "RobotState", "World", "drive_to",
]
