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


C = "sensor_msgs/CompressedImage"


@pytest.mark.parametrize("order", ["rgb", "bgr"])
def test_compressed_colour_grey_and_alpha_in_either_order(order):
    """PNG colour, grey and BGRA through OpenCV's own encoder: colour comes in the order asked,
    alpha dropped, grey stays (H, W)."""
    want = RGB if order == "rgb" else RGB[..., ::-1]
    ok, png = cv2.imencode(".png", RGB[..., ::-1])
    assert np.array_equal(decode_image(NS(format="png", data=png.tobytes()), C, order), want)
    bgra = np.dstack([RGB[..., ::-1], np.full(RGB.shape[:2], 9, np.uint8)])
    ok, png4 = cv2.imencode(".png", bgra)
    out = decode_image(NS(format="rgba8; png compressed", data=png4.tobytes()), C, order)
    assert out.shape == RGB.shape and np.array_equal(out, want)
    ok, grey = cv2.imencode(".png", RGB[..., 0])
    g = decode_image(NS(format="mono8; png compressed", data=grey.tobytes()), C, order)
    assert g.ndim == 2 and np.array_equal(g, RGB[..., 0])
    # a data list (as some decoders give) decodes as its bytes; bytearray as bytes
    assert np.array_equal(decode_image(NS(format="png", data=list(png.tobytes())), C, order), want)


def test_compressed_depth_header_is_skipped_only_for_compressed_depth():
    mm = RNG.integers(0, 65535, (3, 5), dtype=np.uint16)
    ok, png16 = cv2.imencode(".png", mm)
    # the same PNG without the 12-byte header under a plain format decodes as it is
    out = decode_image(NS(format="16UC1; png compressed", data=png16.tobytes()), C)
    assert out.dtype == np.uint16 and np.array_equal(out, mm)
    # compressedDepth with the header, any case
    for fmt in ("16UC1; compressedDepth png", "16uc1; COMPRESSEDDEPTH"):
        out = decode_image(NS(format=fmt, data=b"\1" * 12 + png16.tobytes()), C)
        assert np.array_equal(out, mm)
    with pytest.raises(ValueError, match=r"^compressed image \(unknown format\) does not decode$"):
        decode_image(NS(format="", data=b""), C)
    with pytest.raises(ValueError, match=r"^compressed image \(16UC1; compressedDepth\) does not "):
        decode_image(NS(format="16UC1; compressedDepth", data=b"\0" * 12), C)
    with pytest.raises(ValueError, match=r"\(png\) does not decode"):
        decode_image(NS(format="png", data=b""), C)


def test_depth_m_scales_integers_and_clears_non_finite_floats():
    mm = np.array([[0, 1, 65535]], dtype=np.uint16)
    d = depth_m(mm)
    assert d.dtype == np.float32 and np.array_equal(d, np.float32([[0, 0.001, 65.535]]))
    np.testing.assert_allclose(depth_m(mm, 0.0001), [[0, 1e-4, 6.5535]], rtol=2e-7)
    assert np.array_equal(depth_m(np.int32([[2]]), 0.5), np.float32([[1.0]]))
    f = np.array([[1.5, np.nan, np.inf, -np.inf]], dtype=np.float32)
    out = depth_m(f, depth_scale=1000.0)            # floats are metres: no scale
    assert out.dtype == np.float32 and np.array_equal(out, np.float32([[1.5, 0, 0, 0]]))
    assert np.isnan(f[0, 1])                        # the input is left alone
    assert depth_m(np.float64([[2.0]])).dtype == np.float32


