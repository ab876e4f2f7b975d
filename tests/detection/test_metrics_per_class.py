"""Per-class detection metrics (Level I and the Tello) on synthetic predictions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_land.detection.metrics import map50, per_class, per_class_metrics, precision_recall_at

L1 = [100.0, 80.0, 40.0, 30.0]
TELLO = [300.0, 120.0, 20.0, 10.0]


def _case():
    """Two images: Level I and a Tello, both found but the Tello labelled Level I in image 0; a Tello
    found as a Tello and a false Level I in image 1."""
    dets = [
        (np.array([L1, TELLO]), np.array([0.9, 0.8])),
        (np.array([TELLO, [50.0, 50.0, 10.0, 10.0]]), np.array([0.7, 0.6])),
    ]
    det_cls = [np.array([0, 0]), np.array([1, 0])]
    gts = [np.array([L1, TELLO]), np.array([TELLO])]
    gt_cls = [np.array([0, 1]), np.array([1])]
    return dets, det_cls, gts, gt_cls


def test_per_class_keeps_one_class_and_class_agnostic_matching_finds_every_drone():
    dets, det_cls, gts, gt_cls = _case()
    # Class-agnostic: every drone was found (3 of 3), one false positive.
    pr = precision_recall_at(dets, gts, conf=0.5)
    assert (pr.recall, pr.true_positives, pr.false_positives) == (1.0, 3, 1)
    d, g = per_class(dets, det_cls, gts, gt_cls, 1)
    assert [len(x[0]) for x in d] == [0, 1] and [len(x) for x in g] == [1, 1]
    rows = per_class_metrics(dets, det_cls, gts, gt_cls, 2, conf=0.5)
    level1, tello = rows
    assert (level1["positives"], level1["detections"], level1["recall"]) == (1, 3, 1.0)
    assert level1["precision"] == pytest.approx(1 / 3)  # the mislabelled Tello and the false box
    assert (tello["positives"], tello["detections"], tello["recall"], tello["precision"]) == (2, 1, 0.5, 1.0)
    assert tello["ap50"] == pytest.approx(map50(*per_class(dets, det_cls, gts, gt_cls, 1)))
    assert 0.0 < tello["ap50"] < 1.0 and level1["ap50"] == pytest.approx(1.0)


def test_a_class_without_ground_truth_has_no_ap_and_bad_inputs_are_errors():
    dets, det_cls, gts, gt_cls = _case()
    rows = per_class_metrics(dets, det_cls, gts, gt_cls, 3)
    assert math.isnan(rows[2]["ap50"]) and rows[2]["positives"] == 0
    with pytest.raises(ValueError, match="same images"):
        per_class(dets, det_cls[:1], gts, gt_cls, 0)
    with pytest.raises(ValueError, match="one class per detection"):
        per_class(dets, [np.array([0]), np.array([1, 0])], gts, gt_cls, 0)
