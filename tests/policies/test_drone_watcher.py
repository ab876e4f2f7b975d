"""The lander's drone watcher (``marl_land.policies.drone_watcher``): oracle boxes, classes, the
detector's runtime and network."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from marl_land.config import load_agent, load_world
from marl_land.policies.lander import ORACLE_KEY
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.registry import build_policy, lander_spec
from tests.policies.scripted import (
    DT,
    ClassifyingScriptedDetector,
    Feed,
    ScriptedDetector,
    fly,
    paper,
    until_state,
)


def test_oracle_mode_reads_the_privileged_box_and_needs_it(spec):
    oracle = PaperLander(spec, PaperLanderParams(detector="oracle"))
    assert oracle.privileged_keys == (ORACLE_KEY,)
    assert PaperLander(spec, PaperLanderParams()).privileged_keys == ()
    feed = Feed()
    feed.extra[ORACLE_KEY] = np.array([120.0, 90.0, 50.0, 30.0, 0.0], np.float32)  # not in view
    fly(oracle, feed, 0.5)
    assert oracle.state == "normal" and oracle.debug["boxes"] == []
    feed.extra[ORACLE_KEY] = np.array([120.0, 90.0, 50.0, 30.0, 1.0], np.float32)
    until_state(oracle, feed, "waiting")
    assert oracle.debug["boxes"] == [([120.0, 90.0, 50.0, 30.0], 1.0)]
    blind = PaperLander(spec, PaperLanderParams(detector="oracle"))
    with pytest.raises(ValueError, match=r"detector: oracle needs the env built with oracle_bbox=True"):
        fly(blind, Feed(), 0.2)  # the first new frame in normal flight


def test_detector_backend_param_picks_the_runtime(spec):
    import importlib.util

    import torch
    from pydantic import ValidationError

    before = torch.get_num_threads()
    try:
        forced = PaperLander(spec, PaperLanderParams(detector_backend="torch"))
        assert forced.detector_backend is None  # loaded on the first detection
        forced.watcher.load()
        assert forced.detector_backend == "torch"
        assert torch.get_num_threads() == 1  # a policy's forward runs on one core
    finally:
        torch.set_num_threads(before)
    auto = PaperLander(spec, PaperLanderParams())
    auto.watcher.load()
    has_ort = importlib.util.find_spec("onnxruntime") is not None
    assert auto.detector_backend == ("onnx" if has_ort else "torch")
    if has_ort:
        assert auto.watcher.detector.model.threads == 1
    injected, _ = paper(spec)
    assert injected.detector_backend is None  # a scripted detector does not say
    with pytest.raises(ValidationError, match="detector_backend"):
        PaperLanderParams(detector_backend="tensorrt")


def test_boxes_keep_their_classes_in_confidence_order_and_a_fault_box_takes_the_default(spec):
    from marl_land.policies.lander import DEFAULT_CLASS, ClassifyingDetector

    det = ClassifyingScriptedDetector()
    assert isinstance(det, ClassifyingDetector) and not isinstance(ScriptedDetector(), ClassifyingDetector)
    det.boxes = [([100.0, 90.0, 20.0, 16.0], 0.7, 1), ([300.0, 120.0, 50.0, 30.0], 0.9, 0)]
    lander = PaperLander(spec, PaperLanderParams(), detector=det)
    lander.detect(Feed()(), new_frame=True)
    assert [c for _, c in lander.boxes] == [0.9, 0.7] and lander.watcher.classes == ["level_1", "tello"]

    class ExtraBox:  # a fault that adds a false box and keeps the real ones
        def boxes(self, t, boxes, image_size):
            return [*boxes, (np.array([10.0, 10.0, 8.0, 8.0], np.float32), 0.95)]

    lander.perception_faults = ExtraBox()
    lander.detect(Feed()(), new_frame=True)
    assert lander.watcher.classes == [DEFAULT_CLASS, "level_1", "tello"]
    # A one-class detector (a plain callable) names no class: every box is Level I's.
    plain = ScriptedDetector()
    plain.boxes = [([100.0, 90.0, 20.0, 16.0], 0.7)]
    one = PaperLander(spec, PaperLanderParams(), detector=plain)
    one.detect(Feed()(), new_frame=True)
    assert one.watcher.classes == [DEFAULT_CLASS]


def test_oracle_rows_take_the_class_of_their_drone(world):

    three = load_world("three_drones")
    last = three.names[-1]
    spec = lander_spec(load_agent("level2_paper_oracle"), three, DT, drone=last)
    assert spec.higher_classes == ("level_1", "tello")
    assert lander_spec(load_agent("level2_paper_rule"), world, DT).higher_classes == ("level_1",)
    oracle = PaperLander(spec, PaperLanderParams(detector="oracle"))
    obs = Feed()()
    obs[ORACLE_KEY] = np.array([[120.0, 90.0, 50.0, 30.0, 0.0], [200.0, 100.0, 20.0, 12.0, 1.0]], np.float32)
    oracle.detect(obs, new_frame=True)
    assert oracle.watcher.classes == ["tello"]  # row 0 (Level I) out of view


def test_a_drone_that_waits_for_a_tello_loads_the_two_class_network():
    from marl_land.detection.detector import SHIPPED_DRONES_WEIGHTS, SHIPPED_WEIGHTS, shipped_weights

    assert shipped_weights(()).name == Path(SHIPPED_WEIGHTS).name
    assert shipped_weights(("level_1",)).name == Path(SHIPPED_WEIGHTS).name
    assert shipped_weights(("level_1", "tello")).name == Path(SHIPPED_DRONES_WEIGHTS).name
    three = load_world("three_drones")
    agent = load_agent("level2_paper_rule")
    second = build_policy(agent, three, DT, "level_2")  # waits for Level I only: the paper's network
    third = build_policy(agent, three, DT, "level_3")  # waits for a Tello too
    assert second.watcher.load().class_names == ("level_1",)
    assert third.watcher.load().class_names == ("level_1", "tello")