def test_load_image_colour_flags_alpha_and_empty_files(tmp_path):
    from shiplift_cli.errors import FileFormatError
    from shiplift_cli.io._image import load_image

    bgra = np.dstack([RGB[..., ::-1], np.full(RGB.shape[:2], 9, np.uint8)])
    cv2.imwrite(str(tmp_path / "a.png"), bgra)
    c = load_image(tmp_path / "a.png")
    assert c.shape == RGB.shape and np.array_equal(c, RGB[..., ::-1])   # BGR, alpha dropped
    assert load_image(tmp_path / "a.png", depth=True).shape == bgra.shape  # as stored
    f = np.float32(RNG.random((4, 6)))
    cv2.imwrite(str(tmp_path / "f.tiff"), f)
    assert np.array_equal(load_image(tmp_path / "f.tiff", depth=True), f)
    cv2.imwrite(str(tmp_path / "c16.png"), np.uint16(RGB) * 257)
    with pytest.raises(FileFormatError, match=r"c16.png: a uint16 image, not an 8-bit colour "
                                              r"photo \(a depth image\? give it as depth, e.g. "
                                              r"estimate-pose --depth\)$"):
        load_image(tmp_path / "c16.png")
    (tmp_path / "e.png").write_bytes(b"")
    with pytest.raises(FileFormatError, match=r"e.png: not a readable image \(corrupt or "
                                              r"unsupported format\)$"):
        load_image(tmp_path / "e.png")
    with pytest.raises(FileFormatError, match=f"^{tmp_path}: no such image; check the path$"):
        load_image(tmp_path)
    # the IEND chunk may sit anywhere in the last 64 KiB (a PNG with trailing bytes is fine)
    data = (tmp_path / "a.png").read_bytes()
    (tmp_path / "t.png").write_bytes(data + b"\0" * 1000)
    assert np.array_equal(load_image(tmp_path / "t.png"), c)
    (tmp_path / "cut.png").write_bytes(data[:-12])
    with pytest.raises(FileFormatError, match=r"cut.png: truncated PNG \(no IEND chunk\); copy "
                                              "the file again$"):
        load_image(tmp_path / "cut.png")


# ------------------------------------------------------------ every encoding, every order

def _raw(enc, a, big=False, pad=0):
    a = np.ascontiguousarray(a)
    if big:
        a = a.astype(a.dtype.newbyteorder(">"))
    h = a.shape[0]
    rows = np.pad(a.reshape(h, -1).view(np.uint8), ((0, 0), (0, pad)))
    return NS(encoding=enc, height=h, width=a.shape[1], step=rows.shape[1],
              is_bigendian=int(big), data=rows.tobytes())


@pytest.mark.parametrize("order", ["rgb", "bgr"])
@pytest.mark.parametrize("shape", [(1, 1), (1, 4), (3, 1), (5, 6)])
def test_every_raw_encoding_against_opencv_and_numpy(order, shape):
    """Each encoding of the table through decode_image against what OpenCV's conversions or
    a plain reshape give, in both orders, down to 1x1 images."""
    h, w = shape
    rng = np.random.default_rng(h * 10 + w)
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    alpha = rng.integers(0, 256, (h, w, 1), dtype=np.uint8)
    want = rgb if order == "rgb" else rgb[..., ::-1]
    for enc, arr in [("rgb8", rgb), ("RGB8", rgb), ("bgr8", rgb[..., ::-1]),
                     ("8UC3", rgb[..., ::-1]), ("rgba8", np.dstack([rgb, alpha])),
                     ("bgra8", np.dstack([rgb[..., ::-1], alpha]))]:
        out = decode_image(_raw(enc, arr, pad=1), order=order)
        assert out.shape == (h, w, 3) and out.dtype == np.uint8, enc
        assert np.array_equal(out, want), enc
        assert out.flags.c_contiguous
    grey = rgb[..., 0]
    for enc in ("mono8", "8UC1"):
        assert np.array_equal(decode_image(_raw(enc, grey), order=order), grey)
    mm = rng.integers(0, 65535, (h, w), dtype=np.uint16)
    for enc in ("16UC1", "mono16"):
        for big in (False, True):
            out = decode_image(_raw(enc, mm, big=big, pad=2), order=order)
            assert out.dtype == np.uint16 and np.array_equal(out, mm), (enc, big)
    f = rng.random((h, w)).astype(np.float32)
    out = decode_image(_raw("32FC1", f, big=True), order=order)
    assert out.dtype == np.float32 and np.array_equal(out, f)


@pytest.mark.parametrize("order", ["rgb", "bgr"])
def test_packed_422_as_opencv_converts_it(order):
    rng = np.random.default_rng(5)
    packed = rng.integers(0, 256, (3, 4, 2), dtype=np.uint8)
    for enc, code in [("yuv422", cv2.COLOR_YUV2RGB_UYVY), ("UYVY", cv2.COLOR_YUV2RGB_UYVY),
                      ("yuv422_yuy2", cv2.COLOR_YUV2RGB_YUY2), ("yuyv", cv2.COLOR_YUV2RGB_YUY2)]:
        want = cv2.cvtColor(packed, code)
        out = decode_image(_raw(enc, packed), order=order)
        assert np.array_equal(out, want if order == "rgb" else want[..., ::-1]), enc
    with pytest.raises(ValueError, match=r"^uyvy image of odd width 3: 4:2:2 needs an even width$"):
        decode_image(_raw("uyvy", packed[:, :3]))


