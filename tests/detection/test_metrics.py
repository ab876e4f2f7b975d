"""COCO-style single-class AP against pycocotools' COCOeval itself."""

from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pytest

from marl_land.detection import average_precision, map50, map50_95, pr_curve, precision_recall_at

pytest.importorskip("pycocotools")
from pycocotools.coco import COCO  # noqa: E402
from pycocotools.cocoeval import COCOeval  # noqa: E402


def make_fixture(seed: int, n_images: int = 30, quantise_scores: bool = False):
    """Ground truth, noisy copies (IoU spread over 0.5..1), misses and false positives; some images empty."""
    rng = np.random.default_rng(seed)
    dets, gts = [], []
    for i in range(n_images):
        n_gt = 0 if i % 7 == 3 else int(rng.integers(0, 13))
        gt = np.column_stack([rng.uniform(20, 620, (n_gt, 2)), rng.uniform(8, 120, (n_gt, 2))])
        boxes = []
        if i % 11 != 5:  # some images without any detection
            for g in gt:
                for _ in range(int(rng.integers(0, 3))):  # 0 = a miss, 2 = a duplicate
                    boxes.append(
                        g + rng.normal(0, 1, 4) * np.array([0.08, 0.08, 0.12, 0.12]) * g[[2, 3, 2, 3]]
                    )
            for _ in range(int(rng.integers(0, 6))):  # false positives anywhere
                boxes.append(np.r_[rng.uniform(20, 620, 2), rng.uniform(8, 120, 2)])
        b = np.array(boxes).reshape(-1, 4)
        b[:, 2:] = np.abs(b[:, 2:])
        s = rng.uniform(0, 1, len(b))
        if quantise_scores:
            s = np.round(s * 5) / 5  # many ties, within and across images
        dets.append((b, s))
        gts.append(gt)
    return dets, gts


def coco_precision(dets, gts, max_dets=(1, 10, 100000)) -> np.ndarray:
    """COCOeval's precision array [T, R, K, A, M] for the fixture, boxes converted to COCO's top-left xywh."""

    def tl(b):
        return [float(b[0] - b[2] / 2), float(b[1] - b[3] / 2), float(b[2]), float(b[3])]

    pairs = [(i, g) for i, gt in enumerate(gts) for g in gt]
    anns = [  # ids from 1: COCOeval reads a matched gt id of 0 as "unmatched"
        {
            "id": k + 1,
            "image_id": i + 1,
            "category_id": 1,
            "bbox": tl(g),
            "area": float(g[2] * g[3]),
            "iscrowd": 0,
        }
        for k, (i, g) in enumerate(pairs)
    ]
    res = [
        {"image_id": i + 1, "category_id": 1, "bbox": tl(b), "score": float(s)}
        for i, (boxes, scores) in enumerate(dets)
        for b, s in zip(boxes, scores, strict=True)
    ]
    with contextlib.redirect_stdout(io.StringIO()):
        gt_api = COCO()
        gt_api.dataset = {
            "images": [{"id": i + 1} for i in range(len(gts))],
            "annotations": anns,
            "categories": [{"id": 1, "name": "uav"}],
        }
        gt_api.createIndex()
        ev = COCOeval(gt_api, gt_api.loadRes(res), "bbox")
        ev.params.maxDets = list(max_dets)
        ev.evaluate()
        ev.accumulate()
    return ev.eval["precision"]


def coco_ap(precision: np.ndarray, t: slice | int, m: int = -1) -> float:
    p = precision[t, :, 0, 0, m]
    return float(np.mean(p[p > -1]))


@pytest.mark.parametrize(("seed", "ties"), [(0, False), (1, False), (2, True)])
def test_map_agrees_with_pycocotools(seed, ties):
    dets, gts = make_fixture(seed, quantise_scores=ties)
    assert sum(len(b) for b, _ in dets) > 180
    precision = coco_precision(dets, gts)
    assert 0.1 < coco_ap(precision, slice(None)) < coco_ap(precision, 0) < 0.95  # a non-trivial fixture
    assert map50(dets, gts) == pytest.approx(coco_ap(precision, 0), abs=1e-9)
    assert map50_95(dets, gts) == pytest.approx(coco_ap(precision, slice(None)), abs=1e-9)
    assert average_precision(dets, gts, 0.75) == pytest.approx(coco_ap(precision, 5), abs=1e-9)
    # The 101-point interpolated curve itself, at IoU 0.5.
    assert np.allclose(pr_curve(dets, gts, 0.5).interpolated_precision, precision[0, :, 0, 0, -1], atol=1e-9)


def test_max_detections_caps_each_image_like_coco_maxdets():
    dets, gts = make_fixture(3)
    precision = coco_precision(dets, gts, max_dets=(1, 3, 100000))
    assert map50_95(dets, gts, max_detections=3) == pytest.approx(
        coco_ap(precision, slice(None), 1), abs=1e-9
    )
    assert map50(dets, gts, max_detections=1) == pytest.approx(coco_ap(precision, 0, 0), abs=1e-9)


def test_perfect_detections_score_one_and_no_detections_zero():
    _, gts = make_fixture(4)
    perfect = [(g, np.linspace(0.9, 0.5, len(g))) for g in gts]
    assert map50(perfect, gts) == pytest.approx(1.0)
    assert map50_95(perfect, gts) == pytest.approx(1.0)
    none = [([], []) for _ in gts]
    assert map50(none, gts) == 0.0
    assert map50_95(none, gts) == 0.0
    assert math.isnan(map50(none, [[] for _ in gts]))  # no ground truth at all: undefined (COCO says -1)


def test_precision_recall_at_an_operating_point():
    gts = [np.array([[50.0, 50, 20, 20], [150, 50, 20, 20]]), np.zeros((0, 4))]
    dets = [
        (np.array([[50.0, 50, 20, 20], [51, 50, 20, 20], [300, 300, 10, 10]]), np.array([0.9, 0.8, 0.3])),
        (np.array([[10.0, 10, 5, 5]]), np.array([0.6])),
    ]
    pr = precision_recall_at(dets, gts, conf=0.5)
    assert (pr.true_positives, pr.false_positives, pr.false_negatives) == (1, 2, 1)  # the duplicate is an FP
    assert pr.precision == pytest.approx(1 / 3) and pr.recall == pytest.approx(0.5)
    assert precision_recall_at(dets, gts, conf=0.9).precision == 0.0  # strictly above: nothing kept
    curve = pr_curve(dets, gts)
    assert curve.scores.tolist() == [0.9, 0.8, 0.6, 0.3]
    assert np.allclose(curve.recall, [0.5, 0.5, 0.5, 0.5])
    assert np.allclose(curve.precision, [1, 1 / 2, 1 / 3, 1 / 4])
    assert curve.interpolated_precision.shape == (101,)


def test_mismatched_inputs_raise():
    with pytest.raises(ValueError, match="images"):
        map50([([], [])], [])
    with pytest.raises(ValueError, match="scores"):
        map50([(np.ones((2, 4)), np.ones(3))], [np.ones((1, 4))])
