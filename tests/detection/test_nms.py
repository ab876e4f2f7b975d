"""The paper's NMS against a literal pure-Python transcription of its loop, plus its properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marl_land.detection import box_area, box_iou, clip_to_image, nms, xywh_to_xyxy, xyxy_to_xywh


def ref_iou(a: list[float], b: list[float]) -> float:
    """IoU of two centre-format boxes, same float operations as ``box_iou``."""
    ax1, ay1, ax2, ay2 = a[0] - a[2] / 2.0, a[1] - a[3] / 2.0, a[0] + a[2] / 2.0, a[1] + a[3] / 2.0
    bx1, by1, bx2, by2 = b[0] - b[2] / 2.0, b[1] - b[3] / 2.0, b[0] + b[2] / 2.0, b[1] + b[3] / 2.0
    iw = max(min(ax2, bx2) - max(ax1, bx1), 0.0)
    ih = max(min(ay2, by2) - max(ay1, by1), 0.0)
    inter = iw * ih
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0.0 else 0.0


def ref_nms(boxes: list[list[float]], scores: list[float], conf: float, iou: float) -> list[int]:
    """Section II-C word for word: filter by score > conf, keep the best, drop IoU > iou, repeat."""
    remaining = [i for i in range(len(boxes)) if scores[i] > conf]  # P'
    kept = []
    while remaining:
        best = max(remaining, key=lambda i: (scores[i], -i))  # ties: lower index first
        kept.append(best)
        remaining = [i for i in remaining if i != best and not ref_iou(boxes[best], boxes[i]) > iou]
    return kept


coord = st.floats(0.0, 100.0, allow_nan=False, width=32)
size = st.one_of(st.just(0.0), st.floats(0.0, 40.0, allow_nan=False, width=32))
box = st.tuples(coord, coord, size, size).map(list)
score = st.one_of(st.sampled_from([0.0, 0.2, 0.4, 0.5, 0.6, 0.9, 1.0]), st.floats(0.0, 1.0))
threshold = st.one_of(st.sampled_from([0.0, 0.4, 0.5, 1.0]), st.floats(0.0, 1.0))


@st.composite
def problems(draw):
    """Random boxes with deliberate duplicates, tied scores and zero sizes; sometimes empty."""
    base = draw(st.lists(box, min_size=0, max_size=25))
    boxes = list(base)
    if base:
        boxes += draw(st.lists(st.sampled_from(base), max_size=8))  # exact duplicates
    scores = draw(st.lists(score, min_size=len(boxes), max_size=len(boxes)))
    return boxes, scores, draw(threshold), draw(threshold)


@settings(max_examples=400, deadline=None)
@given(problems())
@pytest.mark.slow
def test_nms_equals_the_papers_loop(problem):
    boxes, scores, conf, iou = problem
    got = nms(np.array(boxes, dtype=float).reshape(-1, 4), np.array(scores, dtype=float), conf, iou)
    assert got.dtype == np.int64
    assert got.tolist() == ref_nms(boxes, scores, conf, iou)


@settings(max_examples=200, deadline=None)
@given(problems())
@pytest.mark.slow
def test_nms_properties(problem):
    boxes, scores, conf, iou = problem
    b, s = np.array(boxes, dtype=float).reshape(-1, 4), np.array(scores, dtype=float)
    kept = nms(b, s, conf, iou)
    assert (s[kept] > conf).all()
    assert (np.diff(s[kept]) <= 0).all()  # decreasing score order
    m = box_iou(b[kept], b[kept])
    np.fill_diagonal(m, 0.0)
    assert (m <= iou).all()
    for i in set(np.flatnonzero(s > conf)) - set(kept.tolist()):
        suppressors = kept[(box_iou(b[i : i + 1], b[kept])[0] > iou) & (s[kept] >= s[i])]
        assert suppressors.size > 0


def test_paper_example_and_defaults():
    boxes = np.array([[50, 50, 20, 20], [52, 50, 20, 20], [90, 90, 10, 10], [50, 50, 20, 20]], float)
    scores = np.array([0.9, 0.8, 0.7, 0.5])  # the last is not > 0.5, so not even a candidate
    assert nms(boxes, scores).tolist() == [0, 2]
    assert nms(boxes, scores, iou_threshold=1.0).tolist() == [0, 1, 2]


def test_ties_break_by_lower_index_and_zero_size_boxes_never_suppress():
    boxes = np.array([[10, 10, 4, 4], [10, 10, 4, 4], [10, 10, 0, 0], [10, 10, 0, 0]], float)
    assert nms(boxes, np.full(4, 0.7)).tolist() == [0, 2, 3]


def test_empty_and_all_below_threshold():
    assert nms(np.zeros((0, 4)), np.zeros(0)).tolist() == []
    assert nms([], []).dtype == np.int64
    assert nms(np.ones((3, 4)), np.array([0.1, 0.5, 0.5])).size == 0


def test_torch_input():
    torch = pytest.importorskip("torch")
    b = torch.tensor([[50.0, 50, 20, 20], [51, 50, 20, 20], [0, 0, 5, 5]], requires_grad=True)
    s = torch.tensor([0.6, 0.9, 0.7])
    got = nms(b, s)
    assert isinstance(got, np.ndarray) and got.tolist() == [1, 2]
    assert nms(b.double(), s.half()).tolist() == [1, 2]


@pytest.mark.parametrize(
    ("boxes", "scores", "kwargs", "name"),
    [
        (np.ones((3, 5)), np.ones(3), {}, "boxes"),
        (np.ones(4), np.ones(1), {}, "boxes"),
        (np.ones((3, 4)), np.ones(2), {}, "scores"),
        (np.ones((3, 4)), np.ones((3, 1)), {}, "scores"),
        (np.array([[0, 0, 1, np.nan]]), np.ones(1), {}, "boxes"),
        (np.array([[0, 0, -1, 1]]), np.ones(1), {}, "boxes"),
        (np.ones((1, 4)), np.array([np.inf]), {}, "scores"),
        (np.ones((1, 4)), np.ones(1), {"conf_threshold": 1.5}, "conf_threshold"),
        (np.ones((1, 4)), np.ones(1), {"iou_threshold": -0.1}, "iou_threshold"),
        (np.ones((1, 4)), np.ones(1), {"iou_threshold": float("nan")}, "iou_threshold"),
    ],
)
def test_bad_input_is_a_value_error_naming_the_argument(boxes, scores, kwargs, name):
    with pytest.raises(ValueError, match=name):
        nms(boxes, scores, **kwargs)


def test_box_helpers():
    b = np.array([[10.0, 20.0, 4.0, 6.0], [0.0, 0.0, 0.0, 0.0]])
    assert np.allclose(xywh_to_xyxy(b), [[8, 17, 12, 23], [0, 0, 0, 0]])
    assert np.allclose(xyxy_to_xywh(xywh_to_xyxy(b)), b)
    assert np.allclose(box_area(b), [24, 0])
    assert np.allclose(box_area(xywh_to_xyxy(b), "xyxy"), [24, 0])
    iou = box_iou(b, b)
    assert np.array_equal(iou, [[1, 0], [0, 0]])  # zero-area with itself: 0, not NaN
    assert np.isclose(box_iou([[0, 0, 2, 2]], [[1, 0, 2, 2]])[0, 0], 1 / 3)
    assert box_iou(np.zeros((0, 4)), b).shape == (0, 2)


def test_nms_is_fast_for_a_frame_of_candidates():
    import time

    rng = np.random.default_rng(0)
    boxes = np.column_stack([rng.uniform(0, 640, (500, 2)), rng.uniform(5, 80, (500, 2))])
    scores = rng.uniform(0, 1, 500)
    t = time.perf_counter()
    for _ in range(20):
        nms(boxes, scores)
    assert (time.perf_counter() - t) / 20 < 0.05


@given(
    st.lists(
        st.tuples(st.floats(-80, 200), st.floats(-80, 200), st.floats(0, 150), st.floats(0, 150)), max_size=20
    )
)
def test_clipping_keeps_the_part_of_a_box_inside_the_image(
    rows: list[tuple[float, float, float, float]],
) -> None:
    w, h = 120, 90
    boxes = np.array(rows, dtype=float).reshape(-1, 4)
    cut = clip_to_image(boxes, (w, h))
    c = xywh_to_xyxy(cut)
    assert (c[:, 0] >= 0).all() and (c[:, 1] >= 0).all() and (c[:, 2] <= w).all() and (c[:, 3] <= h).all()
    # The cut box is the intersection with the image: its area is the box's overlap with the frame.
    frame = np.array([[w / 2, h / 2, w, h]])
    overlap = box_iou(boxes, frame)[:, 0] * (box_area(boxes) + w * h) / (1 + box_iou(boxes, frame)[:, 0])
    np.testing.assert_allclose(box_area(cut), overlap, rtol=1e-9, atol=1e-6)
    # A box inside the image is unchanged.
    inside = (xywh_to_xyxy(boxes)[:, :2] >= 0).all(1) & (xywh_to_xyxy(boxes)[:, 2:] <= [w, h]).all(1)
    np.testing.assert_allclose(cut[inside], boxes[inside], atol=1e-9)
