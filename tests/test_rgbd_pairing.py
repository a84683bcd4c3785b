"""RGB-D pairing (``io.rgbd.iter_rgbd``) as a property: on random colour and depth streams
(their own rates, jitter, drops, depth stamped before or after colour, detections), every
colour frame gets the depth frame a brute-force search calls nearest within the tolerance, or
an error naming the gap; the default tolerance is half the slower stream's median period. The
layout is realsense-ros's (``/camera/camera/color/image_raw``, ``aligned_depth_to_color``,
16UC1 millimetres); each depth frame's value encodes its index, so the pairing can be read
back from the pixels."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.errors import FileFormatError
from shiplift_cli.io import open_mcap_writer
from shiplift_cli.io._mcap import header
from shiplift_cli.io._ros import camera_info_msg, image_msg
from shiplift_cli.io.rgbd import boxes_from_detections, iter_rgbd, stream_period, sync_tolerance
from shiplift_cli.vision.sources import detection_array_msg

NS = "/camera/camera"
K = np.array([[20.0, 0, 4], [0, 20.0, 3], [0, 0, 1]])
OPT = "camera_color_optical_frame"


class _Det:
    def __init__(self, box, score, name):
        self.box, self.score, self.name = box, score, name


def _write(path, t_col, t_dep, *, info_at=0, t_det=None, log_order="stamp"):
    """Colour frames at stamps t_col (pixel (0,0) blue = index), depth at t_dep (value =
    1000 + index mm), camera_info before colour frame ``info_at``, detections at t_det (one box
    whose width is 10 + index)."""
    msgs = []
    for i, t in enumerate(t_col):
        im = np.zeros((6, 8, 3), np.uint8)
        im[0, 0] = (i % 256, 7, 9)
        msgs.append((t, f"{NS}/color/image_raw", "sensor_msgs/Image", image_msg(im, "rgb8", t, OPT)))
        if i == info_at:
            msgs.append((t - 1e-6, f"{NS}/color/camera_info", "sensor_msgs/CameraInfo",
                         camera_info_msg(K, [0.0] * 5, 8, 6, "plumb_bob", t, OPT)))
    for j, t in enumerate(t_dep):
        d = np.full((6, 8), 1000 + j, np.uint16)
        msgs.append((t, f"{NS}/aligned_depth_to_color/image_raw", "sensor_msgs/Image",
                     image_msg(d, "16UC1", t, OPT)))
    for k, t in enumerate(t_det or ()):
        stamp = header(t, OPT)["stamp"]
        msgs.append((t + 0.002, f"{NS}/color/detections", "vision_msgs/Detection2DArray",
                     detection_array_msg([_Det((1, 1, 11 + k, 4), 0.5 + k / 1000, "red")],
                                         stamp, OPT)))
    # another node's topic without a header (a reader must not decode what it does not need)
    msgs.append((t_col[0], "/wind", "geometry_msgs/Vector3", {"x": 1.0, "y": 2.0, "z": 0.0}))
    msgs.sort(key=lambda m: m[0])
    with open_mcap_writer(path) as w:
        for t, topic, ty, msg in msgs:
            w.write(topic, ty, msg, t)
    return path


def _truth(t_col, t_dep, tol):
    out = []
    for t in t_col:
        d = np.abs(np.asarray(t_dep) - t)
        j = int(np.argmin(d)) if len(d) else None
        out.append(j if j is not None and d[j] <= tol + 1e-9 else None)
    return out


streams = st.fixed_dictionaries({
    "n": st.integers(2, 25),
    "col_rate": st.sampled_from([6.0, 15.0, 30.0]),
    "dep_rate": st.sampled_from([6.0, 15.0, 30.0, 60.0]),
    "offset": st.floats(-0.03, 0.03),
    "jitter": st.floats(0.0, 0.004),
    "drop": st.lists(st.booleans(), min_size=60, max_size=60),
    "seed": st.integers(0, 2**16),
    "tol": st.floats(0.004, 0.06),
})


@given(s=streams)
@settings(max_examples=25, deadline=None)
def test_every_frame_gets_the_nearest_depth_within_the_tolerance(s, tmp_path_factory):
    rng = np.random.default_rng(s["seed"])
    t_col = 100.0 + np.arange(s["n"]) / s["col_rate"] + rng.uniform(0, s["jitter"], s["n"])
    m = int(s["n"] * s["dep_rate"] / s["col_rate"]) + 2
    t_dep = 100.0 + s["offset"] + np.arange(m) / s["dep_rate"] + rng.uniform(0, s["jitter"], m)
    keep = np.array([not d for d in (s["drop"] * (m // 60 + 1))[:m]])
    keep[:2] = True                                            # the first stamps exist
    t_dep = t_dep[keep]
    p = _write(tmp_path_factory.mktemp("r") / "r.mcap", t_col, t_dep)
    tol = s["tol"]
    frames = list(iter_rgbd(p, tol_s=tol))
    assert [f.index for f in frames] == list(range(s["n"]))
    want = _truth(t_col, t_dep, tol)
    for f, j, t in zip(frames, want, t_col):
        if np.any(np.abs(np.abs(t_dep - t) - tol) < 2e-9):
            continue                                   # on the boundary (to the ns): either
        if j is None:
            assert f.error.startswith(f"frame {f.index}: no depth frame within ") and \
                "; --sync-tolerance" in f.error
            assert f.gap_s == pytest.approx(np.min(np.abs(t_dep - t)), abs=2e-9)
            assert f.tol_s == pytest.approx(tol, abs=1e-9) and f.depth_m is None
        else:
            assert f.error is None, f.error
            assert int(f.color_bgr[0, 0, 2]) == f.index % 256      # BGR: red channel last
            got = int(round(f.depth_m[0, 0] * 1000)) - 1000
            # equal distances (within a ns) may go either way
            assert got == j or abs(abs(t_dep[got] - t) - abs(t_dep[j] - t)) < 2e-9
            assert f.stamp_s == pytest.approx(t, abs=1e-9) and f.frame_id == OPT
            assert np.array_equal(f.K, K) and f.camera == "/camera/camera"


@pytest.mark.parametrize("col_rate,dep_rate", [(30, 15), (15, 30), (6, 60), (30, 30)])
def test_the_default_tolerance_is_half_the_slower_period(tmp_path, col_rate, dep_rate):
    t_col = 20.0 + np.arange(24) / col_rate
    t_dep = 20.0 + np.arange(int(24 * dep_rate / col_rate)) / dep_rate + 0.0011
    t_dep = np.delete(t_dep, [8, 9, 10])          # a gap after the first stamps
    p = _write(tmp_path / "a.mcap", t_col, t_dep)
    tol = 0.5 / min(col_rate, dep_rate)
    frames = list(iter_rgbd(p))
    want = _truth(t_col, t_dep, tol)
    for f, j in zip(frames, want):
        assert (f.error is None) == (j is not None), (f.index, f.error)
        if f.error:
            assert f.tol_s == pytest.approx(tol, abs=2e-9)
            assert f"no depth frame within {tol * 1e3:.0f} ms" in f.error


def test_a_given_tolerance_and_the_frames_before_camera_info(tmp_path):
    t_col = 10.0 + np.arange(4) / 10
    t_dep = t_col + 0.03
    p = _write(tmp_path / "a.mcap", t_col, t_dep, info_at=2)
    frames = list(iter_rgbd(p, tol_s=0.031))
    # a frame paired before the first camera_info has none; one still waiting for its depth
    # when it comes gets it
    assert [f.error for f in frames] == ["frame 0: no camera_info yet", None, None, None]
    assert frames[0].K is None and np.array_equal(frames[1].K, K)
    narrow = list(iter_rgbd(p, tol_s=0.029))
    assert [f.error for f in narrow[2:]] == [f"frame {i}: no depth frame within 29 ms (nearest "
                                             "30 ms away); --sync-tolerance" for i in (2, 3)]
    # depth scale: integer depth times metres per unit
    f = list(iter_rgbd(p, tol_s=0.031, depth_scale=0.0001))[1]
    assert f.depth_m.dtype == np.float32 and f.depth_m[0, 0] == pytest.approx(0.1001, rel=1e-6)


def test_detections_pair_by_stamp(tmp_path):
    t_col = 5.0 + np.arange(5) / 15
    p = _write(tmp_path / "a.mcap", t_col, t_col + 0.001, t_det=[t_col[0], t_col[1], t_col[3],
                                                                t_col[4]])
    frames = list(iter_rgbd(p, detections=True))
    assert frames[2].error == "frame 2: no recorded detections"
    widths = [None if f.error else f.boxes[0, 2] - f.boxes[0, 0] for f in frames]
    assert widths == [10, 11, None, 12, 13]
    assert frames[3].classes == ("red",) and frames[3].scores == pytest.approx((0.502,))


def test_boxes_from_detections_without_hypotheses():
    from types import SimpleNamespace as S

    box = S(center=S(position=S(x=10.0, y=20.0)), size_x=4.0, size_y=6.0)
    msg = S(detections=[S(bbox=box, results=[]),
                        S(bbox=box, results=[S(hypothesis=S(class_id=3, score=0.25))])])
    boxes, classes, scores = boxes_from_detections(msg)
    assert boxes.tolist() == [[8, 17, 12, 23]] * 2 and classes == ("", "3")
    assert scores == (0.0, 0.25)
    empty = boxes_from_detections(S(detections=[]))
    assert empty[0].shape == (0, 4) and empty[1:] == ((), ())


def test_stream_period_and_tolerance_rules():
    assert stream_period([3.0, 1.0, 2.0, 2.0, 5.0]) == 1.0       # sorted, repeats dropped
    assert stream_period([1.0]) is None and stream_period([2.0, 2.0]) is None
    assert sync_tolerance([0, 0.1, 0.2], [0, 0.05, 0.1]) == pytest.approx(0.05)
    assert sync_tolerance([0.0], [], fallback=0.3) == 0.3
    assert sync_tolerance() == 0.02


def test_a_damaged_recording_names_the_byte_after_the_frames_it_gave(tmp_path):
    t = 1.0 + np.arange(800) / 30                  # several 128 KiB chunks
    p = _write(tmp_path / "a.mcap", t, t)
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(FileFormatError, match=r"^.*cut.mcap: truncated at byte \d+ of \d+"):
        list(iter_rgbd(cut))
    with pytest.raises(FileFormatError, match="not an image folder"):
        list(iter_rgbd(tmp_path))
    # the middle overwritten, the summary intact: the frames before the damage come, then the
    # error names the byte and how many frames were given
    import io

    from mcap.reader import make_reader

    chunks = make_reader(io.BytesIO(data)).get_summary().chunk_indexes
    assert len(chunks) >= 3
    at = chunks[1].chunk_start_offset + chunks[1].chunk_length // 2   # inside chunk 1's data
    bad = bytearray(data)
    bad[at: at + 200] = b"\xff" * 200
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(bytes(bad))
    got = []
    with pytest.raises(FileFormatError) as e:
        for f in iter_rgbd(corrupt):
            got.append(f)
    assert got and all(f.error is None for f in got)
    assert str(e.value).startswith("corrupt at byte ") and str(e.value).endswith(
        f" of {len(data)} ({len(got)} frames before it not used)")


def test_depth_exactly_the_tolerance_away_pairs(tmp_path):
    t_col = 8.0 + np.arange(3) * 0.125                 # binary fractions: exact nanoseconds
    p = _write(tmp_path / "a.mcap", t_col, t_col + 0.03125)
    assert all(f.error is None for f in iter_rgbd(p, tol_s=0.03125))
    assert all(f.error for f in iter_rgbd(p, tol_s=0.03124))


# ---------------------------------------------------------------- topics and frame fields

def test_pick_rgbd_topics_names_what_is_missing():
    from shiplift_cli.io.rgbd import pick_rgbd_topics

    img, info = "sensor_msgs/Image", "sensor_msgs/CameraInfo"
    full = {f"{NS}/color/image_raw": img, f"{NS}/color/camera_info": info,
            f"{NS}/aligned_depth_to_color/image_raw": img,
            f"{NS}/color/detections": "vision_msgs/Detection2DArray",
            "/bricks/detections": "vision_msgs/Detection2DArray"}
    enc = {f"{NS}/color/image_raw": "rgb8", f"{NS}/aligned_depth_to_color/image_raw": "16UC1"}
    (cam,) = pick_rgbd_topics(full, None, None, True, enc)
    assert cam == (f"{NS}/color/image_raw", f"{NS}/aligned_depth_to_color/image_raw",
                   f"{NS}/color/camera_info", f"{NS}/color/detections", None, "/camera/camera")
    for args, words in [
        (({"/a": "nav_msgs/Path", "/b": "tf2_msgs/TFMessage"}, None, None, False),
         "no colour image topic; topics: /a, /b"),
        (({}, None, None, False), "no colour image topic; topics: none"),
        ((full, "infra/image_raw", None, False),
         "no colour image topic ending with 'infra/image_raw'; topics: /bricks/detections, "),
        (({f"{NS}/color/image_raw": img}, None, None, False),
         f"no aligned depth topic for {NS}/color/image_raw (an image in 16UC1, mono16 or 32FC1); "
         "pass --depth-topic"),
        ((full, None, "nope/image_raw", False),
         f"no aligned depth topic for {NS}/color/image_raw ending with 'nope/image_raw' (an "),
        (({k: v for k, v in full.items() if v != info}, None, None, False),
         f"no sensor_msgs/CameraInfo topic for {NS}/color/image_raw's K; pass --info-topic"),
        (({k: v for k, v in full.items() if k != f"{NS}/color/detections"}, None, None, True),
         f"no vision_msgs/Detection2DArray topic for {NS}/color/image_raw: record detections "
         "first (shiplift detect) or run 'shiplift batch pipeline'"),
    ]:
        with pytest.raises(FileFormatError) as e:
            pick_rgbd_topics(*args, encodings=enc)
        assert str(e.value).startswith(words), (str(e.value), words)
    # a named colour topic; the encodings decide which image is depth
    renamed = {"/cam/rgb": img, "/cam/rgb/info": info, "/cam/z": img}
    (cam,) = pick_rgbd_topics(renamed, "rgb", None, False, {"/cam/rgb": "bgr8", "/cam/z": "32FC1"})
    assert cam[:3] == ("/cam/rgb", "/cam/z", "/cam/rgb/info")


def test_frame_fields_distortion_and_the_camera_pose_from_tf(tmp_path):
    from shiplift_cli.io._ros import tf_msg
    from shiplift_cli.spatial import H_from_eta

    t_col = 3.0 + np.arange(3) / 10
    p = tmp_path / "a.mcap"
    H_m_c = H_from_eta(np.array([1.0, 2.0, 0.5, 0.1, -0.2, 0.3]))
    with open_mcap_writer(p) as w:
        w.write("/tf_static", "tf2_msgs/TFMessage", tf_msg(2.9, [("map", OPT, H_m_c)]), 2.9)
        for i, t in enumerate(t_col):
            D = [0.1, 0.2, 0.0, 0.0, 0.3] if i < 2 else [0.1, 0.2, 0.3]   # 3: not a model's
            w.write(f"{NS}/color/camera_info", "sensor_msgs/CameraInfo",
                    camera_info_msg(K, D, 8, 6, "plumb_bob", t, OPT), t - 1e-3)
            w.write(f"{NS}/color/image_raw", "sensor_msgs/Image",
                    image_msg(np.zeros((6, 8, 3), np.uint8), "rgb8", t, OPT), t + 0.004)
            w.write(f"{NS}/aligned_depth_to_color/image_raw", "sensor_msgs/Image",
                    image_msg(np.full((6, 8), 700, np.uint16), "16UC1", t, OPT), t + 0.005)
    frames = list(iter_rgbd(p, map_frame="map"))
    assert [f.error for f in frames] == [None] * 3
    f0 = frames[0]
    # the log time: its header stamp (the one rule of every shiplift writer)
    assert f0.topic == f"{NS}/color/image_raw" and f0.t_s == pytest.approx(3.0, abs=1e-9)
    assert f0.D.tolist() == [0.1, 0.2, 0.0, 0.0, 0.3] and frames[2].D is None
    np.testing.assert_allclose(f0.H_m_c, H_m_c, atol=1e-12)
    assert all(f.H_m_c is None for f in iter_rgbd(p))            # not asked for
    assert all(f.H_m_c is None for f in iter_rgbd(p, map_frame="odom"))   # not connected
    np.testing.assert_allclose(f0.depth_m, 0.7, rtol=2e-7)      # 700 units x 0.001 m


def test_frames_that_cannot_be_used_say_why(tmp_path):
    p = tmp_path / "a.mcap"
    t = 4.0
    with open_mcap_writer(p) as w:
        w.write(f"{NS}/color/camera_info", "sensor_msgs/CameraInfo",
                camera_info_msg(K, [0.0] * 5, 8, 6, "plumb_bob", t, OPT), t)
        bad = image_msg(np.zeros((6, 8, 3), np.uint8), "rgb8", t, OPT)
        bad["data"] = bad["data"][:-5]
        w.write(f"{NS}/color/image_raw", "sensor_msgs/Image", bad, t)           # too short
        w.write(f"{NS}/aligned_depth_to_color/image_raw", "sensor_msgs/Image",
                image_msg(np.zeros((6, 8), np.uint16), "16UC1", t, OPT), t)
        t2 = t + 0.1
        w.write(f"{NS}/color/image_raw", "sensor_msgs/Image",
                image_msg(np.zeros((6, 8, 3), np.uint8), "rgb8", t2, OPT), t2)
        w.write(f"{NS}/aligned_depth_to_color/image_raw", "sensor_msgs/Image",
                image_msg(np.zeros((3, 4), np.uint16), "16UC1", t2, OPT), t2)   # other size
    a, b = iter_rgbd(p, tol_s=0.01)
    assert a.error == (f"{NS}/color/image_raw frame 0: 8x6 rgb8 image with step 24 needs 144 "
                       "bytes, has 139")
    assert a.topic == f"{NS}/color/image_raw" and np.array_equal(a.K, K) and a.color_bgr is None
    assert b.error == (f"frame 1: depth (3, 4) is not aligned to colour (6, 8) and "
                       f"{NS}/aligned_depth_to_color/image_raw has no camera_info to register it "
                       "with")
