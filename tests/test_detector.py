"""The detector network, loss, training steps, checkpoints and ONNX export."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnxruntime")
pytest.importorskip("safetensors")

sys.path.insert(0, str(Path(__file__).parent))

from _tiny_bricks import write_tiny_dataset  # noqa: E402

from shiplift_cli.errors import FileFormatError  # noqa: E402
from shiplift_cli.vision.detect.infer import letterbox, load_detector, to_tensor  # noqa: E402
from shiplift_cli.vision.detect.model import (  # noqa: E402
    Detector,
    DetectorConfig,
    decode_outputs,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from shiplift_cli.vision.detect.train import BrickData, collate, train_steps  # noqa: E402
from shiplift_cli.vision.detect.yolo_data import Augment, find_split  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny_dataset(tmp_path_factory.mktemp("tiny"), 8, 3, 2)


def _net(seed=0, imgsz=128):
    torch.manual_seed(seed)
    return Detector(DetectorConfig.preset("p", imgsz=imgsz))


def test_output_shapes_strides_8_16_32():
    net = _net().eval()
    outs = net(torch.rand(2, 3, 128, 96))
    assert [tuple(o.shape[2:]) for o in outs] == [(16, 12), (8, 6), (4, 3)]
    assert all(o.shape[1] == 4 * 16 + 3 for o in outs)
    boxes, scores = decode_outputs(outs, net.cfg)
    assert boxes.shape == (2, 16 * 12 + 8 * 6 + 4 * 3, 4) and scores.shape[-1] == 3
    assert (boxes[..., 2] >= boxes[..., 0]).all() and (scores >= 0).all() and (scores <= 1).all()


def test_a_few_optimisation_steps_lower_the_loss(tiny):
    split = find_split(tiny, "train")
    data = BrickData(split, 128, Augment(mosaic=0, scale=0, translate=0, hsv_h=0, hsv_s=0,
                                         hsv_v=0, fliplr=0))
    ims, targets = collate([data[i] for i in range(4)])
    assert ims.shape == (4, 3, 128, 128) and targets.shape[1] == 6 and len(targets) > 0
    torch.set_num_threads(1)  # 2 threads on a loaded 2-core machine are ~10x slower
    losses = train_steps(_net(), ims, targets, 8, lr=0.003)
    assert all(np.isfinite(losses))
    assert losses[-1] < 0.8 * losses[0], losses


def test_augmentation_is_seeded_and_keeps_boxes_inside(tiny):
    split = find_split(tiny, "train")
    a = BrickData(split, 128, Augment(), seed=3)
    b = BrickData(split, 128, Augment(), seed=3)
    for i in range(3):
        (xa, la), (xb, lb) = a[i], b[i]
        assert torch.equal(xa, xb) and torch.equal(la, lb)
        if len(la):
            assert (la[:, 1:] >= 0).all() and (la[:, 1:] <= 128).all()
    a.epoch = 1
    assert not torch.equal(a[0][0], b[0][0])


def test_checkpoint_round_trip_and_export_give_the_same_outputs(tmp_path):
    net = _net(1).eval()
    with torch.no_grad():  # spread the class scores so detections exist
        for c in net.head.cls:
            c[-1].bias.fill_(0.0)
    ck = tmp_path / "m.safetensors"
    save_checkpoint(ck, net.state_dict(), net.cfg, {"note": "test"})
    assert json.loads((tmp_path / "m.json").read_text())["meta"] == {"note": "test"}
    net2, meta = load_checkpoint(ck)
    assert meta == {"note": "test"}
    x = torch.rand(1, 3, 128, 128)
    with torch.no_grad():
        for a, b in zip(net(x), net2(x)):
            torch.testing.assert_close(a, b)
    from shiplift_cli.vision.detect.infer import export_onnx

    onnx_path = export_onnx(ck, tmp_path / "m.onnx", imgsz=128)
    d_onnx = load_detector(onnx_path, threads=1)
    d_torch = load_detector(ck, threads=1)
    assert d_onnx.imgsz == 128 and d_onnx.names == ("red", "green", "blue")
    img = np.random.default_rng(0).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    xb = to_tensor([letterbox(img, 128)[0]])
    ro, rt = d_onnx.raw(xb), d_torch.raw(xb)
    np.testing.assert_allclose(ro[..., :4], rt[..., :4], atol=2e-3)
    np.testing.assert_allclose(ro[..., 4:], rt[..., 4:], atol=1e-4)
    # (detections of the two backends are compared box for box on the shipped model, in
    # test_detector_shipped.py: an untrained net's near-tied scores make that test meaningless)


def test_bad_checkpoints_fail_cleanly(tmp_path):
    import pickle

    p = tmp_path / "evil.safetensors"
    p.write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(FileFormatError, match="not a safetensors checkpoint"):
        read_checkpoint(p)
    from safetensors.torch import save_file

    q = tmp_path / "plain.safetensors"
    save_file({"w": torch.zeros(2)}, str(q))
    with pytest.raises(FileFormatError, match="without a shiplift detector config"):
        read_checkpoint(q)
    r = tmp_path / "mismatch.safetensors"
    save_checkpoint(r, {"w": torch.zeros(2)}, DetectorConfig())
    with pytest.raises(FileFormatError, match="do not match"):
        load_checkpoint(r)
    o = tmp_path / "bad.onnx"
    o.write_bytes(b"not onnx")
    with pytest.raises(FileFormatError, match="not a readable ONNX"):
        load_detector(o)
    with pytest.raises(FileFormatError, match="no such"):
        load_detector(tmp_path / "missing.onnx")


def test_time_limit_cuts_the_planned_epochs():
    from shiplift_cli.vision.detect.train import EpochResult, TrainConfig, planned_epochs

    h = [EpochResult(1, 30, 1, 1, 1, 0.001, 50.0, 20.0, None, 10.0)]  # 60 s per epoch
    assert planned_epochs(TrainConfig(data=".", epochs=30), h) == 30
    assert planned_epochs(TrainConfig(data=".", epochs=30, time_limit=10), h) == 10
    assert planned_epochs(TrainConfig(data=".", epochs=30, time_limit=0.5), h) == 1
    assert planned_epochs(TrainConfig(data=".", epochs=5, time_limit=100), h) == 5


def test_the_model_carries_its_operating_confidence(tmp_path):
    """The checkpoint's best-F1 confidence (chosen on its val split by 'shiplift train') goes
    into the ONNX metadata and becomes the detector's threshold; an explicit conf wins; a model
    without one (the shipped run 14) keeps DEFAULT_CONF; a broken value is refused."""
    import onnx

    from shiplift_cli.errors import FileFormatError
    from shiplift_cli.vision.detect.infer import DEFAULT_CONF, default_model_path, export_onnx

    net = _net(1).eval()
    ck = tmp_path / "m.safetensors"
    save_checkpoint(ck, net.state_dict(), net.cfg, {"metrics": {"operating_conf": 0.4}})
    path = export_onnx(ck, tmp_path / "m.onnx", imgsz=128)
    assert load_detector(path, threads=1).conf == 0.4
    assert load_detector(ck, threads=1).conf == 0.4           # the torch backend reads it too
    assert load_detector(path, threads=1, conf=0.1).conf == 0.1
    assert export_onnx(ck, tmp_path / "m2.onnx", imgsz=128, conf=0.3) and \
        load_detector(tmp_path / "m2.onnx", threads=1).conf == 0.3
    assert load_detector(default_model_path(), threads=1).conf == DEFAULT_CONF == 0.25
    m = onnx.load(str(path))
    for p in m.metadata_props:
        if p.key == "conf":
            p.value = "1.5"
    onnx.save(m, str(tmp_path / "bad.onnx"))
    with pytest.raises(FileFormatError, match="operating confidence"):
        load_detector(tmp_path / "bad.onnx", threads=1)
