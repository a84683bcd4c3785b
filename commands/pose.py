"""``shiplift estimate-pose``: brick poses from RGB-D and detections (paper Algorithm 2)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer

from ._common import (
    DEPTH_SCALE,
    LIVE,
    LIVE_DURATION,
    LIVE_FPS,
    LIVE_FRAMES,
    LIVE_HEIGHT,
    LIVE_NAMES,
    LIVE_SERIAL,
    LIVE_VIEW,
    LIVE_WAIT,
    LIVE_WIDTH,
    check_outputs,
    console_for,
    live_camera_writer,
    only_with,
    open_live_camera,
    open_live_view,
    pose6,
)


def _camera_pose(text: str | None, option: str = "--camera-pose"):
    """H (4, 4) from 'x,y,z,roll,pitch,yaw' (ZYX) of an option; None when not given."""
    if text is None:
        return None
    from shiplift_cli.spatial import H_from_eta

    return H_from_eta(pose6(text, option))


def estimate_pose(
    source: Path | None = typer.Argument(None, help="Colour image (PNG/JPEG) or an MCAP "
                                         "recording ('-': MCAP on stdin)."),
    depth: Path | None = typer.Option(None, "--depth",
                                         help="Aligned depth image (16-bit PNG) for an image input."),
    camera: Path | None = typer.Option(None, "--camera",
                                          help="ROS camera_info YAML of the colour camera "
                                          "(default: the shipped RealSense L515, 640x480)."),
    detections: Path | None = typer.Option(
        None, "--detections", "--labels",
        help="Boxes: JSON lines from 'shiplift detect' (.jsonl), YOLO labels (.txt), COCO (.json); "
        "for an MCAP input, optionally the output of 'shiplift detect' (MCAP or JSON lines, "
        "told apart by their first bytes; '-' reads it from stdin)."),
    output: str = typer.Option("-", "-o", "--output",
                               help="Results: .jsonl (JSON lines) or .mcap; '-' = JSON lines on stdout."),
    method: str = typer.Option("robust", "--method",
                               help="robust (floor plane, footprint, ICP) or paper (Algorithm 2)."),
    depth_scale: float = DEPTH_SCALE,
    camera_pose: str | None = typer.Option(
        None, "--camera-pose",
        help="H_m_c as 'x,y,z,roll,pitch,yaw' in m and rad (ZYX), for map poses; MCAP: from /tf."),
    map_frame: str = typer.Option("map", "--map-frame", help="The map frame's name in /tf."),
    topic: str | None = typer.Option(None, "--topic", help="MCAP: the colour image topic (or "
                                     "its trailing segments); default: every camera."),
    depth_topic: str | None = typer.Option(None, "--depth-topic", help="MCAP: the depth topic; "
                                           "default: each camera's own (by encoding and "
                                           "namespace, aligned_depth_to_color first)."),
    info_topic: str | None = typer.Option(None, "--info-topic", help="MCAP: the colour "
                                          "camera_info topic; default: each camera's own."),
    depth_to_color: str | None = typer.Option(
        None, "--depth-to-color", help="MCAP with unaligned depth: the depth camera's pose in "
        "the colour camera as 'x,y,z,roll,pitch,yaw' in m and rad (ZYX); default from /tf."),
    sync_tolerance: float | None = typer.Option(
        None, "--sync-tolerance", help="MCAP: largest header-stamp difference of colour, depth "
        "and detections paired into one frame [s]; default half the slower stream's period."),
    annotate: Path | None = typer.Option(
        None, "--annotate", help="Draw the pose axes: an image file, or a folder for an MCAP."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of k-means, RANSAC and subsampling."),
    live: bool = LIVE,
    model: Path | None = typer.Option(None, "--model", "-m", help="--live: the detector "
                                         "(default: the shipped bricks.onnx)."),
    conf: float | None = typer.Option(None, "--conf", min=0.0, max=1.0, show_default=False,
                                      help="--live: detector confidence threshold; default: "
                                      "the model's (see 'shiplift detect --help')."),
    frames: int | None = LIVE_FRAMES,
    duration: float = LIVE_DURATION,
    width: int = LIVE_WIDTH,
    height: int = LIVE_HEIGHT,
    fps: int = LIVE_FPS,
    serial: str | None = LIVE_SERIAL,
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
):
    """Estimate the pose and colour of every detected brick from colour, aligned depth and boxes.

    With --live the colour, aligned depth, intrinsics and depth scale come from a RealSense
    camera and the boxes from the detector (--model); --camera-pose gives map poses;
    --live-view streams the colour image and each frame's poses, /tf and detections.
    """
    import contextlib

    from shiplift_cli.io import is_stdio

    _check_options(method, sync_tolerance, depth_scale, output, live, source, depth,
                   detections, camera)
    only_with(live, "with --live", "model", "conf", "live_view", *LIVE_NAMES)
    only_with(live_view is not None, "with --live-view", "live_wait")
    only_with(live or str(source) == "-" or source.suffix.lower() == ".mcap", "to MCAP inputs",
              "topic", "depth_topic", "info_topic", "sync_tolerance", "depth_to_color",
              "map_frame")
    out_mcap = output.lower().endswith(".mcap")
    H_m_c = _camera_pose(camera_pose)
    H_c_d = _camera_pose(depth_to_color, "--depth-to-color")
    con = console_for(output)
    from_mcap = not live and (source.suffix.lower() == ".mcap" or str(source) == "-")
    if from_mcap and (depth is not None or camera is not None):
        raise typer.BadParameter("an MCAP input carries its depth and camera_info; drop "
                                 "--depth and --camera", param_hint="--depth / --camera")
    check_outputs(("-o", output, "binary" if out_mcap else None),
                  ("--annotate", annotate, "dir" if from_mcap or live else "image"))
    stack = contextlib.ExitStack()
    detector = on_frame = None
    if live:
        from shiplift_cli.vision.detect.infer import load_detector

        detector = load_detector(model, conf=conf)
        view = open_live_view(live_view, tab="run-demo")  # a busy port: exit 2 before the camera
        cam, rgbd = open_live_camera(stack, width, height, fps, serial, frames, duration)
        rgbd, on_frame = _live_pose_view(view, live_wait, cam, rgbd, map_frame)
        frames_it = (f.rgbd() for f in rgbd)
        source = Path(f"realsense-{cam.static.serial}")
    elif from_mcap:
        from shiplift_cli.vision import pose_io

        frames_it = pose_io.iter_mcap_frames(source, depth_scale=depth_scale,
                                             map_frame=map_frame, detections_path=detections,
                                             color=topic, depth=depth_topic, info=info_topic,
                                             tolerance_s=sync_tolerance, H_c_d=H_c_d)
    else:
        frames_it = iter([_image_frame(source, depth, detections, camera, depth_scale)])
    with stack:
        run = _estimate_frames(frames_it, detector, method=method, H_m_c=H_m_c, seed=seed,
                               keep_frames=out_mcap, keep_images=annotate is not None,
                               on_frame=on_frame)
    if run["frames"] == 0:
        from shiplift_cli.errors import InputError

        raise InputError(f"{source}: no frames from the camera" if live else
                         f"{source}: no frame had colour, depth and detections within the sync "
                         "tolerance (the warnings above say why; --sync-tolerance)")
    _write_outputs(run, output, out_mcap, map_frame, annotate, single=not (from_mcap or live))
    n_ok, n_bad = run["ok"], run["bad"]
    why = ", ".join(f"{n} {r}" for r, n in sorted(run["reasons"].items()))
    per_camera = run["per_camera"]
    cams = f" ({', '.join(f'{c}: {n}' for c, n in per_camera.items())})" if per_camera else ""
    con.print(f"{run['frames']} frame(s){cams}, {n_ok + n_bad} detection(s): {n_ok} estimated "
              f"({method})"
              + (f", {n_bad} skipped ({why})" if n_bad else "")
              + ("" if is_stdio(output) else f"; wrote {output}"))


def _check_options(method, sync_tolerance, depth_scale, output, live, source, depth,
                   detections, camera) -> None:
    """Refuse option values and combinations that cannot work, naming the option."""
    from shiplift_cli.io import is_stdio
    from shiplift_cli.vision.pose import METHODS

    if method not in METHODS:
        raise typer.BadParameter(f"use one of {', '.join(METHODS)}", param_hint="--method")
    if sync_tolerance is not None and not (math.isfinite(sync_tolerance) and sync_tolerance > 0):
        raise typer.BadParameter(f"must be > 0 s, got {sync_tolerance}",
                                 param_hint="--sync-tolerance")
    if not (math.isfinite(depth_scale) and depth_scale > 0):
        raise typer.BadParameter(f"must be > 0, got {depth_scale}", param_hint="--depth-scale")
    if not is_stdio(output) and not output.lower().endswith(".mcap") and \
            Path(output).suffix.lower() not in (".jsonl", ".ndjson", ".json"):
        raise typer.BadParameter("use a .jsonl or .mcap file, or '-'", param_hint="-o")
    if live and source is not None:
        raise typer.BadParameter("give an input or --live, not both", param_hint="SOURCE")
    if not live and source is None:
        raise typer.BadParameter("give a colour image, an MCAP file, '-' (MCAP on stdin) or "
                                 "--live (a RealSense camera)", param_hint="SOURCE")
    if live and (depth is not None or detections is not None or camera is not None):
        raise typer.BadParameter("--live takes depth, intrinsics and boxes from the camera and "
                                 "the detector; drop --depth, --detections and --camera",
                                 param_hint="--live")
    if source is not None and str(source) == "-" and detections is not None and \
            str(detections) == "-":
        raise typer.BadParameter("only one of SOURCE and --detections can be stdin ('-')",
                                 param_hint="--detections")


def _image_frame(source: Path, depth, detections, camera, depth_scale: float):
    """The one RGB-D frame of an image input: colour file, aligned depth file, boxes, camera."""
    import numpy as np

    from shiplift_cli.errors import InputError
    from shiplift_cli.io.rgbd import RgbdFrame
    from shiplift_cli.vision import pose_io
    from shiplift_cli.vision.camera import load_camera

    if depth is None or detections is None:
        raise typer.BadParameter("an image input needs --depth and --detections",
                                 param_hint="SOURCE")
    rgb = pose_io.read_rgb(source)
    dm = pose_io.read_depth(depth, depth_scale)
    cam = load_camera(camera)
    w, h, D = cam.width, cam.height, cam.D
    if dm.shape != rgb.shape[:2]:
        raise InputError(f"{depth}: depth is {dm.shape[1]}x{dm.shape[0]} but {source} is "
                         f"{rgb.shape[1]}x{rgb.shape[0]}; give depth aligned to colour")
    if (w, h) != (rgb.shape[1], rgb.shape[0]):
        raise InputError(f"{camera or 'the shipped camera'}: camera is {w}x{h} but {source} is "
                         f"{rgb.shape[1]}x{rgb.shape[0]}; use the colour stream's camera_info")
    dets = pose_io.read_boxes(detections, source.name, rgb.shape[1], rgb.shape[0])
    return RgbdFrame(0, 0.0, source.name, np.ascontiguousarray(rgb[..., ::-1]),
                     dm.astype(np.float32), cam.K,
                     np.asarray([d.box for d in dets], float).reshape(-1, 4),
                     tuple(d.label for d in dets), tuple(d.score for d in dets),
                     D=D if D.size else None)


def _live_pose_view(view, wait: float, cam, rgbd, map_frame: str):
    """(camera frames, on_frame) of ``estimate-pose --live``: without a view, as they are;
    with one, the frames' colour image goes to it on the way and ``on_frame(frame, results)``
    sends each frame's poses as the MCAP output writes them (``pose_io.write_results``)."""
    lw = live_camera_writer(view, wait, [("/bricks/poses", "geometry_msgs/PoseArray"),
                                         ("/bricks/detections", "vision_msgs/Detection2DArray"),
                                         ("/tf", "tf2_msgs/TFMessage")])
    if lw is None:
        return rgbd, None
    from shiplift_cli.hw.realsense.ros import stream_colour
    from shiplift_cli.vision import pose_io

    def on_frame(fr, results):
        pose_io.write_results(lw, fr.stamp_s, fr.frame_id or "camera_color_optical_frame",
                              results, map_frame=map_frame)

    return stream_colour(rgbd, lw, cam.static), on_frame


