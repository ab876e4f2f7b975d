"""Export of the detector's network to ONNX, for the ``"onnx"`` backend of :class:`~.detector.Detector`.

What is exported is the network's forward only: a fixed ``(1, 3, S, S)`` float32 RGB input in ``[0, 1]``
(``S`` the checkpoint's input size) named ``images``, and the two raw head maps ``out32`` (stride 32) and
``out16`` (stride 16), logits, as :meth:`~marl_land.detection.yolo.YoloV4Tiny.forward` returns them.
Letterbox, decode and NMS stay outside the graph: letterbox and NMS are the torch backend's code, the decode
the same float32 arithmetic in numpy (:func:`~marl_land.detection.yolo_config.decode_numpy`), so both
backends run the same post-processing and ONNX Runtime inference needs no torch. The exporter is
``torch.onnx.export(dynamo=True)`` (needs ``onnxscript``), weights embedded in the one file.

The file's ``metadata_props`` hold the checkpoint's SHA-256, its epoch and the network configuration;
:meth:`Detector.load(backend="onnx") <marl_land.detection.detector.Detector.load>` refuses a file whose
hash does not match the checkpoint beside it.
"""

from __future__ import annotations

import contextlib
import io
import logging
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from marl_land.detection.detector import (
    META_CONFIG,
    META_EPOCH,
    META_SHA256,
    ONNX_INPUT,
    ONNX_OUTPUTS,
    Detector,
    OnnxForward,
    config_to_json,
    file_sha256,
    resolve_weights,
)

__all__ = ["export_onnx"]


def _quiet_export(model: torch.nn.Module, x: torch.Tensor) -> Any:
    """``torch.onnx.export`` without its progress lines on stdout (they would break ``--json`` output) and
    its warnings about optional torchvision ops this network does not use."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return torch.onnx.export(
                model,
                (x,),
                dynamo=True,
                external_data=False,
                input_names=[ONNX_INPUT],
                output_names=list(ONNX_OUTPUTS),
                verbose=False,
            )
    finally:
        logger.setLevel(level)


def export_onnx(weights: str | Path | None = None, out: str | Path | None = None) -> dict[str, Any]:
    """Export the checkpoint ``weights`` (default: the shipped weights) to ``out`` (default: beside it,
    same stem, ``.onnx``); the file is replaced atomically.

    When onnxruntime is installed, the export is checked: both backends' raw outputs on two seeded
    random inputs, ``max_abs_diff`` (logits) reported; otherwise ``max_abs_diff`` is None.

    Returns ``{"onnx", "weights", "sha256", "input_shape", "opset", "size_mb", "max_abs_diff"}``.

    Raises:
        ValueError: onnx / onnxscript missing, or the checkpoint cannot be loaded (see ``Detector.load``).
    """
    try:
        import onnx
        import onnxscript  # noqa: F401  (torch.onnx's dynamo exporter imports it)
    except ImportError:
        raise ValueError("ONNX export needs onnx and onnxscript: pip install marl_land[onnx]") from None
    file = resolve_weights(weights)
    det = Detector.load(file, backend="torch")  # validates the checkpoint: a bad file is one ValueError line
    model = det.model
    assert isinstance(model, torch.nn.Module)
    target = Path(out) if out is not None else file.with_suffix(".onnx")
    s = det.config.input_size
    g = torch.Generator().manual_seed(0)
    x = torch.rand((1, 3, s, s), generator=g)
    with torch.no_grad():
        program = _quiet_export(model, x)
    proto = program.model_proto
    ckpt = torch.load(file, map_location="cpu", weights_only=True)
    meta = {
        META_SHA256: file_sha256(file),
        META_CONFIG: config_to_json(det.config),
        META_EPOCH: str(ckpt.get("epoch", "")),
    }
    del proto.metadata_props[:]
    for key, value in meta.items():
        proto.metadata_props.add(key=key, value=value)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(target.name + ".tmp")
    onnx.save(proto, str(tmp))
    tmp.replace(target)

    max_abs_diff: float | None = None
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        pass
    else:
        forward = OnnxForward(target)
        diffs = []
        for seed in (0, 1):
            xi = torch.rand((1, 3, s, s), generator=torch.Generator().manual_seed(seed))
            with torch.no_grad():
                ref = [r.numpy() for r in model(xi)]
            got = forward(np.ascontiguousarray(xi.numpy()))
            diffs += [float(np.abs(a - b).max()) for a, b in zip(ref, got, strict=True)]
        max_abs_diff = max(diffs)
    return {
        "onnx": str(target),
        "weights": str(file),
        "sha256": meta[META_SHA256],
        "input_shape": [1, 3, s, s],
        "opset": int(next((o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")), 0)),
        "size_mb": round(target.stat().st_size / 1e6, 2),
        "max_abs_diff": max_abs_diff,
    }
