"""Cameras found by type and encoding (shiplift_cli.io.find_cameras), on the layouts real
recordings use: realsense-ros (aligned and unaligned), the RealSense SDK bag, two cameras."""

from __future__ import annotations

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
