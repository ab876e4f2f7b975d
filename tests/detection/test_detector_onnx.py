"""ONNX export and the ``"onnx"`` backend of the detector (skipped without onnxruntime / onnx / onnxscript,
except the errors that a missing runtime or export must give)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch

from marl_land import assets
from marl_land.cli import main
from marl_land.detection import Detector
from marl_land.detection.detector import SHIPPED_WEIGHTS
from marl_land.detection.yolo import YoloV4Tiny, YoloV4TinyConfig

# Every test here loads the network and exports it to ONNX (about 10 s): not the fast tier.
pytestmark = pytest.mark.slow


def _checkpoint(path):
    """A small random-weight checkpoint (not the shipped one), in train.py's format."""
    cfg = YoloV4TinyConfig(input_size=128, width=0.25)
    torch.manual_seed(0)
    torch.save(
        {
            "model": YoloV4Tiny(cfg).state_dict(),
            "model_config": {"num_classes": 1, "input_size": 128, "width": 0.25},
            "anchors": [list(a) for a in cfg.anchors],
        },
        path,
    )
    return path


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A copy of the shipped weights and its ONNX export beside it (same stem)."""
    for module in ("onnxruntime", "onnx", "onnxscript"):
        pytest.importorskip(module)
    from marl_land.detection.export import export_onnx

    folder = tmp_path_factory.mktemp("onnx")
    weights = folder / "level1.pt"
    shutil.copy(assets.data_dir("agents") / SHIPPED_WEIGHTS, weights)
    info = export_onnx(weights)
    return weights, info


@pytest.fixture(scope="module")
def rendered_frame():
    """Level II's camera view with Level I about 2.5 m ahead (as test_detector's shipped-weights test)."""
    import pybullet as p

    from marl_land.sim.world import World

    with World("paper_lab") as world:
        l1, l2 = world.drones["level_1"], world.drones["level_2"]
        quat = p.getQuaternionFromEuler((0, 0, np.pi / 2))
        p.resetBasePositionAndOrientation(l2.body_id, (0.6, 1.5, 1.0), quat, physicsClientId=world.client)
        p.resetBasePositionAndOrientation(
            l1.body_id, (0.8, 4.0, 1.3), (0, 0, 0, 1), physicsClientId=world.client
        )
        l2.read_state()
        return world.render_camera("level_2")


@pytest.mark.slow
def test_export_writes_onnx_beside_the_weights_and_matches_torch(exported):
    weights, info = exported
    onnx_file = weights.with_suffix(".onnx")
    assert info["onnx"] == str(onnx_file) and onnx_file.is_file()
    # Exported at the checkpoint's inference size (416 for the shipped weights; see MODEL_CARD.md).
    size = Detector.load(weights).config.input_size
    assert size == 416 and info["input_shape"] == [1, 3, size, size]
    assert info["max_abs_diff"] is not None and info["max_abs_diff"] < 1e-4


@pytest.mark.slow
def test_raw_outputs_match_torch_on_a_frame(exported, rendered_frame):
    from marl_land.detection.detector import preprocess

    weights, _ = exported
    ref, onnx_det = Detector.load(weights, backend="torch"), Detector.load(weights, backend="onnx")
    assert onnx_det.backend == "onnx" and ref.backend == "torch"
    x, _, _ = preprocess(rendered_frame, ref.config.input_size)
    with torch.no_grad():
        expected = [t.numpy() for t in ref.model(torch.from_numpy(x))]
    got = onnx_det.model(x)
    assert [g.shape for g in got] == [(1, 18, 13, 13), (1, 18, 26, 26)]  # strides 32 and 16 at 416
    for a, b in zip(expected, got, strict=True):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-4)


def test_onnx_backend_finds_the_same_boxes_as_torch(exported, rendered_frame):
    weights, _ = exported
    found_torch = Detector.load(weights, backend="torch")(rendered_frame)
    for source in (weights, weights.with_suffix(".onnx")):  # beside the weights, or the .onnx itself
        found_onnx = Detector.load(source, backend="onnx")(rendered_frame)
        assert len(found_onnx) == len(found_torch) == 1  # one drone in view
        (box_o, conf_o), (box_t, conf_t) = found_onnx[0], found_torch[0]
        np.testing.assert_allclose(box_o, box_t, atol=0.5)
        assert conf_o == pytest.approx(conf_t, abs=1e-4)


def test_onnx_from_another_checkpoint_is_refused(exported, tmp_path):
    weights, _ = exported
    other = _checkpoint(tmp_path / "other.pt")  # different weights, a stale .onnx copied beside them
    shutil.copy(weights.with_suffix(".onnx"), tmp_path / "other.onnx")
    with pytest.raises(ValueError, match=r"another checkpoint.*re-export with `marl-land detector export"):
        Detector.load(other, backend="onnx")
    # The same holds when the .onnx is named directly and its checkpoint sits beside it.
    with pytest.raises(ValueError, match="another checkpoint"):
        Detector.load(tmp_path / "other.onnx", backend="onnx")


@pytest.mark.slow
def test_cli_export_json(exported, tmp_path, capsys):
    weights, _ = exported
    out = tmp_path / "sub" / "x.onnx"
    rc = main(["detector", "export", "--weights", str(weights), "--out", str(out), "--json"])
    stdout, _ = capsys.readouterr()
    assert rc == 0
    info = json.loads(stdout)  # nothing else on stdout: the exporter's progress lines are silenced
    assert info["onnx"] == str(out) and out.is_file() and info["max_abs_diff"] < 1e-4


# ----------------------------------------------------------------------- backend="auto" (the default)
def test_auto_runs_the_shipped_export_on_onnxruntime():
    pytest.importorskip("onnxruntime")
    det = Detector.load()  # the shipped weights and the .onnx exported from them (sha256 checked)
    assert det.backend == "onnx" and det.config.input_size == 416
    assert Detector.load(backend="torch").backend == "torch"  # the explicit override
    assert Detector.load(backend="onnx").backend == "onnx"
    # A size other than the export's: only torch runs it.
    assert Detector.load(input_size=320).backend == "torch"


def test_auto_falls_back_to_torch(exported, tmp_path, monkeypatch):
    import warnings

    from marl_land.detection import detector as detector_module

    weights, _ = exported
    plain = _checkpoint(tmp_path / "plain.pt")  # no export beside it: torch, without a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Detector.load(plain).backend == "torch"
    stale = _checkpoint(tmp_path / "stale.pt")  # an export of other weights beside it: torch, with a warning
    shutil.copy(weights.with_suffix(".onnx"), tmp_path / "stale.onnx")
    with pytest.warns(RuntimeWarning, match=r"stale\.onnx was exported from another checkpoint.*torch"):
        assert Detector.load(stale).backend == "torch"
    with pytest.raises(ValueError, match="another checkpoint"):  # asked for explicitly, it is an error
        Detector.load(stale, backend="onnx")
    # An .onnx file named directly is run on ONNX Runtime (torch cannot read it).
    assert Detector.load(weights.with_suffix(".onnx")).backend == "onnx"
    # Without onnxruntime the export is not used, silently.
    monkeypatch.setattr(detector_module, "_has_onnxruntime", lambda: False)
    assert Detector.load(weights).backend == "torch"
    # A missing checkpoint is the torch backend's error, not a fallback.
    with pytest.raises(ValueError, match="detector weights not found"):
        Detector.load(tmp_path / "missing.pt")


def test_onnx_intra_op_threads(exported):
    from marl_land.detection.detector import ONNX_THREADS

    weights, _ = exported
    for threads, expected in ((None, ONNX_THREADS), (1, 1)):
        det = Detector.load(weights, backend="onnx", threads=threads)
        assert det.model.threads == expected
        assert det.model.session.get_session_options().intra_op_num_threads == expected
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="threads must be a positive integer"):
            Detector.load(weights, threads=bad)


def test_torch_threads_are_set_only_when_asked(tmp_path):
    weights = _checkpoint(tmp_path / "w.pt")
    before = torch.get_num_threads()
    try:
        Detector.load(weights, backend="torch")
        assert torch.get_num_threads() == before
        Detector.load(weights, backend="torch", threads=1)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_onnx_backend_runs_without_importing_torch():
    pytest.importorskip("onnxruntime")
    code = (
        "import sys, numpy as np;"
        "from marl_land.detection import Detector;"
        "det = Detector.load(threads=1);"
        "det(np.full((360, 480, 3), 90, np.uint8));"
        "print(det.backend, 'torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["onnx", "False"]


def test_numpy_top_candidates_are_torch_topk():
    from marl_land.detection.detector import _top_candidates

    rng = np.random.default_rng(0)
    det = rng.random((2535, 6), dtype=np.float32)  # distinct scores: topk's order is defined
    boxes, scores, classes = _top_candidates(det, 300)
    t = torch.from_numpy(det)
    t_scores = t[:, 4] * t[:, 5:].max(1).values
    keep = torch.topk(t_scores, 300).indices
    np.testing.assert_array_equal(boxes, t[keep, :4].double().numpy())
    np.testing.assert_array_equal(scores, t_scores[keep].double().numpy())
    np.testing.assert_array_equal(classes, np.zeros(300))  # one class
    assert _top_candidates(det[:10], 300)[0].shape == (10, 4)


def test_numpy_top_candidates_give_the_best_class_of_two():
    from marl_land.detection.detector import _top_candidates

    rng = np.random.default_rng(1)
    det = rng.random((500, 7), dtype=np.float32)  # 2 classes
    boxes, scores, classes = _top_candidates(det, 50)
    t = torch.from_numpy(det)
    best = t[:, 5:].max(1)
    keep = torch.topk(t[:, 4] * best.values, 50).indices
    np.testing.assert_array_equal(classes, best.indices[keep].numpy())
    np.testing.assert_array_equal(scores, (t[:, 4] * best.values)[keep].double().numpy())


# ------------------------------------------------------------------ errors that need no onnxruntime
def test_missing_onnx_file_says_to_export(tmp_path):
    pytest.importorskip("onnxruntime")
    weights = _checkpoint(tmp_path / "w.pt")
    with pytest.raises(ValueError, match=r"w\.onnx.*marl-land detector export"):
        Detector.load(weights, backend="onnx")


def test_missing_onnxruntime_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # `import onnxruntime` now raises ImportError
    weights = _checkpoint(tmp_path / "w.pt")
    with pytest.raises(ValueError, match=r"backend 'onnx' needs onnxruntime: pip install onnxruntime"):
        Detector.load(weights, backend="onnx")


def test_unknown_backend_and_onnx_file_with_torch_backend(tmp_path):
    with pytest.raises(ValueError, match="unknown detector backend 'tensorrt'"):
        Detector.load(backend="tensorrt")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="needs backend='onnx'"):
        Detector.load(tmp_path / "w.onnx", backend="torch")