def _estimate_frames(frames_it, detector, *, method, H_m_c, seed, keep_frames, keep_images,
                     on_frame=None):
    """Run detect-then-pose on every frame; counts, JSON lines and what the outputs need
    (``on_frame(frame, results)``, when given, as each frame is done)."""
    from shiplift_cli.io import stamp_ns
    from shiplift_cli.vision import pose_io
    from shiplift_cli.vision.perception import detect_and_estimate, pose_record

    run = {"frames": 0, "ok": 0, "bad": 0, "reasons": {}, "lines": [], "images": [],
           "mcap": [], "per_camera": {}}
    for k, fr in enumerate(frames_it):
        run["frames"] += 1
        fp = detect_and_estimate(fr, detector, method=method, H_m_c=H_m_c, seed=seed)
        extra = {"camera": fr.camera} if fr.camera else {}
        for r, label, score in zip(fp.results, fp.labels, fp.scores):
            if r.ok:
                run["ok"] += 1
            else:
                run["bad"] += 1
                run["reasons"][r.reason] = run["reasons"].get(r.reason, 0) + 1
            run["lines"].append(json.dumps(pose_record(r, label, score, frame=k,
                                                       t=round(fr.stamp_s, 9),
                                                       stamp_ns=stamp_ns(fr.stamp_s),
                                                       **extra)))
        if on_frame is not None:
            on_frame(fr, fp.results)
        if fr.camera:
            run["per_camera"][fr.camera] = run["per_camera"].get(fr.camera, 0) + 1
        if keep_frames:
            run["mcap"].append((fr.stamp_s, fr.frame_id or "camera_color_optical_frame",
                                fp.results))
        if keep_images:
            run["images"].append((k, pose_io.draw_axes(fr.color_bgr[..., ::-1], fr.K,
                                                       fp.results)))
    return run


def _write_outputs(run, output, out_mcap, map_frame, annotate, single: bool) -> None:
    """The results file (JSON lines or MCAP) and the annotated images, each atomically."""
    from shiplift_cli.errors import InputError
    from shiplift_cli.io import atomic_output, open_mcap_writer
    from shiplift_cli.vision import pose_io

    if out_mcap:
        with open_mcap_writer(output) as w:
            for t, frame_id, res in run["mcap"]:
                pose_io.write_results(w, t, frame_id, res, map_frame=map_frame)
    else:
        lines = run["lines"]
        with atomic_output(output) as f:
            f.write(("\n".join(lines) + ("\n" if lines else "")).encode())
    if annotate is not None:
        import cv2

        for k, img in run["images"]:
            dest = annotate if single else annotate / f"frame_{k:06d}.png"
            with atomic_output(dest) as f:
                ok, buf = cv2.imencode(dest.suffix or ".png", img[..., ::-1])
                if not ok:
                    raise InputError(f"--annotate {annotate}: use a .png or .jpg name")
                f.write(buf.tobytes())
