"""The inference runtime: loading checkpoints, input checks, the call's output."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from marl_land.detection import Detector
from marl_land.detection.yolo import YoloV4Tiny, YoloV4TinyConfig

ANCHORS = [[10, 14], [23, 27], [37, 58], [81, 82], [135, 169], [200, 200]]


def _checkpoint(path, num_classes=1, width=0.25, input_size=128, anchors=ANCHORS, model_classes=None):
    cfg = YoloV4TinyConfig(
        num_classes=model_classes or num_classes, input_size=input_size, width=width,
        anchors=tuple(tuple(map(float, a)) for a in anchors),
    )  # fmt: skip
    torch.manual_seed(0)
    model = YoloV4Tiny(cfg)
    ckpt = {
        "model": model.state_dict(),
        "model_config": {"num_classes": num_classes, "input_size": input_size, "width": width},
        "anchors": anchors,
    }
    torch.save(ckpt, path)
    return path


def test_loads_a_checkpoint_and_returns_boxes_in_image_pixels(tmp_path):
    det = Detector.load(_checkpoint(tmp_path / "w.pt"), conf_threshold=0.0)
    image = np.random.default_rng(0).integers(0, 255, (90, 120, 3), dtype=np.uint8)
    out = det(image)
    assert out, "with no confidence threshold an untrained net still proposes boxes"
    for box, conf in out:
        assert box.shape == (4,) and 0.0 <= conf <= 1.0
        assert -60 < box[0] < 180 and -45 < box[1] < 135  # centres near the image, not the 128 px input
    confs = [c for _, c in out]
    assert confs == sorted(confs, reverse=True)


def test_paper_thresholds_by_default(tmp_path):
    det = Detector.load(_checkpoint(tmp_path / "w.pt"))
    assert (det.conf_threshold, det.iou_threshold) == (0.5, 0.4)
    image = np.zeros((90, 120, 3), np.uint8)
    assert all(conf > 0.5 for _, conf in det(image))


def test_bad_weights_files_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        Detector.load(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="junk.pt: not a loadable weights file"):
        Detector.load(junk)
    torch.save({"weights": 1}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="not a marl_land detector checkpoint"):
        Detector.load(tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="do not fit"):  # says 1 class, weights for 3
        Detector.load(_checkpoint(tmp_path / "c.pt", num_classes=1, model_classes=3))
    with pytest.raises(ValueError, match="anchors"):
        Detector.load(_checkpoint(tmp_path / "a.pt", anchors=ANCHORS[:5]))


@pytest.mark.parametrize(
    "image, what",
    [(np.zeros((90, 120, 3), np.float32), "uint8"), (np.zeros((90, 120), np.uint8), "RGB"),
     (np.zeros((4, 120, 3), np.uint8), "RGB")],
)  # fmt: skip
def test_bad_images_name_the_problem(tmp_path, image, what):
    det = Detector.load(_checkpoint(tmp_path / "w.pt"))
    with pytest.raises(ValueError, match=what):
        det(image)


@pytest.mark.parametrize("renderer", ["tiny", "gl"])
def test_shipped_weights_find_level1_in_a_rendered_frame(renderer: str, monkeypatch):
    import pybullet as p

    from marl_land.detection.boxes import box_iou
    from marl_land.sim.world import World

    if renderer == "gl":
        from marl_land.sim.gl import gl_available

        if not gl_available()[0]:
            pytest.skip("gl renderer unavailable")
    monkeypatch.setenv("MARL_LAND_RENDERER", renderer)
    det = Detector.load()  # agents/weights/level1_yolov4tiny.pt
    with World("paper_lab") as world:
        l1, l2 = world.drones["level_1"], world.drones["level_2"]
        quat = p.getQuaternionFromEuler((0, 0, np.pi / 2))
        p.resetBasePositionAndOrientation(l2.body_id, (0.6, 1.5, 1.0), quat, physicsClientId=world.client)
        p.resetBasePositionAndOrientation(
            l1.body_id, (0.8, 4.0, 1.3), (0, 0, 0, 1), physicsClientId=world.client
        )
        l2.read_state()
        cam = world.cameras["level_2"]
        image, mask = cam.render_with_mask(world.T_world_body("level_2"), world.lighting)
    ys, xs = np.nonzero(mask == l1.body_id)
    truth = np.array([[(xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2, np.ptp(xs) + 1, np.ptp(ys) + 1]])
    found = det(image)
    assert len(found) == 1  # one drone, one box after the paper's NMS
    box, conf = found[0]
    # A match is IoU >= 0.5 (the evaluation's rule). Measured: 0.728 (tiny) and 0.699 (gl), the box 5 px
    # taller than the true one on both (the true mask is identical): 0.6 leaves margin above a match.
    assert conf > 0.5 and box_iou(box[None], truth)[0, 0] > 0.6


def test_inference_size_comes_from_the_checkpoint_and_can_be_overridden(tmp_path):
    from marl_land.detection.detector import resolve_weights

    shipped = Detector.load()
    assert shipped.config.input_size == 416  # chosen on the v2 validation split (MODEL_CARD.md)
    assert Detector.load(input_size=320).config.input_size == 320
    ckpt = torch.load(resolve_weights(None), weights_only=True)
    del ckpt["inference_size"]
    plain = tmp_path / "plain.pt"
    torch.save(ckpt, plain)
    assert Detector.load(plain).config.input_size == ckpt["model_config"]["input_size"] == 320
    for bad in (300, 0, True):
        with pytest.raises(ValueError, match="multiple of 32"):
            Detector.load(input_size=bad)
    ckpt["inference_size"] = 100
    torch.save(ckpt, plain)
    with pytest.raises(ValueError, match="plain.pt: inference_size"):
        Detector.load(plain)


def test_two_class_detector_returns_each_detections_class(tmp_path):
    det = Detector.load(_checkpoint(tmp_path / "w2.pt", num_classes=2), backend="torch", conf_threshold=0.0)
    assert det.class_names == ("level_1", "tello")
    image = np.random.default_rng(2).integers(0, 255, (90, 120, 3), dtype=np.uint8)
    with_classes = det.detect_with_classes(image)
    plain = det(image)  # the (box, confidence) contract is unchanged
    assert with_classes and len(plain) == len(with_classes) == len(det.last_classes)
    for (box, conf), (box_c, conf_c, cls), last in zip(plain, with_classes, det.last_classes, strict=True):
        np.testing.assert_array_equal(box, box_c)
        assert conf == conf_c and cls == last and cls in (0, 1)
    # Each class is the best class score's: its confidence is objectness * that score.
    _, scores, classes = det.candidates_with_classes(image)
    assert set(np.unique(classes)) <= {0, 1} and len(scores) == len(classes)
    # Class-agnostic NMS: the kept boxes are those of the 1-class contract, whatever their class.
    boxes, scores = det.candidates(image)
    from marl_land.detection.nms import nms

    assert len(nms(boxes, scores, 0.0, det.iou_threshold)) == len(plain)


def test_one_class_detector_gives_class_zero(tmp_path):
    det = Detector.load(_checkpoint(tmp_path / "w.pt"), backend="torch", conf_threshold=0.0)
    assert det.class_names == ("level_1",)
    out = det.detect_with_classes(np.zeros((60, 80, 3), np.uint8))
    assert out and {cls for _, _, cls in out} == {0} and (det.last_classes == 0).all()


def test_boxes_are_cut_to_the_image(tmp_path):
    # An untrained net regresses boxes past the border at every threshold; the labels never are.
    det = Detector.load(_checkpoint(tmp_path / "w.pt"), conf_threshold=0.0)
    image = np.random.default_rng(1).integers(0, 255, (90, 120, 3), dtype=np.uint8)
    boxes, scores = det.candidates(image)
    assert len(boxes) > 0
    x1, y1 = boxes[:, 0] - boxes[:, 2] / 2, boxes[:, 1] - boxes[:, 3] / 2
    x2, y2 = boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2
    eps = 1e-9
    assert (x1 >= -eps).all() and (y1 >= -eps).all() and (x2 <= 120 + eps).all() and (y2 <= 90 + eps).all()
    assert (boxes[:, 2] > 0).all() and (boxes[:, 3] > 0).all()
    assert len(scores) == len(boxes)
    for box, _ in det(image):
        assert box[0] - box[2] / 2 >= -1e-4 and box[0] + box[2] / 2 <= 120 + 1e-4  # float32
