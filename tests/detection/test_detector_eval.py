"""Detector evaluation on a dataset split (`marl-land detector eval`) and the detector benchmark."""

from __future__ import annotations

import json

import numpy as np
import pytest

from marl_land.cli import main
from marl_land.detection import Detector
from marl_land.detection.dataset import DatasetConfig, generate
from marl_land.detection.evaluate import evaluate_detector
from marl_land.detection.train import read_labels

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
RATES = ("map50", "map50_95", "precision_at_conf_0.5", "recall_at_conf_0.5", "recall_at_conf_0.5_min16px")


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    """Eight rendered, labelled images in a split named ``test`` (a seed no shipped split uses)."""
    root = tmp_path_factory.mktemp("level1_tiny")
    generate(DatasetConfig(n_images=8, seed=7, split="test", negative_fraction=0.25), root, progress=False)
    return root


@pytest.fixture(scope="module")
def shipped():
    return Detector.load()


@pytest.fixture(scope="module")
def default_eval(tiny_dataset, shipped, tmp_path_factory):
    """The shipped detector's figures on the tiny split, and where its PR curve went."""
    plot = tmp_path_factory.mktemp("eval") / "plots" / "pr.png"
    return evaluate_detector(shipped, tiny_dataset, "test", plot=plot), plot


def test_eval_reports_rates_counts_and_writes_the_pr_curve(tiny_dataset, default_eval, shipped):
    res, plot = default_eval
    for key in RATES:
        assert 0.0 <= res[key] <= 1.0, key
    labels = [read_labels(f) for f in sorted((tiny_dataset / "labels" / "test").glob("*.txt"))]
    assert res["images"] == 8
    assert res["positives"] == sum(len(lab) for lab in labels) > 0
    assert res["detections"] == res["true_positives"] + res["false_positives"]
    assert res["recall_at_conf_0.5"] == pytest.approx(res["true_positives"] / res["positives"], abs=1e-4)
    assert res["positives_min16px"] <= res["positives"]
    # AP50 >= AP50:95: a match at a stricter IoU is also one at 0.5.
    assert res["map50"] >= res["map50_95"]
    assert 0 < res["latency_ms_median"] <= res["latency_ms_p95"]
    assert res["backend"] == shipped.backend  # "onnx" by default where onnxruntime is installed
    assert plot.read_bytes()[:8] == PNG_SIGNATURE


def test_operating_point_does_not_depend_on_the_detectors_thresholds(tiny_dataset, default_eval):
    strict = Detector.load(conf_threshold=0.9, iou_threshold=0.1)
    res = evaluate_detector(strict, tiny_dataset, "test")
    for key in (*RATES, "detections"):
        assert res[key] == default_eval[0][key], key


@pytest.mark.slow
def test_cli_eval_prints_json(tiny_dataset, tmp_path, capsys):
    plot = tmp_path / "pr.png"
    rc = main(["detector", "eval", "--data", str(tiny_dataset), "--plot", str(plot), "--json"])
    out, _ = capsys.readouterr()
    assert rc == 0
    res = json.loads(out)
    assert {"map50", "map50_95", "recall_at_conf_0.5", "precision_at_conf_0.5"} <= set(res)
    assert res["split"] == "test" and res["images"] == 8
    assert plot.is_file()


@pytest.mark.parametrize("where", ["split", "dataset"])
def test_cli_eval_missing_data_is_one_error_line(tiny_dataset, tmp_path, capsys, where):
    data, split = (tiny_dataset, "nope") if where == "split" else (tmp_path / "absent", "test")
    rc = main(["detector", "eval", "--data", str(data), "--split", split, "--plot", str(tmp_path / "p.png")])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("marl-land: error: ")
    assert "Traceback" not in err
    missing = data / "images" / split if where == "split" else data
    assert str(missing) in lines[0]
    assert not (tmp_path / "p.png").exists()


@pytest.mark.slow
def test_bench_detector_times_the_torch_backend_on_split_frames(tiny_dataset):
    from marl_land.bench import detector as bench

    res = bench.run(frames=4, data_dir=tiny_dataset, split="test", n_images=3)
    assert res["frames"].startswith("test split: first 3 images")
    assert res["frame_size"] == "480x360" and res["input_size"] == 416
    lat = res["torch"]["latency_ms"]
    assert 0 < lat["median"] <= lat["p95"]
    if "latency_ms" in res["onnx"]:
        assert res["median_ratio_torch_over_onnx"] > 0
    else:
        assert res["median_ratio_torch_over_onnx"] is None and res["onnx"]["unavailable"]


def test_eval_on_all_negative_split_has_no_ap(tmp_path, shipped):
    """A split without any ground truth: AP is undefined (None), precision is still reported."""
    root = tmp_path / "ds"
    generate(DatasetConfig(n_images=2, seed=3, split="neg", negative_fraction=1.0), root, progress=False)
    res = evaluate_detector(shipped, root, "neg")
    assert res["positives"] == 0
    assert res["map50"] is None and res["map50_95"] is None and res["recall_at_conf_0.5_min16px"] is None
    assert res["recall_at_conf_0.5"] == 0.0
    assert np.isfinite(res["latency_ms_median"])


@pytest.mark.slow
def test_bench_detector_renders_frames_without_a_test_split(tmp_path):
    from marl_land.bench import detector as bench

    res = bench.run(frames=2, data_dir=tmp_path / "absent", n_images=2)
    assert res["frames"] == "rendered: 2 Level II views of paper_lab with Level I in view"
    assert res["torch"]["latency_ms"]["median"] > 0
