"""YOLOv4-tiny network, decode / encode, CIoU, anchor k-means and loss."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from marl_land.detection.yolo import (
    STRIDES,
    YoloLoss,
    YoloV4Tiny,
    YoloV4TinyConfig,
    ciou,
    count_parameters,
    decode,
    decode_boxes,
    encode,
    kmeans_anchors,
)


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


@pytest.mark.parametrize(("size", "width"), [(320, 1.0), (416, 1.0), (320, 0.5)])
@pytest.mark.slow
def test_output_shapes(size, width):
    cfg = YoloV4TinyConfig(input_size=size, width=width)
    model = YoloV4Tiny(cfg).eval()
    with torch.no_grad():
        raw = model(torch.rand(2, 3, size, size))
    assert [tuple(r.shape) for r in raw] == [(2, 18, size // 32, size // 32), (2, 18, size // 16, size // 16)]
    out = decode(raw, cfg)
    n = 3 * ((size // 32) ** 2 + (size // 16) ** 2)
    assert out.shape == (2, n, 6)
    assert torch.all((out[..., 4:] >= 0) & (out[..., 4:] <= 1))
    assert torch.all(out[..., 2:4] > 0)


def test_rejects_bad_input_sizes():
    with pytest.raises(ValueError):
        YoloV4TinyConfig(input_size=300)
    with pytest.raises(ValueError):
        YoloV4Tiny(YoloV4TinyConfig())(torch.rand(1, 3, 300, 320))


def test_parameter_count_matches_reference():
    # REFERENCE.md: 1-class YOLOv4-tiny has 5.87 M parameters.
    n = count_parameters(YoloV4Tiny(YoloV4TinyConfig(num_classes=1, width=1.0)))
    assert abs(n - 5.87e6) / 5.87e6 < 0.02
    assert count_parameters(YoloV4Tiny(YoloV4TinyConfig(width=0.5))) < n / 3


def test_config_defaults():
    cfg = YoloV4TinyConfig()
    assert cfg.masks == ((3, 4, 5), (0, 1, 2))
    assert cfg.anchors[0] == pytest.approx((10 * 320 / 416, 14 * 320 / 416))
    assert YoloV4TinyConfig(width=0.1).channels(32) == 8
    assert YoloV4TinyConfig(width=0.3).channels(64) % 8 == 0


box_strategy = st.tuples(
    st.floats(0.0, 320.0), st.floats(0.0, 320.0), st.floats(1.0, 320.0), st.floats(1.0, 320.0)
)


@settings(max_examples=200, deadline=None)
@given(box=box_strategy, anchor=st.integers(0, 5), level=st.integers(0, 1))
def test_encode_decode_round_trip(box, anchor, level):
    cfg = YoloV4TinyConfig()
    b = torch.tensor(box, dtype=torch.float64)
    a = cfg.anchor_tensor(dtype=torch.float64)[anchor]
    size = cfg.input_size // STRIDES[level]
    t, cell = encode(b, a, STRIDES[level], cfg.scale_x_y, grid_hw=(size, size))
    assert cell.min() >= 0 and cell.max() < size
    back = decode_boxes(t, cell.to(torch.float64), a, STRIDES[level], cfg.scale_x_y)
    torch.testing.assert_close(back, b, rtol=1e-9, atol=1e-7)


def test_decode_full_maps_inverts_encode():
    cfg = YoloV4TinyConfig(num_classes=2)
    raw = [
        torch.zeros(1, 3 * 7, 10, 10, dtype=torch.float64),
        torch.zeros(1, 3 * 7, 20, 20, dtype=torch.float64),
    ]
    box = torch.tensor([123.4, 56.7, 40.0, 60.0], dtype=torch.float64)
    level, slot = 1, 2  # stride 16, anchor masks[1][2]
    a = cfg.anchor_tensor(dtype=torch.float64)[cfg.masks[level][slot]]
    t, cell = encode(box, a, STRIDES[level], cfg.scale_x_y)
    i, j = int(cell[0]), int(cell[1])
    raw[level].view(1, 3, 7, 20, 20)[0, slot, :4, j, i] = t
    out = decode(raw, cfg)
    n = 3 * 10 * 10 + slot * 400 + j * 20 + i
    torch.testing.assert_close(out[0, n, :4], box)
    torch.testing.assert_close(out[0, n, 4:], torch.full((3,), 0.5, dtype=torch.float64))
    # Zero logits: the box is the anchor, centred in its cell.
    torch.testing.assert_close(out[0, 0], torch.tensor([16.0, 16.0, *cfg.anchors[3], 0.5, 0.5, 0.5]).double())


def test_huge_logits_do_not_overflow():
    cfg = YoloV4TinyConfig()
    raw = [torch.full((1, 18, 10, 10), 1e4), torch.full((1, 18, 20, 20), 1e4)]
    assert torch.isfinite(decode(raw, cfg)).all()


@pytest.mark.parametrize("num_classes", [1, 2])
def test_numpy_decode_matches_torch(num_classes):
    from marl_land.detection.yolo_config import decode_numpy

    cfg = YoloV4TinyConfig(num_classes=num_classes, input_size=416)
    g = torch.Generator().manual_seed(0)
    c = 3 * (5 + num_classes)
    raw = [torch.randn(2, c, 13, 13, generator=g) * 4, torch.randn(2, c, 26, 26, generator=g) * 4]
    raw[0][0, 2, 0, 0] = 50.0  # beyond TWH_CLAMP: clamped alike
    raw[1][1, 4, 3, 3] = -200.0  # a sigmoid that underflows to 0
    expected = decode(raw, cfg).numpy()
    got = decode_numpy([r.numpy() for r in raw], cfg)
    assert got.dtype == np.float32 and got.shape == expected.shape == (2, 3 * (169 + 676), 5 + num_classes)
    # Same rows in the same order; float32 exp / sigmoid may differ in the last bit.
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-6)
    assert np.isfinite(decode_numpy([np.full((1, c, 10, 10), 1e4, np.float32)] * 2, cfg)).all()


def _iou(a, b):
    ax1, ay1, ax2, ay2 = a[0] - a[2] / 2, a[1] - a[3] / 2, a[0] + a[2] / 2, a[1] + a[3] / 2
    bx1, by1, bx2, by2 = b[0] - b[2] / 2, b[1] - b[3] / 2, b[0] + b[2] / 2, b[1] + b[3] / 2
    inter = max(0.0, min(ax2, bx2) - max(ax1, bx1)) * max(0.0, min(ay2, by2) - max(ay1, by1))
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def test_ciou_identical_boxes_is_one():
    b = torch.tensor([[50.0, 60.0, 20.0, 30.0], [5.0, 5.0, 1.0, 100.0]], dtype=torch.float64)
    torch.testing.assert_close(ciou(b, b), torch.ones(2, dtype=torch.float64))


@settings(max_examples=100, deadline=None)
@given(a=box_strategy, b=box_strategy)
def test_ciou_never_above_iou(a, b):
    c = float(ciou(torch.tensor(a, dtype=torch.float64), torch.tensor(b, dtype=torch.float64)))
    # rho^2/c^2 < 1 and, with IoU = 0, alpha * v = v^2 / (1 + v) <= 1/2: CIoU lies in (-1.5, IoU].
    assert -1.5 - 1e-9 <= c <= _iou(a, b) + 1e-9


def test_ciou_hand_computed():
    # pred [0,0]-[2,2], target [1,0]-[3,4].
    pred, tgt = [1.0, 1.0, 2.0, 2.0], [2.0, 2.0, 2.0, 4.0]
    iou = 2.0 / (4.0 + 8.0 - 2.0)  # intersection [1,0]-[2,2]
    rho2 = 1.0 + 1.0
    c2 = 3.0**2 + 4.0**2  # enclosing [0,0]-[3,4]
    v = 4.0 / math.pi**2 * (math.atan(2.0 / 4.0) - math.atan(1.0)) ** 2
    alpha = v / (1.0 - iou + v)
    expected = iou - rho2 / c2 - alpha * v
    got = float(ciou(torch.tensor(pred, dtype=torch.float64), torch.tensor(tgt, dtype=torch.float64)))
    assert got == pytest.approx(expected, rel=1e-9)
    assert got == pytest.approx(0.2 - 0.08 - 0.0020908, abs=1e-6)


def test_ciou_gradient_pulls_prediction_towards_target():
    pred = torch.tensor([10.0, 10.0, 5.0, 5.0], requires_grad=True)
    (1 - ciou(pred, torch.tensor([12.0, 10.0, 8.0, 5.0]))).backward()
    assert pred.grad[0] < 0 and pred.grad[2] < 0


def test_kmeans_recovers_three_clusters():
    rng = np.random.default_rng(1)
    true = np.array([[10.0, 12.0], [40.0, 30.0], [120.0, 150.0]])
    wh = np.concatenate([c * (1 + 0.03 * rng.standard_normal((100, 2))) for c in true])
    rng.shuffle(wh)
    found = kmeans_anchors(wh, k=3, seed=0)
    np.testing.assert_allclose(found, true, rtol=0.03)
    np.testing.assert_array_equal(found, kmeans_anchors(wh, k=3, seed=0))  # deterministic
    six = kmeans_anchors(wh, k=6, seed=3)
    assert six.shape == (6, 2) and np.all(np.diff(six.prod(1)) >= 0)


def test_kmeans_rejects_too_few_boxes():
    with pytest.raises(ValueError):
        kmeans_anchors(np.ones((3, 2)), k=6)


@pytest.mark.slow
def test_loss_overfits_tiny_batch():
    torch.manual_seed(0)
    cfg = YoloV4TinyConfig(input_size=128, width=0.25)
    model = YoloV4Tiny(cfg).train()
    loss_fn = YoloLoss(cfg)
    images = torch.rand(2, 3, 128, 128)
    targets = [
        torch.tensor([[0.0, 40.0, 50.0, 30.0, 20.0], [0.0, 90.0, 100.0, 60.0, 50.0]]),
        torch.tensor([[0.0, 64.0, 64.0, 12.0, 16.0]]),
    ]
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    first = last = None
    for step in range(60):
        loss, parts = loss_fn(model(images), targets)
        if step == 0:
            first, first_box = float(loss.detach()), parts["box"]
            assert parts["positives"] >= 3
        opt.zero_grad()
        loss.backward()
        opt.step()
    last, parts = loss_fn(model(images), targets)
    assert float(last.detach()) < 0.5 * first
    assert parts["box"] < first_box


def test_loss_handles_images_without_boxes():
    cfg = YoloV4TinyConfig(input_size=64, width=0.25)
    model = YoloV4Tiny(cfg)
    loss, parts = YoloLoss(cfg)(model(torch.rand(2, 3, 64, 64)), [torch.zeros(0, 5), torch.zeros(0, 5)])
    assert torch.isfinite(loss) and parts["positives"] == 0 and parts["box"] == 0.0
    loss.backward()


def test_loss_assignment_uses_best_anchor_head():
    cfg = YoloV4TinyConfig(input_size=320)
    loss_fn = YoloLoss(cfg)
    raw = [torch.zeros(1, 18, 10, 10), torch.zeros(1, 18, 20, 20)]
    # Exactly anchor 5's shape: best on the stride-32 head, and no other anchor above iou_t.
    _, parts = loss_fn(raw, [torch.tensor([[0.0, 160.0, 160.0, *cfg.anchors[5]]])])
    assert parts["positives"] == 1
    # A shape between anchors 1 and 2 trains both (iou_t), on the stride-16 head.
    w = (cfg.anchors[1][0] + cfg.anchors[2][0]) / 2
    h = (cfg.anchors[1][1] + cfg.anchors[2][1]) / 2
    _, parts = loss_fn(raw, [torch.tensor([[0.0, 100.0, 100.0, w, h]])])
    assert parts["positives"] >= 2


def test_eval_is_deterministic():
    torch.manual_seed(3)
    a = YoloV4Tiny(YoloV4TinyConfig(width=0.5)).eval()
    torch.manual_seed(3)
    b = YoloV4Tiny(YoloV4TinyConfig(width=0.5)).eval()
    x = torch.rand(1, 3, 320, 320)
    with torch.no_grad():
        ra, ra2, rb = a(x), a(x), b(x)
    for u, v, w in zip(ra, ra2, rb, strict=True):
        assert torch.equal(u, v) and torch.equal(u, w)
