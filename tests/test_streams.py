"""Cameras found by type and encoding (shiplift_cli.io.find_cameras), on the layouts real
recordings use: realsense-ros (aligned and unaligned), the RealSense SDK bag, two cameras."""

from __future__ import annotations

import numpy as np
import pytest

from shiplift_cli.io import find_cameras, image_topics

IMG, INFO = "sensor_msgs/Image", "sensor_msgs/CameraInfo"


def test_realsense_ros_aligned_depth_is_never_colour():
    ns = "/camera/camera"
    topics = {f"{ns}/color/image_raw": IMG, f"{ns}/color/camera_info": INFO,
              f"{ns}/aligned_depth_to_color/image_raw": IMG,
              f"{ns}/aligned_depth_to_color/camera_info": INFO,
              f"{ns}/depth/image_rect_raw": IMG, f"{ns}/depth/camera_info": INFO}
    enc = {f"{ns}/color/image_raw": "rgb8", f"{ns}/aligned_depth_to_color/image_raw": "16UC1",
           f"{ns}/depth/image_rect_raw": "16UC1"}
    (cam,) = find_cameras(topics, enc)
    assert cam.color == f"{ns}/color/image_raw" and cam.aligned
    assert cam.depth == f"{ns}/aligned_depth_to_color/image_raw"  # aligned first
    assert cam.color_info == f"{ns}/color/camera_info"
    assert cam.depth_info == f"{ns}/aligned_depth_to_color/camera_info" and cam.name == ns
    # the suffix that used to match the aligned depth too
    assert image_topics(topics, "color/image_raw", enc) == [f"{ns}/color/image_raw"]
    (un,) = find_cameras(topics, enc, depth="depth/image_rect_raw")
    assert un.depth == f"{ns}/depth/image_rect_raw" and not un.aligned
    assert un.depth_info == f"{ns}/depth/camera_info"


def test_realsense_sdk_layout_pairs_by_device():
    topics = {"/device_0/sensor_0/Depth_0/image/data": IMG,
              "/device_0/sensor_0/Depth_0/info/camera_info": INFO,
              "/device_0/sensor_1/Color_0/image/data": IMG,
              "/device_0/sensor_1/Color_0/info/camera_info": INFO}
    enc = {"/device_0/sensor_0/Depth_0/image/data": "mono16",
           "/device_0/sensor_1/Color_0/image/data": "rgb8"}
    (cam,) = find_cameras(topics, enc)
    assert cam.color == "/device_0/sensor_1/Color_0/image/data"
    assert cam.depth == "/device_0/sensor_0/Depth_0/image/data" and not cam.aligned
    assert cam.color_info == "/device_0/sensor_1/Color_0/info/camera_info"
    assert cam.depth_info == "/device_0/sensor_0/Depth_0/info/camera_info"
    assert cam.name == "/device_0"


def test_two_cameras_each_with_its_own_depth_and_encoding_beats_names():
    topics = {"/camera/camera/color/image_raw": IMG,
              "/camera/camera/aligned_depth_to_color/image_raw": IMG,
              "/camera/camera/color/camera_info": INFO,
              "/dock_camera/color/image_raw": IMG,
              "/dock_camera/aligned_depth_to_color/image_raw": IMG,
              "/dock_camera/color/camera_info": INFO,
              "/lab/cam/image": IMG, "/lab/cam/range": IMG}
    enc = {"/lab/cam/image": "bgr8", "/lab/cam/range": "32FC1"}  # no 'depth' in the name
    cams = {c.color: c for c in find_cameras(topics, enc)}
    assert cams["/camera/camera/color/image_raw"].depth.startswith("/camera/camera/")
    assert cams["/dock_camera/color/image_raw"].depth.startswith("/dock_camera/")
    assert cams["/lab/cam/image"].depth == "/lab/cam/range"
    assert "/lab/cam/range" not in image_topics(topics, None, enc)


def test_image_topics_and_the_nearest_topic():
    from shiplift_cli.io._streams import image_topics, nearest_topic

    topics = {"/cam/color/image_raw": "sensor_msgs/Image",
              "/cam/infra1/image_rect_raw": "sensor_msgs/Image",
              "/cam/depth/image_rect_raw": "sensor_msgs/Image",
              "/cam/fisheye": "sensor_msgs/Image",
              "/cam/color/image_raw/compressed": "sensor_msgs/CompressedImage",
              "/odom": "nav_msgs/Path"}
    enc = {"/cam/fisheye": "yuv9"}                              # an encoding nobody knows
    assert image_topics(topics, encodings=enc) == ["/cam/color/image_raw",
                                                   "/cam/color/image_raw/compressed",
                                                   "/cam/fisheye"]
    # named: infrared (mono) and unknown ones too, depth never
    assert image_topics(topics, "infra1/image_rect_raw") == ["/cam/infra1/image_rect_raw"]
    assert image_topics(topics, "fisheye", enc) == ["/cam/fisheye"]
    assert image_topics(topics, "depth/image_rect_raw") == []
    assert image_topics(topics, "color/image_raw") == ["/cam/color/image_raw"]
    dets = ["/cam_a/color/detections", "/cam_b/color/detections"]
    assert nearest_topic(dets, "/cam_b/color/image_raw") == "/cam_b/color/detections"
    assert nearest_topic(dets, "/other/image") is None          # several share nothing
    assert nearest_topic(dets[:1], "/other/image") == dets[0]   # the only one
    assert nearest_topic([], "/cam/x") is None
    assert nearest_topic(["/camera/detections", "/cam/detections"], "/cam/image") == \
        "/cam/detections"


