"""How wide the shipped detector's boxes read: detected over true width, per class and true-width bin.

The tracking rule's size cue (``agents/level2_tracking.yaml``: range = the drone's width over the angle
its box subtends) is only as good as the box widths. Each ground-truth box of a YOLO-format split is
matched to the kept detection (NMS 0.5 / 0.4) of highest IoU, at least ``--min-iou``, of any class; the
ratio of their widths is binned by the true width, in pixels scaled to a 480 px wide image (the Tello's
render in the shipped worlds). The figures of ``TrackingLanderParams.down_sigmas`` come from::

    python benchmarks/detector_box_widths.py --data data/drones_v1 --split test

(``data/drones_v1``: the commands in ``training/detector_two_class.yaml``.) Prints JSON: per class and
bin, the boxes matched and the width ratio's median, mean, standard deviation and 10 / 90 % quantiles.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from marl_land.detection import Detector
from marl_land.detection.boxes import box_iou
from marl_land.detection.detector import shipped_weights
from marl_land.detection.yolo_config import CLASS_NAMES

BINS_PX = (0.0, 16.0, 24.0, 32.0, 48.0, 80.0, float("inf"))
"""True-width bins, px at 480 px image width."""


def run(data: str, split: str = "test", weights: str | None = None, min_iou: float = 0.3) -> dict:
    root = Path(data)
    images = sorted((root / "images" / split).glob("*.png"))
    if not images:
        raise SystemExit(f"{root / 'images' / split}: no .png images (make the split first)")
    detector = Detector.load(weights or shipped_weights(CLASS_NAMES[:2]))
    ratios: dict[str, list[tuple[float, float]]] = {n: [] for n in detector.class_names}
    for file in images:
        image = iio.imread(file)
        if image.ndim == 2:
            image = np.repeat(image[..., None], 3, axis=2)
        height, width = image.shape[:2]
        label_file = root / "labels" / split / f"{file.stem}.txt"
        text = label_file.read_text().strip() if label_file.exists() else ""
        found = detector.detect_with_classes(image)
        for line in text.splitlines():
            k, x, y, w, h = (float(v) for v in line.split())
            truth = np.array([x * width, y * height, w * width, h * height])
            ious = [float(box_iou(b[None], truth[None])[0, 0]) for b, _, _ in found]
            if not ious or max(ious) < min_iou:
                continue
            best = found[int(np.argmax(ious))]
            name = detector.class_names[int(k)]
            ratios[name].append((truth[2] * 480.0 / width, float(best[0][2]) / truth[2]))
    out: dict[str, list[dict]] = {}
    for name, rows in ratios.items():
        a = np.asarray(rows).reshape(-1, 2)
        out[name] = []
        for lo, hi in zip(BINS_PX[:-1], BINS_PX[1:], strict=True):
            r = a[(a[:, 0] >= lo) & (a[:, 0] < hi), 1]
            if len(r):
                out[name].append(
                    {
                        "true_width_px": [lo, hi],
                        "boxes": len(r),
                        "ratio_median": round(float(np.median(r)), 3),
                        "ratio_mean": round(float(r.mean()), 3),
                        "ratio_std": round(float(r.std()), 3),
                        "ratio_p10_p90": [round(float(q), 3) for q in np.quantile(r, [0.1, 0.9])],
                    }
                )
    return {"data": str(root), "split": split, "images": len(images), "classes": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="a YOLO-format dataset folder (images/, labels/)")
    ap.add_argument("--split", default="test")
    ap.add_argument("--weights", default=None, help="a checkpoint (default: the shipped two-class one)")
    ap.add_argument("--min-iou", type=float, default=0.3)
    args = ap.parse_args()
    print(json.dumps(run(args.data, args.split, args.weights, args.min_iou), indent=1))


if __name__ == "__main__":
    main()
