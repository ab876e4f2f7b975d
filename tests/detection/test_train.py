"""Detector training: letterbox geometry, config errors, checkpoints and exact resume (tiny, synthetic)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from marl_land import assets
from marl_land.detection.train import (
    DetectorTrainConfig,
    YoloDataset,
    letterbox,
    letterbox_boxes,
    load_train_config,
    train,
)

W, H = 96, 72


def _make_dataset(root: Path, n_train: int = 12, n_val: int = 4) -> None:
    rng = np.random.default_rng(0)
    for split, n in (("train", n_train), ("val", n_val)):
        (root / "images" / split).mkdir(parents=True)
        (root / "labels" / split).mkdir(parents=True)
        for i in range(n):
            img = np.full((H, W, 3), rng.integers(150, 230), dtype=np.uint8)
            bw, bh = int(rng.integers(12, 30)), int(rng.integers(10, 24))
            x0, y0 = int(rng.integers(0, W - bw)), int(rng.integers(0, H - bh))
            cv2.rectangle(img, (x0, y0), (x0 + bw - 1, y0 + bh - 1), (30, 30, 40), -1)
            cv2.imwrite(str(root / "images" / split / f"{i:06d}.png"), img)
            cx, cy = (x0 + bw / 2) / W, (y0 + bh / 2) / H
            (root / "labels" / split / f"{i:06d}.txt").write_text(
                f"0 {cx:.6f} {cy:.6f} {bw / W:.6f} {bh / H:.6f}\n", encoding="utf-8"
            )


def _cfg(data: Path, ckpt: Path) -> DetectorTrainConfig:
    return DetectorTrainConfig(
        data_dir=str(data),
        input_size=64,
        width=0.25,
        epochs=2,
        batch_size=4,
        warmup_epochs=1,
        num_workers=0,
        checkpoint_dir=str(ckpt),
        seed=3,
    )


def test_letterbox_maps_a_box():
    img = np.zeros((360, 480, 3), np.uint8)
    img[100:160, 200:280] = 255  # box x 200..280, y 100..160 -> centre (240, 130), 80 x 60
    out, ratio, pad = letterbox(img, 320)
    assert out.shape == (320, 320, 3) and ratio == pytest.approx(2 / 3) and pad == (0, 40)
    assert (out[:40] == 114).all() and (out[280:] == 114).all()
    box = letterbox_boxes(np.array([[240.0, 130.0, 80.0, 60.0]]), ratio, pad)[0]
    np.testing.assert_allclose(box, [160.0, 130 * 2 / 3 + 40, 160 / 3, 40.0])
    ys, xs = np.nonzero(out[:, :, 0] > 200)
    assert xs.min() == pytest.approx(box[0] - box[2] / 2, abs=1) and ys.max() == pytest.approx(
        box[1] + box[3] / 2 - 1, abs=1
    )


def test_dataset_item(tmp_path):
    _make_dataset(tmp_path, 2, 1)
    cfg = _cfg(tmp_path, tmp_path / "ck")
    img, tgt = YoloDataset(tmp_path, "val", cfg)[0]
    assert img.shape == (3, 64, 64) and img.dtype == torch.float32 and 0 <= img.min() <= img.max() <= 1
    assert tgt.shape == (1, 5) and tgt[0, 0] == 0
    img, tgt = YoloDataset(tmp_path, "train", cfg, augment=True)[1]
    assert img.shape == (3, 64, 64) and tgt.shape[1] == 5 and (tgt[:, 3:] >= 2).all()


def test_bad_config_key_is_one_line(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("data_dir: x\nlearning_rate: 0.1\n", encoding="utf-8")
    with pytest.raises(ValueError, match="learning_rate") as err:
        load_train_config(path)
    assert "\n" not in str(err.value)


def test_shipped_config_loads():
    cfg = load_train_config(assets.resolve("training", "detector_train"))
    assert cfg.input_size == 320 and cfg.width == 0.5 and cfg.num_classes == 1


@pytest.mark.slow
def test_train_checkpoints_and_exact_resume(tmp_path):
    data = tmp_path / "data"
    _make_dataset(data)
    full = train(_cfg(data, tmp_path / "full"), progress=False)
    assert full["epoch"] == 2 and set(full["metrics"]) == {"map50", "map50_95", "precision", "recall"}
    for name in ("last.pt", "best.pt"):
        ck = torch.load(tmp_path / "full" / name, weights_only=True)
        assert {"model", "optimizer", "scheduler", "epoch", "config", "anchors", "metrics"} <= set(ck)
        assert len(ck["anchors"]) == 6 and ck["config"]["input_size"] == 64
    last = torch.load(tmp_path / "full" / "last.pt", weights_only=True)
    assert last["epoch"] == 2

    cfg = _cfg(data, tmp_path / "split")
    part = train(cfg, max_epochs=1, progress=False)
    assert part["epoch"] == 1
    assert torch.load(tmp_path / "split" / "last.pt", weights_only=True)["epoch"] == 1
    train(cfg, resume=True, progress=False)
    resumed = torch.load(tmp_path / "split" / "last.pt", weights_only=True)
    assert resumed["epoch"] == 2
    assert resumed["scheduler"]["last_epoch"] == last["scheduler"]["last_epoch"]
    for key in ("model", "train_model"):
        for k, v in last[key].items():
            torch.testing.assert_close(resumed[key][k], v, rtol=0, atol=0, msg=f"{key}.{k}")


def test_one_class_checkpoint_initialises_a_two_class_model(tmp_path):
    from marl_land.detection.train import expand_class_channels
    from marl_land.detection.yolo import YoloV4Tiny, YoloV4TinyConfig, decode

    anchors = ((10.0, 14.0), (23.0, 27.0), (37.0, 58.0), (81.0, 82.0), (135.0, 169.0), (200.0, 200.0))
    one = YoloV4TinyConfig(num_classes=1, input_size=64, width=0.25, anchors=anchors)
    two = YoloV4TinyConfig(num_classes=2, input_size=64, width=0.25, anchors=anchors)
    torch.manual_seed(0)
    old = YoloV4Tiny(one).eval()
    with torch.no_grad():  # non-trivial head biases, so that a copy is distinguishable from a fresh init
        for conv in (old.head1[-1], old.head2[-1]):
            conv.bias.normal_()
    x = torch.rand(2, 3, 64, 64, generator=torch.Generator().manual_seed(1))
    for init in ("prior", "copy"):
        new = YoloV4Tiny(two)
        new.load_state_dict(expand_class_channels(old.state_dict(), 1, 2, init))
        new.eval()
        with torch.no_grad():
            a = [r.view(2, 3, 6, *r.shape[2:]) for r in old(x)]
            b = [r.view(2, 3, 7, *r.shape[2:]) for r in new(x)]
        for ra, rb in zip(a, b, strict=True):
            torch.testing.assert_close(rb[:, :, :6], ra, rtol=0, atol=0)  # box, objectness, class 0
            if init == "copy":
                torch.testing.assert_close(rb[:, :, 6], ra[:, :, 5], rtol=0, atol=0)
            else:
                torch.testing.assert_close(
                    rb[:, :, 6], torch.full_like(rb[:, :, 6], -4.59512), atol=1e-5, rtol=0
                )
        if (
            init == "prior"
        ):  # decoded confidences: objectness * best class, the old one's where it is above 1 %
            da, db = decode(old(x), one), decode(new(x), two)
            torch.testing.assert_close(db[..., :6], da, rtol=0, atol=0)
    with pytest.raises(ValueError, match="cannot widen"):
        expand_class_channels(old.state_dict(), 2, 1)


@pytest.mark.slow
def test_fine_tune_from_one_class_weights_trains_a_two_class_model(tmp_path):
    data, ckpt_dir = tmp_path / "data", tmp_path / "ckpt"
    _make_dataset(data, n_train=4, n_val=2)
    # One box of class 1 (the Tello), so that the per-class validation has both classes.
    (data / "labels" / "val" / "000001.txt").write_text("1 0.5 0.5 0.3 0.3\n", encoding="utf-8")
    init = tmp_path / "one.pt"
    src = DetectorTrainConfig(**{**_cfg(data, tmp_path / "src").model_dump(), "epochs": 1})
    train(src, progress=False)
    (tmp_path / "src" / "last.pt").rename(init)
    old = torch.load(init, weights_only=True)
    cfg = DetectorTrainConfig(
        **{**_cfg(data, ckpt_dir).model_dump(), "epochs": 1, "num_classes": 2, "init_weights": str(init)}
    )
    result = train(cfg, progress=False)
    assert result["anchors"] == old["anchors"]  # kept from the checkpoint
    assert set(result["metrics"]) >= {"map50", "ap50_level_1", "ap50_tello", "map50_classes"}
    new = torch.load(ckpt_dir / "last.pt", weights_only=True)
    assert new["model_config"]["num_classes"] == 2 and new["class_names"] == ["level_1", "tello"]
    assert new["model"]["head1.1.weight"].shape[0] == 3 * 7
    with pytest.raises(ValueError, match="more than num_classes"):
        bad = {**cfg.model_dump(), "num_classes": 1, "init_weights": str(ckpt_dir / "last.pt")}
        train(DetectorTrainConfig(**{**bad, "checkpoint_dir": str(tmp_path / "bad")}), progress=False)
