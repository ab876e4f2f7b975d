"""Bad input never reaches a traceback: generated malformed files through the CLI, malformed arrays to the
detector and the localiser.

Each generated file is guaranteed invalid (an unknown key, a leaf of the wrong kind, a file that is not a
YAML mapping); the CLI must end with exit code 2 and exactly one ``marl-land: error:`` line on stderr,
before it writes anything. Should a mutation be accepted, the run stops at :class:`_Reached` (nothing is
flown) and the property fails.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from marl_land import assets
from marl_land.cli import main
from marl_land.config import load_world
from marl_land.runner import run as run_module

EXAMPLES = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


class _Reached(Exception):
    """Raised where a run would start: the generated file was accepted."""


@pytest.fixture
def no_flying(monkeypatch: pytest.MonkeyPatch) -> None:
    def reached(*args: object, **kwargs: object) -> None:
        raise _Reached("a malformed file was accepted")

    monkeypatch.setattr(run_module, "_locked", reached)


def _shipped(kind: str, name: str) -> dict[str, Any]:
    return yaml.safe_load(assets.resolve(kind, name).read_text(encoding="utf-8"))


WORLD = _shipped("worlds", "paper_lab")
AGENT = _shipped("agents", "level2_no_avoidance")
EXPERIMENT = {
    "name": "prop",
    "world": "paper_lab",
    "agents": {"level_1": "level1_tag_follower", "level_2": "level2_no_avoidance"},
    "episodes": 2,
    "seed": 1,
    "max_time": 1.0,
    "scenario": {"wind_speed": [0, 0.5]},
    "env": {"render_cameras": False},
    "video": False,
    "expect": {"collision_rate": {"max": 0}},
}


def _places(data: Any, path: tuple = ()) -> tuple[list[tuple], list[tuple]]:
    """The paths of every mapping and of every scalar leaf (lists included) in ``data``."""
    maps, leaves = [], []
    if isinstance(data, dict):
        maps.append(path)
        items: Any = data.items()
    elif isinstance(data, list):
        items = enumerate(data)
    else:
        return [], [path]
    for key, value in items:
        m, lv = _places(value, (*path, key))
        maps += m
        leaves += lv
    return maps, leaves


def _at(data: Any, path: tuple) -> Any:
    for key in path:
        data = data[key]
    return data


@st.composite
def malformed(draw: st.DrawFn, base: dict[str, Any]) -> bytes:
    """The bytes of a file that must not validate: ``base`` with one sure mistake, or not a YAML mapping."""
    kind = draw(st.sampled_from(["unknown_key", "wrong_leaf", "not_a_mapping", "bad_yaml", "not_utf8"]))
    if kind == "not_a_mapping":
        value = draw(st.one_of(st.lists(st.integers(), max_size=3), st.integers(), st.text(max_size=20)))
        text = yaml.safe_dump(value)
        if isinstance(yaml.safe_load(text), dict):
            text = "[1, 2]\n"
        return text.encode()
    if kind == "bad_yaml":
        return draw(
            st.sampled_from(["a: [1, 2\n", "a: {b: 1\n", "\tkey: 1\n", "a: b: c\n", "- a\nb: 1\n"])
        ).encode()
    if kind == "not_utf8":
        return b"name: \xff\xfe\x80 bad\n"
    data = yaml.safe_load(yaml.safe_dump(base))
    maps, leaves = _places(data)
    if kind == "unknown_key":
        where = draw(st.sampled_from(maps))
        key = "zz_" + draw(st.text("abcdefghij_", min_size=1, max_size=8))
        _at(data, where)[key] = draw(st.sampled_from(["zz-not-a-value", 12345, [1, "x"]]))
    else:
        where = draw(st.sampled_from(leaves))
        old = _at(data, where)
        # A string leaf becomes a mapping, a number or a bool a word: never coercible to the old kind.
        new = {"zz": [1, 2]} if isinstance(old, str) else draw(st.sampled_from(["abc", "1,5", "n/a"]))
        _at(data, where[:-1])[where[-1]] = new
    return yaml.safe_dump(data).encode()


def _one_error_line(argv: list[str], out: Path) -> str:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    text = err.getvalue()
    assert rc == 2, text
    assert text.count("\n") == 1 and text.startswith("marl-land: error: "), text
    assert "Traceback" not in text
    assert not out.exists()
    return text


@EXAMPLES
@given(data=malformed(WORLD))
@pytest.mark.slow
def test_a_malformed_world_is_one_line_exit_2(no_flying: None, data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        world = Path(tmp) / "world.yaml"
        world.write_bytes(data)
        exp = Path(tmp) / "exp.yaml"
        exp.write_text(yaml.safe_dump({**EXPERIMENT, "world": str(world)}), encoding="utf-8")
        out = Path(tmp) / "out"
        assert str(world) in _one_error_line(["run", str(exp), "--out", str(out)], out)
        _one_error_line(["demo", "--world", str(world), "--out", str(out)], out)


@EXAMPLES
@given(data=malformed(AGENT))
@pytest.mark.slow
def test_a_malformed_agent_file_is_one_line_exit_2(no_flying: None, data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        agent = Path(tmp) / "agent.yaml"
        agent.write_bytes(data)
        agents = {"level_1": "level1_tag_follower", "level_2": str(agent)}
        exp = Path(tmp) / "exp.yaml"
        exp.write_text(yaml.safe_dump({**EXPERIMENT, "agents": agents}), encoding="utf-8")
        out = Path(tmp) / "out"
        assert str(agent) in _one_error_line(["run", str(exp), "--out", str(out)], out)


@EXAMPLES
@given(data=malformed(EXPERIMENT))
@pytest.mark.slow
def test_a_malformed_experiment_is_one_line_exit_2(no_flying: None, data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        exp = Path(tmp) / "exp.yaml"
        exp.write_bytes(data)
        out = Path(tmp) / "out"
        _one_error_line(["run", str(exp), "--out", str(out)], out)
        _one_error_line(["compare", str(exp), "--out", str(out)], out)


def test_the_unmutated_files_are_accepted(no_flying: None, tmp_path: Path) -> None:
    # The properties above mean something only if their base files are valid: these reach the run.
    world, agent = tmp_path / "world.yaml", tmp_path / "agent.yaml"
    world.write_text(yaml.safe_dump(WORLD), encoding="utf-8")
    agent.write_text(yaml.safe_dump(AGENT), encoding="utf-8")
    agents = {"level_1": "level1_tag_follower", "level_2": str(agent)}
    exp = tmp_path / "exp.yaml"
    exp.write_text(yaml.safe_dump({**EXPERIMENT, "world": str(world), "agents": agents}), encoding="utf-8")
    with pytest.raises(_Reached):
        main(["run", str(exp), "--out", str(tmp_path / "out")])


# ------------------------------------------------------------------------ malformed arrays: detector


@pytest.fixture(scope="module")
def detector() -> Any:
    from marl_land.detection import Detector

    return Detector.load()


BAD_IMAGES = st.one_of(
    # wrong dtype (NaN included where the dtype holds it)
    st.builds(
        lambda dtype, nan: np.full((32, 32, 3), np.nan if nan else 1, dtype=dtype),
        st.sampled_from([np.float32, np.float64]),
        st.booleans(),
    ),
    st.builds(
        lambda dtype: np.zeros((32, 32, 3), dtype=dtype), st.sampled_from([np.int16, np.uint16, bool, object])
    ),
    # wrong shape or empty, as uint8
    st.builds(
        lambda shape: np.zeros(shape, dtype=np.uint8),
        st.sampled_from(
            [(), (0,), (0, 0, 3), (0, 32, 3), (32, 32), (32, 32, 1), (32, 32, 4), (4, 4, 3), (2, 32, 32, 3)]
        ),
    ),
    # not an array at all
    st.sampled_from([None, "image.png", [[1, 2, 3]], 3.0]),
)


@settings(max_examples=40, deadline=None)
@given(image=BAD_IMAGES)
def test_a_malformed_image_to_the_detector_is_one_value_error_line(detector: Any, image: Any) -> None:
    with pytest.raises(ValueError) as info:
        detector(image)
    assert "\n" not in str(info.value) and str(info.value).startswith("image must be")


# ------------------------------------------------------------------------ malformed arrays: localiser


@pytest.fixture(scope="module")
def localizer() -> Any:
    from marl_land import geometry as g
    from marl_land.perception.pnp import Localizer

    world = load_world("paper_lab")
    K = np.array([[400.0, 0, 240], [0, 400.0, 180], [0, 0, 1]])
    return Localizer(K, None, g.camera_mount(world.drones["level_2"].camera), g.tag_map(world))


GOOD = np.array([[10.0, 20.0], [30.0, 20.0], [30.0, 40.0], [10.0, 40.0]])
BAD_CORNERS = st.one_of(
    st.builds(
        lambda shape: np.zeros(shape),
        st.sampled_from([(), (0,), (0, 2), (4,), (4, 3), (2, 4), (8, 2), (4, 2, 1)]),
    ),
    st.builds(
        lambda i, j, v: _with(GOOD, i, j, v),
        st.integers(0, 3),
        st.integers(0, 1),
        st.sampled_from([np.nan, np.inf, -np.inf]),
    ),
    st.sampled_from(
        [None, "corners", [[1, 2], [3]], np.array([["a", "b"]] * 4), np.full((4, 2), None, dtype=object)]
    ),
)


def _with(a: np.ndarray, i: int, j: int, value: float) -> np.ndarray:
    out = a.copy()
    out[i, j] = value
    return out


@settings(max_examples=40, deadline=None)
@given(corners=BAD_CORNERS, tag_id=st.sampled_from([0, 3, 99]))
def test_malformed_corners_to_the_localiser_are_one_value_error_line(
    localizer: Any, corners: Any, tag_id: int
) -> None:
    good = SimpleNamespace(id=1, corners=GOOD)
    with pytest.raises(ValueError) as info:
        localizer.locate([good, SimpleNamespace(id=tag_id, corners=corners)])
    assert "\n" not in str(info.value) and str(info.value).startswith("detections[1]")


@pytest.mark.parametrize(
    "detections",
    [np.zeros((4, 2)), "tags", 5, None, [SimpleNamespace(id="1", corners=GOOD)],
     [SimpleNamespace(id=1.0, corners=GOOD)], [SimpleNamespace(corners=GOOD)], [object()]],
    ids=["ndarray", "str", "int", "none", "str_id", "float_id", "no_id", "object"],
)  # fmt: skip
def test_malformed_detections_to_the_localiser_are_one_value_error_line(
    localizer: Any, detections: Any
) -> None:
    with pytest.raises(ValueError) as info:
        localizer.locate(detections)
    assert "\n" not in str(info.value) and "detections" in str(info.value)
    assert localizer.locate([]).ok is False  # no detections is no fix, not an error
