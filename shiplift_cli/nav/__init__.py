"""Mobile-robot navigation for the UiAbot (paper III-A, Fig. 3 a/d, Fig. 16 i-j), Nav2-style.

* maps: Nav2 map_server YAML + PGM/PNG (:func:`load_map`, :func:`save_map`), the shipped port
  (:func:`build_port_map`, ``load_map("port")``) with named areas (``m.areas["pickup"]``);
* costmap: static layer + sensed obstacles + Nav2 inflation (:func:`inflate`, :func:`add_lethal`);
* global planner: optimal 8-connected search + cost-bounded smoothing (:func:`plan`);
* local controller: Regulated Pure Pursuit (:func:`rpp_command`, :func:`arc_collision`);
* robot: :class:`UiAbot` from ``calib/uiabot.yaml``, differential-drive kinematics;
* simulation: laser, obstacle layer, replanning and recovery (:func:`drive_to`);
* recording: ROS 2 message dicts of a drive and the robot's fixed frames (:func:`drive_messages`).

Example (the demo's two drives; the obstacle is in the world, not on the map)::

    import numpy as np
    from shiplift_cli import nav

    m = nav.load_map("port")
    world = nav.World(m, (nav.Circle(*nav.PORT_OBSTACLE_SPOTS["yard"], 0.2),))
    rng = np.random.default_rng(0)
    state = nav.RobotState.at(*m.areas["home"].pose)
    to_pickup = nav.drive_to(world, state, m.areas["pickup"].pose, rng)
    to_shore = nav.drive_to(world, to_pickup.state, m.areas["shore"].pose, rng,
                            sensed=to_pickup.sensed)
    H_m_base = nav.H_from_planar(to_shore.state.est)   # what the robot believes, for H_m_c
    for topic, msgtype, msg, t in nav.drive_messages(to_shore):
        ...  # McapWriter.write(topic, msgtype, msg, t)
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
    H_from_planar,
    LaserSpec,
    UiAbot,
    integrate_pose,
    limit_twist,
    load_uiabot,
    twist_from_wheel_speeds,
    wheel_speeds_from_twist,
)
from ._rpp import RPPCommand, RPPParams, arc_collides, arc_collision, rpp_command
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
    "H_from_planar", "LaserSpec", "UiAbot", "integrate_pose", "limit_twist", "load_uiabot",
    "twist_from_wheel_speeds", "wheel_speeds_from_twist",
    "RPPCommand", "RPPParams", "arc_collides", "arc_collision", "rpp_command",
    "mark_and_clear", "scan",
    "DriveParams", "DriveResult", "NavEvent", "RobotState", "World", "drive_to",
]