def test_image_from_msg_names_the_encoding_or_the_problem():
    from types import SimpleNamespace as NS

    import cv2

    from shiplift_cli.io._image import image_from_msg

    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = NS(encoding="RGB8", height=2, width=3, step=9, is_bigendian=0, data=rgb.tobytes())
    im, enc = image_from_msg(msg, "sensor_msgs/Image")
    assert enc == "rgb8" and np.array_equal(im, rgb[..., ::-1])        # OpenCV's BGR
    ok, png = cv2.imencode(".png", rgb[..., ::-1])
    im, enc = image_from_msg(NS(format="png", data=png.tobytes()), "sensor_msgs/CompressedImage")
    assert enc == "png" and np.array_equal(im, rgb[..., ::-1])
    with pytest.raises(ValueError, match=r"^unsupported encoding 'bayer_xx9' \(supported: "):
        image_from_msg(NS(encoding="bayer_xx9", height=1, width=1, step=1, is_bigendian=0,
                          data=b"\0"), "sensor_msgs/Image")


def test_check_output_dir_refuses_a_file_and_an_unwritable_place(tmp_path):
    from shiplift_cli.errors import InputError
    from shiplift_cli.io._atomic import check_output_dir

    check_output_dir(None)
    check_output_dir(tmp_path / "new" / "deeper")              # made when the run writes
    assert not (tmp_path / "new").exists()
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError) as e:
        check_output_dir(tmp_path / "f", "--out")
    assert str(e.value) == f"--out {tmp_path / 'f'}: is a file, expected a folder; give a folder name"
    with pytest.raises(InputError) as e:
        check_output_dir(tmp_path / "f" / "sub", "-O")
    assert str(e.value) == (f"-O {tmp_path / 'f' / 'sub'}: {tmp_path / 'f'} is not a folder; "
                            "pick another place")
    with pytest.raises(InputError, match=r"^--out /proc/x/y: cannot write in /proc \("):
        check_output_dir("/proc/x/y")


def test_check_output_rules(tmp_path, monkeypatch):
    import sys

    from shiplift_cli.errors import InputError
    from shiplift_cli.io._atomic import check_output

    check_output(None)
    check_output("-", binary=True)                          # a pipe: fine
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True, raising=False)
    check_output("-")                                       # text to a terminal: fine
    with pytest.raises(InputError) as e:
        check_output("-", "--out", binary=True)
    assert str(e.value) == ("--out -: refusing to write binary data to a terminal; redirect it "
                            "to a file (> out.mcap) or pipe it to a command")
    with pytest.raises(InputError, match=f"^-o {tmp_path}: is a folder; give a file name inside it$"):
        check_output(tmp_path)
    check_output(tmp_path / "a.PNG", suffixes=(".png", ".jpg"))       # case-insensitive
    with pytest.raises(InputError) as e:
        check_output(tmp_path / "a.gif", "--plot", suffixes=(".png", ".jpg"))
    assert str(e.value) == f"--plot {tmp_path / 'a.gif'}: unsupported suffix '.gif'; use one of .png, .jpg"
    with pytest.raises(InputError, match=r"unsupported suffix '\(none\)'; use one of .png"):
        check_output(tmp_path / "a", suffixes=(".png",))
    check_output(tmp_path / "fig.svg", figure=True)
    with pytest.raises(InputError, match=r"unsupported suffix '.mcap'; use one of .*\.png"):
        check_output(tmp_path / "fig.mcap", figure=True)
    check_output("/dev/null")                               # a device: written as it is
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError) as e:
        check_output(tmp_path / "f" / "a.png", "--annotate")
    assert str(e.value) == (f"--annotate {tmp_path / 'f' / 'a.png'}: {tmp_path / 'f'} is not a "
                            "folder; pick another place")
    check_output(tmp_path / "new" / "a.png")               # a folder to be made


def test_find_cameras_by_name_namespace_and_depth_info():
    from shiplift_cli.io import find_cameras

    img, info = "sensor_msgs/Image", "sensor_msgs/CameraInfo"
    topics = {"/left/color/image_raw": img, "/left/color/camera_info": info,
              "/left/depth/image_rect_raw": img, "/left/depth/camera_info": info,
              "/right/color/image_raw": img, "/right/color/camera_info": info,
              "/right/aligned_depth_to_color/image_raw": img,
              "/right/depth/image_rect_raw": img}
    left, right = find_cameras(topics)
    assert (left.color, left.depth, left.color_info, left.depth_info, left.aligned) == (
        "/left/color/image_raw", "/left/depth/image_rect_raw", "/left/color/camera_info",
        "/left/depth/camera_info", False)
    # aligned depth is preferred over the raw one of the same camera
    assert (right.depth, right.aligned) == ("/right/aligned_depth_to_color/image_raw", True)
    # by name: colour, depth and camera_info
    (only,) = find_cameras(topics, color="right/color/image_raw")
    assert only.color == "/right/color/image_raw"
    (sel,) = find_cameras(topics, color="right/color/image_raw", depth="depth/image_rect_raw")
    assert sel.depth == "/right/depth/image_rect_raw"
    (inf,) = find_cameras(topics, color="left/color/image_raw", info="depth/camera_info")
    assert inf.color_info == "/left/depth/camera_info"
    # another camera's depth is not this camera's, unless named or the only pair
    two = {"/a/color/image_raw": img, "/b/depth/image_raw": img, "/c/color/image_raw": img}
    assert [c.depth for c in find_cameras(two)] == [None, None]
    assert find_cameras(two, depth="b/depth/image_raw")[0].depth == "/b/depth/image_raw"
    one = {"/a/color/image_raw": img, "/b/depth/image_raw": img}
    assert find_cameras(one)[0].depth == "/b/depth/image_raw"
    assert find_cameras(one)[0].color_info is None
