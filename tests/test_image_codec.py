"""The one Image / CompressedImage / CameraInfo codec (shiplift_cli.io.decode_image) against
independent encoders: OpenCV's colour conversions and PNG/JPEG writers, numpy byte swaps."""

from __future__ import annotations

from types import SimpleNamespace as NS

import cv2
import numpy as np
import pytest

from shiplift_cli.io import camera_info_from_msg, decode_image, depth_m

RNG = np.random.default_rng(3)
RGB = RNG.integers(0, 256, (4, 6, 3), dtype=np.uint8)


def _msg(enc, a, pad=0, big=False):
    a = np.ascontiguousarray(a)
    if big:
        a = a.astype(a.dtype.newbyteorder(">"))
    h = a.shape[0]
    rows = a.reshape(h, -1).view(np.uint8)
    rows = np.pad(rows, ((0, 0), (0, pad)))
    return NS(encoding=enc, height=h, width=a.shape[1], step=rows.shape[1],
              is_bigendian=int(big), data=rows.tobytes())


@pytest.mark.parametrize("enc,arr", [
    ("rgb8", RGB), ("bgr8", RGB[..., ::-1]),
    ("rgba8", np.dstack([RGB, np.full(RGB.shape[:2], 7, np.uint8)])),
    ("bgra8", np.dstack([RGB[..., ::-1], np.full(RGB.shape[:2], 7, np.uint8)]))])
@pytest.mark.parametrize("pad", [0, 3])
def test_colour_is_rgb_whatever_the_encoding_and_row_padding(enc, arr, pad):
    assert np.array_equal(decode_image(_msg(enc, arr, pad)), RGB)


def test_yuv422_as_opencv_converts_it():
    packed = RNG.integers(0, 256, (4, 6, 2), dtype=np.uint8)
    for enc, code in (("yuv422", cv2.COLOR_YUV2RGB_UYVY), ("yuyv", cv2.COLOR_YUV2RGB_YUY2),
                      ("yuv422_yuy2", cv2.COLOR_YUV2RGB_YUY2)):
        assert np.array_equal(decode_image(_msg(enc, packed, 2)), cv2.cvtColor(packed, code))


@pytest.mark.parametrize("big", [False, True])
def test_depth_units_and_byte_order(big):
    mm = RNG.integers(0, 65535, (3, 5), dtype=np.uint16)
    for enc in ("16UC1", "mono16"):
        out = decode_image(_msg(enc, mm, 2, big))
        assert out.dtype == np.uint16 and np.array_equal(out, mm)
    assert np.allclose(depth_m(mm, 0.001), mm * 0.001, rtol=1e-6)
    f = RNG.random((3, 5)).astype(np.float32)
    f[0, 0] = np.nan
    out = depth_m(decode_image(_msg("32FC1", f, 4, big)))
    assert out[0, 0] == 0 and np.array_equal(out.ravel()[1:], f.ravel()[1:])


def test_compressed_png_jpeg_and_compressed_depth():
    ok, png = cv2.imencode(".png", RGB[..., ::-1])
    assert np.array_equal(decode_image(NS(format="png", data=png.tobytes()),
                                       "sensor_msgs/CompressedImage"), RGB)
    mm = RNG.integers(0, 65535, (3, 5), dtype=np.uint16)
    ok, png16 = cv2.imencode(".png", mm)
    head = b"\0" * 12  # compressed_depth_image_transport's ConfigHeader
    out = decode_image(NS(format="16UC1; compressedDepth png", data=head + png16.tobytes()),
                       "sensor_msgs/CompressedImage")
    assert out.dtype == np.uint16 and np.array_equal(out, mm)
    with pytest.raises(ValueError, match="does not decode"):
        decode_image(NS(format="jpeg", data=b"junk"), "sensor_msgs/CompressedImage")


def test_camera_info_ros1_and_ros2_names():
    K = [600.0, 0, 320, 0, 601, 240, 0, 0, 1]
    hdr = NS(frame_id="cam_optical", stamp=NS(sec=1, nanosec=0))
    ros2 = NS(header=hdr, width=640, height=480, distortion_model="plumb_bob", d=[0.1] * 5,
              k=K, p=K[:3] + [0] + K[3:6] + [0] + K[6:] + [0])
    ros1 = NS(header=hdr, width=640, height=480, distortion_model="plumb_bob", D=[0.1] * 5,
              K=K, P=K[:3] + [0] + K[3:6] + [0] + K[6:] + [0])
    a, b = camera_info_from_msg(ros2), camera_info_from_msg(ros1)
    assert np.array_equal(a.K, b.K) and np.array_equal(a.D, b.D) and a.frame_id == "cam_optical"
    assert a.K[0, 0] == 600 and a.P.shape == (3, 4)


def test_load_image_reads_files_as_stored_or_as_8_bit_bgr(tmp_path):
    """The one image-file reader: colour as 8-bit BGR (grey widened), depth as stored; a
    16-bit image is not a photo, and a PNG cut short is refused before libpng speaks."""
    from shiplift_cli.errors import FileFormatError
    from shiplift_cli.io._image import load_image

    rng = np.random.default_rng(3)
    bgr = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    depth = rng.integers(0, 65535, (20, 30), dtype=np.uint16)
    cv2.imwrite(str(tmp_path / "c.png"), bgr)
    cv2.imwrite(str(tmp_path / "g.png"), bgr[..., 1])
    cv2.imwrite(str(tmp_path / "d.png"), depth)
    np.testing.assert_array_equal(load_image(tmp_path / "c.png"), bgr)  # lossless round trip
    g = load_image(tmp_path / "g.png")
    assert g.shape == (20, 30, 3) and (g == bgr[..., 1:2]).all()
    np.testing.assert_array_equal(load_image(tmp_path / "d.png", depth=True), depth)
    with pytest.raises(FileFormatError, match="uint16"):
        load_image(tmp_path / "d.png")
    data = (tmp_path / "c.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) - 20])
    with pytest.raises(FileFormatError, match="truncated PNG"):
        load_image(tmp_path / "cut.png")
    (tmp_path / "junk.jpg").write_bytes(b"\xff\xd8" + rng.bytes(100))
    with pytest.raises(FileFormatError, match="junk.jpg"):
        load_image(tmp_path / "junk.jpg")
    with pytest.raises(FileFormatError, match="no such image"):
        load_image(tmp_path / "nope.png")
