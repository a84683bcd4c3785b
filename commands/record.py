"""``shiplift record``: record a live camera to MCAP with the RealSense ROS 2 wrapper's topics."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import LIVE_VIEW, LIVE_WAIT, SERIAL_HELP, check_outputs, console_for, open_live_view, positive

CAMERAS = ("realsense",)


def _ros_name(text: str, nested: bool) -> bool:
    """A ROS 2 name token (``camera``), or with ``nested`` tokens joined by / (``robot1/cam``,
    or empty: no namespace): letters, digits and _, no token starting with a digit."""
    import re

    if text == "":
        return nested
    token = r"[A-Za-z_][A-Za-z0-9_]*"
    return re.fullmatch(f"{token}(?:/{token})*" if nested else token, text) is not None


def record(
    output: str | None = typer.Option(None, "-o", "--output", help="MCAP file; '-' streams "
                                         "MCAP to stdout (needed unless --live-view)."),
    camera: str = typer.Option("realsense", "--camera", help="Camera driver: realsense."),
    duration: float = typer.Option(10.0, "--duration", max=86_400.0,
                                  help="How long to record [s] (at most 24 h)."),
    frames: int | None = typer.Option(None, "--frames", min=1,
                                         help="Stop after this many frames (before --duration)."),
    width: int = typer.Option(1280, "--width", min=1, help="Colour width [px]."),
    height: int = typer.Option(720, "--height", min=1, help="Colour height [px]."),
    fps: int = typer.Option(30, "--fps", min=1, help="Frame rate [Hz]."),
    serial: str | None = typer.Option(None, "--serial", help=SERIAL_HELP),
    namespace: str = typer.Option("camera", "--namespace",
                                  help="Topic namespace, as the wrapper's camera_namespace."),
    name: str = typer.Option("camera", "--name",
                             help="Camera name, as the wrapper's camera_name (topics and frames)."),
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
):
    """Record colour and depth aligned to colour, with camera_info and /tf_static, exactly as
    realsense2_camera publishes them (rgb8, 16UC1 mm), so the file and a rosbag2 recording are
    interchangeable."""
    from shiplift_cli.hw.realsense.ros import RosTopics, write_rgbd_mcap
    from shiplift_cli.hw.realsense.sim import camera_source
    from shiplift_cli.io import base_meta, is_stdio

    if camera not in CAMERAS:
        raise typer.BadParameter(f"use one of {', '.join(CAMERAS)}, got {camera!r}",
                                 param_hint="--camera")
    positive("--duration", duration)
    if output is None and live_view is None:
        raise typer.BadParameter("give the recording (or --live-view to watch the camera)",
                                 param_hint="-o")
    check_outputs(("-o", output, "binary"))  # a folder is named as such before the suffix
    if output is not None and not is_stdio(output) and Path(output).suffix.lower() != ".mcap":
        raise typer.BadParameter("camera recordings are MCAP: use a .mcap file or '-'",
                                 param_hint="-o")
    for option, value, nested in (("--namespace", namespace, True), ("--name", name, False)):
        if not _ros_name(value, nested):
            raise typer.BadParameter(
                f"{value!r} is not a ROS 2 name: letters, digits and _, not starting with a "
                "digit" + (", in parts separated by / (or empty)" if nested else ""),
                param_hint=option)
    topics = RosTopics(namespace, name)
    live = open_live_view(live_view, tab="run-demo")  # before the camera starts
    if live is not None and live_wait > 0:
        img, info = "sensor_msgs/Image", "sensor_msgs/CameraInfo"
        live.advertise_all([("/tf_static", "tf2_msgs/TFMessage"), (topics.color_image, img),
                            (topics.color_info, info), (topics.depth_image, img),
                            (topics.depth_info, info)])
        live.wait_for_client(live_wait)
    with camera_source(width, height, fps, serial) as cam:
        meta = base_meta(stage="record", camera=cam.static.device, serial=cam.static.serial,
                         depth_scale_m=cam.depth_scale, width=width, height=height, fps=fps,
                         depth_topic_units="mm (16UC1), as realsense-ros")
        n = write_rgbd_mcap(output, cam.frames(frames, duration), cam.static, topics=topics,
                            meta=meta, live=live)
    console_for(output).print(f"{'wrote ' + output if output else 'streamed'}: {n} frames from "
                              f"{cam.static.device} ({cam.static.serial}) on {topics.base}/...",
                              soft_wrap=True)
