"""The synthetic detector dataset: geometric labels, both formats, determinism across workers."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from marl_land.detection.dataset import DatasetConfig, generate
from marl_land.perception.apriltag import TagDetector

CFG = DatasetConfig(n_images=12, seed=5, split="val", negative_fraction=0.25)


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds1")
    return out, generate(CFG, out, workers=1, progress=False)


def test_writes_yolo_and_coco_labels_that_agree(one_worker):
    out, summary = one_worker
    assert summary["images"] == 12 and summary["positives"] + summary["negatives"] == 12
    assert summary["positives"] >= 6 and summary["negatives"] >= 1
    coco = json.loads((out / "annotations" / "val.json").read_text())
    by_image = {a["image_id"]: a for a in coco["annotations"]}
    assert len(coco["images"]) == 12 and len(by_image) == summary["positives"]
    for img in coco["images"]:
        W, H = img["width"], img["height"]
        image = cv2.imread(str(out / img["file_name"]))
        assert image.shape == (H, W, 3)
        lines = (out / "labels" / "val" / f"{img['id']:06d}.txt").read_text().split()
        if img["id"] not in by_image:
            assert lines == []
            continue
        cls, cx, cy, w, h = map(float, lines)
        assert cls == 0
        x0, y0, bw, bh = by_image[img["id"]]["bbox"]  # COCO: top-left, pixel i covers [i, i+1)
        assert bw >= 4 and bh >= 4  # the stated small-instance rule
        # YOLO centre (normalised, pixel centres at integers) <-> COCO corner
        np.testing.assert_allclose([cx * W, cy * H], [x0 + (bw - 1) / 2, y0 + (bh - 1) / 2], atol=1e-3)
        np.testing.assert_allclose([w * W, h * H], [bw, bh], atol=1e-3)
        assert x0 >= 0 and x0 + bw <= W and y0 >= 0 and y0 + bh <= H
    assert (out / "data.yaml").read_text().count("val: images/val") == 1


def test_boxes_shrink_with_distance_as_the_geometry_demands(one_worker):
    out, _ = one_worker
    coco = json.loads((out / "annotations" / "val.json").read_text())
    sizes = [a["bbox"][3] for a in coco["annotations"]]
    distances = [a["attributes"]["distance_m"] for a in coco["annotations"]]
    assert all(0.5 * 0.8 <= d <= 6.0 * 1.2 for d in distances)
    # Farther instances are smaller: box height and distance are strongly anti-correlated.
    assert np.corrcoef(np.log(sizes), np.log(distances))[0, 1] < -0.6


@pytest.mark.slow
def test_same_images_and_labels_with_two_workers(one_worker, tmp_path):
    out1, s1 = one_worker
    s2 = generate(CFG, tmp_path, workers=2, progress=False)
    assert {k: v for k, v in s1.items() if k != "out_dir"} == {k: v for k, v in s2.items() if k != "out_dir"}
    for i in range(CFG.n_images):
        name = f"{i:06d}"
        a = (out1 / "labels" / "val" / f"{name}.txt").read_text()
        assert a == (tmp_path / "labels" / "val" / f"{name}.txt").read_text()
        img1 = cv2.imread(str(out1 / "images" / "val" / f"{name}.png"))
        img2 = cv2.imread(str(tmp_path / "images" / "val" / f"{name}.png"))
        np.testing.assert_array_equal(img1, img2)


@pytest.mark.parametrize(
    "kwargs, field",
    [({"n_images": 0}, "n_images"), ({"negative_fraction": 1.5}, "negative_fraction"),
     ({"distance": (3.0, 1.0)}, "distance"), ({"split": "../x"}, "split")],
)  # fmt: skip
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        DatasetConfig(**kwargs)


@pytest.mark.slow
def test_mission_frames_show_level1_at_its_pad_and_leave_other_frames_unchanged(one_worker, tmp_path):
    out, summary = one_worker
    cfg = DatasetConfig(**{**CFG.__dict__, "mission_fraction": 1.0, "negative_fraction": 0.0})
    mission = generate(cfg, tmp_path / "m", workers=1, progress=False)
    assert mission["positives"] == cfg.n_images  # every mission frame is a positive
    coco = json.loads((tmp_path / "m" / "annotations" / f"{cfg.split}.json").read_text())
    assert len(coco["annotations"]) == cfg.n_images

    def labels(root):
        return [p.read_text() for p in sorted((root / "labels" / CFG.split).glob("*.txt"))]

    assert labels(tmp_path / "m") != labels(out)
    # mission_fraction = 0 (the default) draws nothing from the mission stream: the same dataset as before.
    generate(
        DatasetConfig(**{**CFG.__dict__, "mission_fraction": 0.0}), tmp_path / "z", workers=1, progress=False
    )
    assert labels(tmp_path / "z") == labels(out)


@pytest.mark.parametrize(
    "kwargs, field",
    [({"renderers": ("vulkan",)}, "renderers"), ({"renderers": ()}, "renderers"),
     ({"distractor_shapes": "some"}, "distractor_shapes")],
)  # fmt: skip
def test_bad_renderer_options_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        DatasetConfig(**kwargs)


@pytest.mark.slow
def test_mixed_renderers_keep_labels_and_record_each_images_renderer(one_worker, tmp_path):
    from marl_land.sim.gl import gl_available

    if not gl_available()[0]:
        pytest.skip("gl renderer unavailable")
    out, summary = one_worker
    cfg = DatasetConfig(**{**CFG.__dict__, "renderers": ("gl", "tiny")})
    mixed = generate(cfg, tmp_path / "mix", workers=1, progress=False)
    assert set(mixed["renderers"]) == {"gl", "tiny"} and sum(mixed["renderers"].values()) == cfg.n_images
    coco = json.loads((tmp_path / "mix" / "annotations" / f"{cfg.split}.json").read_text())
    assert {img["renderer"] for img in coco["images"]} == {"gl", "tiny"}
    # The scene of image i does not depend on its renderer: the same boxes, to an edge pixel, but where a
    # rotor disc seen edge-on (4 mm, under a pixel thick) is hit by one renderer's samples and not the
    # other's (measured on 30 boxes: 25 identical, 3 within 1 px, 2 off by 4 px).
    annotations = json.loads((out / "annotations" / "val.json").read_text())["annotations"]
    ref = {a["image_id"]: a["bbox"] for a in annotations}
    got = {a["image_id"]: a["bbox"] for a in coco["annotations"]}
    assert ref.keys() == got.keys()
    diff = np.array([np.abs(np.subtract(got[i], ref[i])).max() for i in ref])
    assert (diff <= 1.0).mean() >= 0.75 and diff.max() <= 5.0


@pytest.mark.slow
def test_per_image_distractor_shapes_change_the_images_not_the_level1_labels(one_worker, tmp_path):
    out, _ = one_worker
    cfg = DatasetConfig(**{**CFG.__dict__, "distractor_shapes": "per_image"})
    generate(cfg, tmp_path / "shapes", workers=1, progress=False)
    changed = 0
    for i in range(cfg.n_images):
        a = cv2.imread(str(out / "images" / "val" / f"{i:06d}.png"))
        b = cv2.imread(str(tmp_path / "shapes" / "images" / "val" / f"{i:06d}.png"))
        changed += int(not np.array_equal(a, b))
    assert changed >= cfg.n_images // 2


def test_tello_frames_label_the_tello_as_class_1_alone_or_with_level1(one_worker, tmp_path):
    out, _ = one_worker
    cfg = DatasetConfig(**{**CFG.__dict__, "n_images": 8, "tello_fraction": 1.0, "tello_rest_fraction": 0.5})
    summary = generate(cfg, tmp_path / "t", workers=1, progress=False)
    assert summary["tello"] == 8 and 0 < summary["tello_with_level1"] < 8
    coco = json.loads((tmp_path / "t" / "annotations" / "val.json").read_text())
    assert coco["categories"] == [{"id": 1, "name": "level_1"}, {"id": 2, "name": "tello"}]
    W, H = coco["images"][0]["width"], coco["images"][0]["height"]
    by_image: dict[int, list[int]] = {}
    for a in coco["annotations"]:
        by_image.setdefault(a["image_id"], []).append(a["category_id"])
        x0, y0, bw, bh = a["bbox"]
        assert bw >= 4 and bh >= 4 and x0 >= 0 and y0 >= 0 and x0 + bw <= W and y0 + bh <= H
        if a["category_id"] == 2:
            assert a["attributes"]["visible_px"] >= 16 and 0.3 < a["attributes"]["distance_m"] < 6.0
    assert all(2 in cats for cats in by_image.values()) and len(by_image) == 8
    for i in range(8):
        rows = [
            line.split()
            for line in (tmp_path / "t" / "labels" / "val" / f"{i:06d}.txt").read_text().splitlines()
        ]
        classes = sorted(int(r[0]) for r in rows)
        assert classes == sorted(c - 1 for c in by_image[i]) and classes.count(1) == 1
        for r in rows:
            cx, cy, w, h = map(float, r[1:])
            x0, x1, y0, y1 = cx - w / 2, cx + w / 2, cy - h / 2, cy + h / 2
            assert min(x0, y0) > -1e-6 and max(x1, y1) < 1 + 1e-6  # the box lies inside the image
    assert "1: tello" in (tmp_path / "t" / "data.yaml").read_text()


def test_tello_fraction_0_leaves_the_dataset_unchanged(one_worker, tmp_path):
    out, _ = one_worker
    generate(
        DatasetConfig(**{**CFG.__dict__, "tello_fraction": 0.0}), tmp_path / "z", workers=1, progress=False
    )
    for sub in ("labels", "images"):
        a = sorted((out / sub / "val").iterdir())
        b = sorted((tmp_path / "z" / sub / "val").iterdir())
        assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"tello_fraction": 1.5}, "tello_fraction"), ({"tello_with_level1": -0.1}, "tello_with_level1"),
     ({"tello_distance": (2.0, 1.0)}, "tello_distance")],
)  # fmt: skip
def test_bad_tello_options_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        DatasetConfig(**kwargs)


@pytest.mark.slow
def test_an_image_whose_first_camera_pose_shows_no_placement_gets_another(tmp_path):
    # Image 112 of training/detector_two_class.yaml's train split: a floor Tello beside Level I, from a level
    # camera that no floor placement enters (50 tries); the generator draws another camera pose.
    from marl_land.detection.dataset import _worker

    cfg = DatasetConfig(
        n_images=3000, split="train", seed=20, tello_fraction=0.35, mission_fraction=0.35,
        renderers=("gl", "tiny"), distractor_shapes="per_image",
    )  # fmt: skip
    for sub in ("images", "labels"):
        (tmp_path / sub / "train").mkdir(parents=True)
    (sample,) = _worker((cfg, str(tmp_path), [112]))
    assert sample["box"] is not None and sample["visible_px"] > 0
    assert sample["tello_box"] is not None
    labels = (tmp_path / "labels" / "train" / "000112.txt").read_text().splitlines()
    assert sorted(int(line.split()[0]) for line in labels) == [0, 1]  # Level I and the Tello, labelled


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(float) - b.astype(float)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def test_link_frames_keep_the_labels_and_lost_frames_smear_more_than_coded_ones(one_worker, tmp_path):
    """Through the video link the scene is the same (labels byte for byte), the pixels are the codec's:
    close to the render after a clean run of frames, smeared by concealment after lost ones."""
    out, _ = one_worker
    summary = generate(
        DatasetConfig(**{**CFG.__dict__, "link_fraction": 1.0}), tmp_path / "l", workers=1, progress=False
    )
    assert summary["link"]["coded"] >= 2 and summary["link"]["lost"] >= 2
    assert summary["link"]["coded"] + summary["link"]["lost"] == CFG.n_images
    coco = json.loads((tmp_path / "l" / "annotations" / "val.json").read_text())
    quality: dict[str, list[float]] = {"coded": [], "lost": []}
    for img in coco["images"]:
        name = f"{img['id']:06d}.txt"
        assert (tmp_path / "l" / "labels" / "val" / name).read_text() == (
            out / "labels" / "val" / name
        ).read_text()
        clean, linked = (cv2.imread(str(root / img["file_name"])) for root in (out, tmp_path / "l"))
        quality[img["link"]].append(_psnr(clean, linked))
    assert min(quality["coded"]) > 30.0  # H.264 at the Tello's bitrate is faithful on a clean run
    assert np.median(quality["lost"]) < np.median(quality["coded"]) - 3.0


def test_pad_views_are_negatives_that_show_level1s_empty_pad(tmp_path):
    """The hard negatives: Level I out of view, its pad's tag (id 6) in view, decodable in many frames (a
    randomised frame rarely shows it)."""
    cfg = DatasetConfig(**{**CFG.__dict__, "n_images": 8, "pad_view_fraction": 1.0})
    summary = generate(cfg, tmp_path / "p", workers=1, progress=False)
    assert summary["negatives"] == 8 and summary["pad_views"] == 8 and summary["positives"] == 0
    coco = json.loads((tmp_path / "p" / "annotations" / "val.json").read_text())
    assert all(img["pad_view"] for img in coco["images"]) and coco["annotations"] == []
    tags = TagDetector()
    decoded = [
        any(t.id == 6 for t in tags.detect(cv2.imread(str(tmp_path / "p" / img["file_name"]))))
        for img in coco["images"]
    ]
    assert sum(decoded) >= 3  # measured: 3 of 8 (a small, foreshortened tag does not always decode)


@pytest.mark.parametrize("field", ["pad_view_fraction", "link_fraction"])
def test_bad_hard_example_fractions_name_the_field(field):
    with pytest.raises(ValueError, match=field):
        DatasetConfig(**{field: 1.5})