def test_raw_frames_that_do_not_fit_their_size_are_named():
    rgb = np.zeros((2, 3, 3), np.uint8)
    m = _raw("rgb8", rgb)
    for kw, words in [({"height": 0}, "3x0 rgb8 image with step 9 needs 0 bytes, has 18"),
                      ({"width": 0}, "0x2 rgb8 image with step 9 needs 18 bytes, has 18"),
                      ({"step": 8}, "3x2 rgb8 image with step 8 needs 18 bytes, has 18"),
                      ({"data": m.data[:-1]}, "3x2 rgb8 image with step 9 needs 18 bytes, has 17"),
                      ({"height": 3}, "3x3 rgb8 image with step 9 needs 27 bytes, has 18")]:
        bad = NS(**{**vars(m), **kw})
        with pytest.raises(ValueError) as e:
            decode_image(bad)
        assert str(e.value) == words
    with pytest.raises(LookupError) as e:
        decode_image(NS(**{**vars(m), "encoding": "bayer_rggb8"}))
    assert str(e.value) == ("unsupported encoding 'bayer_rggb8' (supported: " +
                            ", ".join(__import__("shiplift_cli.io._image", fromlist=["x"])
                                      .RAW_ENCODINGS) + ", or CompressedImage)")
    # data as a list of ints (some decoders give one) decodes as its bytes
    lst = NS(**{**vars(m), "data": list(m.data)})
    assert np.array_equal(decode_image(lst), rgb)


def test_image_kind_of_every_encoding():
    from shiplift_cli.io._image import RAW_ENCODINGS, image_kind

    kinds = {e: image_kind(e.upper()) for e in RAW_ENCODINGS}
    assert {e for e, k in kinds.items() if k == "depth"} == {"16uc1", "mono16", "32fc1"}
    assert {e for e, k in kinds.items() if k == "mono"} == {"mono8", "8uc1"}
    assert all(k == "color" for e, k in kinds.items()
               if e not in ("16uc1", "mono16", "32fc1", "mono8", "8uc1"))
    assert image_kind("bayer_rggb8") == "unknown" and image_kind("") == "unknown"


def test_swap_rb_channels_alpha_and_other_dtypes():
    from shiplift_cli.io._image import swap_rb

    rng = np.random.default_rng(2)
    a = rng.integers(0, 256, (4, 5, 4), dtype=np.uint8)
    out = swap_rb(a)                                    # alpha dropped
    assert out.shape == (4, 5, 3) and np.array_equal(out, a[..., 2::-1]) and out.flags.c_contiguous
    b = a[:, ::2, :3]                                   # not contiguous
    assert np.array_equal(swap_rb(b), b[..., ::-1])
    f = rng.random((3, 2, 3)).astype(np.float32)       # not uint8: numpy's copy
    assert np.array_equal(swap_rb(f), f[..., ::-1]) and swap_rb(f).dtype == np.float32
    f4 = rng.random((3, 2, 4))
    assert np.array_equal(swap_rb(f4), f4[..., 2::-1])
    threads = cv2.getNumThreads()
    swap_rb(a)
    assert cv2.getNumThreads() == threads               # OpenCV's pool left as it was


def test_camera_info_projection_and_its_fallback():
    K = [500.0, 0, 320, 0, 501, 240, 0, 0, 1]
    hdr = NS(frame_id="cam_optical", stamp=NS(sec=1, nanosec=0))
    P = [400.0, 0, 300, 1.5, 0, 401, 200, 0, 0, 0, 1, 0]
    info = camera_info_from_msg(NS(header=hdr, width=640, height=480, distortion_model="rational",
                                   d=[1, 2, 3, 4, 5, 6, 7, 8], k=K, p=P))
    assert info.P.shape == (3, 4) and info.P[0, 3] == 1.5 and info.P[1, 1] == 401
    assert info.K.dtype == float and info.D.tolist() == [1, 2, 3, 4, 5, 6, 7, 8]
    assert (info.width, info.height, info.distortion_model) == (640, 480, "rational")
    no_p = camera_info_from_msg(NS(header=hdr, width=64, height=48, distortion_model="plumb_bob",
                                   d=[], k=K, p=[]))
    assert np.array_equal(no_p.P, np.hstack([np.reshape(K, (3, 3)), np.zeros((3, 1))]))
    with pytest.raises(ValueError, match=r"^camera_info K has 4 values, not 9$"):
        camera_info_from_msg(NS(header=hdr, width=1, height=1, distortion_model="", d=[],
                                k=[1, 2, 3, 4], p=[]))
