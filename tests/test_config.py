"""World files: the shipped paper_lab scene, and one-line errors for every kind of bad file."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from marl_land import assets
from marl_land.config import WorldSpec, load_world, parse_world


@pytest.fixture(scope="module")
def paper_lab_dict() -> dict:
    """The shipped paper_lab world as plain YAML data (each test mutates a deep copy)."""
    return yaml.safe_load(assets.resolve("worlds", "paper_lab").read_text(encoding="utf-8"))


def _write(tmp_path: Path, data: object, name: str = "bad_world.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _load_error(name_or_path: str | Path) -> str:
    with pytest.raises(ValueError) as info:
        load_world(name_or_path)
    msg = str(info.value)
    assert "\n" not in msg and "\r" not in msg, f"error is not one line: {msg!r}"
    return msg


# ------------------------------------------------------------------------------------ the shipped world
def test_paper_lab_has_what_the_paper_needs():
    spec = load_world("paper_lab")
    assert isinstance(spec, WorldSpec)
    assert spec.name == "paper_lab"
    # Tags 0-5 on the board for Level II's PnP, each of positive size.
    assert sorted(t.id for t in spec.tags) == [0, 1, 2, 3, 4, 5]
    assert all(t.size > 0 for t in spec.tags)
    # Level I's pad carries tag 6, which fits on it.
    assert spec.site("level_1").tag_id == 6
    assert 0 < spec.site("level_1").tag_size < min(spec.site("level_1").size)
    # Level II's zone is beside the pad, not overlapping it (disc vs. the square pad's half-width).
    gap = math.dist(spec.site("level_1").position[:2], spec.site("level_2").position[:2])
    assert gap >= spec.site("level_2").radius + max(spec.site("level_1").size) / 2
    assert gap < 2.0, "the zone should be beside the pad"
    # Both drones, with the airframes the paper uses.
    assert set(spec.drones) == {"level_1", "level_2"}
    assert spec.drones["level_1"].airframe == "level1_quad"
    assert spec.drones["level_2"].airframe == "tello"
    assert spec.physics.physics_hz % spec.physics.control_hz == 0


def test_load_by_name_and_by_path_agree(tmp_path, paper_lab_dict):
    by_name = load_world("paper_lab")
    by_path = load_world(assets.resolve("worlds", "paper_lab"))
    copied = load_world(_write(tmp_path, paper_lab_dict, "copy.yaml"))
    assert by_name == by_path == copied


def test_specs_are_frozen():
    spec = load_world("paper_lab")
    with pytest.raises(ValueError):
        spec.site("level_1").tag_id = 7  # type: ignore[misc]


def test_parse_world_names_its_source(paper_lab_dict):
    data = copy.deepcopy(paper_lab_dict)
    data["drones"]["level_1"]["site"]["tag_size"] = 0.0
    with pytest.raises(ValueError, match=r"^<mine>: drones\.level_1\.site\.pad\.tag_size: "):
        parse_world(data, "<mine>")


# ------------------------------------------------------------------------------------------- bad files
def _set(*keys_and_value) -> Callable[[dict], None]:
    *keys, value = keys_and_value

    def mutate(d: dict) -> None:
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return mutate


def _delete(*keys) -> Callable[[dict], None]:
    def mutate(d: dict) -> None:
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]

    return mutate


def _zone_on_pad(d: dict) -> None:
    px, py, _ = d["drones"]["level_1"]["site"]["position"]
    d["drones"]["level_2"]["site"]["position"] = [px + 0.3, py, 0.0]


def _third_drone(d: dict) -> None:
    """A third drone (a copy of level_2) landing beside level_2."""
    third = copy.deepcopy(d["drones"]["level_2"])
    third["priority"] = 3
    third["start"]["position"] = [1.2, 1.5, 0.0]
    third["site"]["position"] = [1.35, 3.1, 0.0]
    d["drones"]["level_3"] = third


def _camera(drone: str, **fields) -> Callable[[dict], None]:
    return lambda d: d["drones"][drone]["camera"].update(fields)


# (mutation, expected "<field.path>" right after "<file>: ", substring of the message)
BAD_WORLDS = {
    "unknown_key": (_set("physics", "physic_hz", 240), "physics.physic_hz", "Extra inputs"),
    "unknown_top_level_key": (_set("wind", {"steady": [1, 0, 0]}), "wind", "Extra inputs"),
    "bad_drone_name": (
        lambda d: d["drones"].__setitem__("Level 3", copy.deepcopy(d["drones"]["level_2"])),
        "drones.Level 3.[key]",
        "pattern",
    ),
    "wrong_type_pad_size": (
        _set("drones", "level_1", "site", "size", "big"),
        "drones.level_1.site.pad.size",
        "tuple",
    ),
    "unknown_site_kind": (
        _set("drones", "level_2", "site", "kind", "helipad"),
        "drones.level_2.site",
        "'pad', 'zone'",
    ),
    "priorities_out_of_order": (
        lambda d: (_third_drone(d), d["drones"]["level_3"].update(priority=1)),
        None,
        "increase down the list",
    ),
    "priorities_partly_given": (
        lambda d: (_third_drone(d), d["drones"]["level_3"].pop("priority")),
        None,
        "for every drone or none",
    ),
    "sites_overlap_between_tellos": (
        lambda d: (_third_drone(d), d["drones"]["level_3"]["site"].update(position=[0.9, 3.1, 0.0])),
        None,
        "drones.level_3.site overlaps drones.level_2.site",
    ),
    "one_drone": (_delete("drones", "level_2"), None, "at least two drones"),
    "wrong_type_rate": (_set("physics", "physics_hz", "fast"), "physics.physics_hz", "integer"),
    "fractional_rate": (_set("physics", "physics_hz", 240.5), "physics.physics_hz", "integer"),
    "wrong_literal": (_set("physics", "force_update", "sometimes"), "physics.force_update", "control"),
    "negative_tag_size": (lambda d: d["tags"][0].update(size=-0.3), "tags.0.size", "greater than 0"),
    "nan_position": (
        lambda d: d["tags"][2].update(position=[float("nan"), 4.5, 1.0]),
        "tags.2.position.0",
        "finite",
    ),
    "short_vector": (lambda d: d["tags"][1].update(position=[0.0, 4.5]), "tags.1.position.2", "required"),
    "rates_do_not_divide": (_set("physics", "physics_hz", 250), "physics", "multiple of control_hz"),
    "duplicate_tag_id_pad": (lambda d: d["tags"][5].update(id=6), None, "repeated: [6]"),
    "duplicate_tag_id_board": (lambda d: d["tags"][1].update(id=0), None, "repeated: [0]"),
    "zone_overlaps_pad": (_zone_on_pad, None, "drones.level_2.site overlaps drones.level_1.site"),
    "pad_tag_too_big": (_set("drones", "level_1", "site", "tag_size", 0.7), None, "site.tag_size"),
    "render_aspect_ratio": (
        _camera("level_2", render_resolution=[480, 480]),
        "drones.level_2.camera",
        "aspect ratio",
    ),
    "camera_far_not_beyond_near": (_camera("level_1", near=1.0, far=0.5), "drones.level_1.camera", "far"),
    "camera_far_equals_near": (_camera("level_1", near=0.5, far=0.5), "drones.level_1.camera", "far"),
    "drones_too_close": (
        lambda d: d["drones"]["level_2"]["start"].update(
            position=d["drones"]["level_1"]["start"]["position"]
        ),
        None,
        "closer than 0.3 m",
    ),
    "missing_site": (_delete("drones", "level_1", "site"), "drones.level_1.site", "Field required"),
    "missing_tag_size": (_delete("tags", 0, "size"), "tags.0.size", "Field required"),
    "missing_camera_fov": (
        _delete("drones", "level_1", "camera", "fov_deg"),
        "drones.level_1.camera.fov_deg",
        "required",
    ),
}


@pytest.mark.parametrize("case", list(BAD_WORLDS), ids=list(BAD_WORLDS))
def test_bad_world_is_one_line_naming_file_and_field(tmp_path, paper_lab_dict, case):
    mutate, field, fragment = BAD_WORLDS[case]
    data = copy.deepcopy(paper_lab_dict)
    mutate(data)
    path = _write(tmp_path, data)
    msg = _load_error(path)
    prefix = f"{path.resolve()}: "
    assert msg.startswith(prefix), msg
    if field is not None:
        assert msg.startswith(f"{prefix}{field}: "), msg
    assert fragment in msg, msg


def test_several_problems_report_the_first_and_count_the_rest(tmp_path, paper_lab_dict):
    data = copy.deepcopy(paper_lab_dict)
    data["tags"][0]["size"] = -1.0
    data["tags"][3]["size"] = -1.0
    msg = _load_error(_write(tmp_path, data))
    assert "tags.0.size" in msg and msg.endswith("(+1 more)"), msg


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("name: paper_lab\npad: {position: [0, 2, 0]\n", "invalid YAML at line"),
        ("name: x\n\tpad: 1\n", "invalid YAML"),
        ("- name: paper_lab\n- pad: {}\n", "expected a mapping at the top level, got list"),
        ("just a string\n", "expected a mapping at the top level, got str"),
        ("", "expected a mapping at the top level, got NoneType"),
    ],
    ids=["unclosed_flow", "tab_indent", "top_level_list", "top_level_scalar", "empty_file"],
)
def test_unparseable_file_is_one_line_naming_file(tmp_path, text, fragment):
    path = tmp_path / "broken.yaml"
    path.write_text(text, encoding="utf-8")
    msg = _load_error(path)
    assert msg.startswith(f"{path.resolve()}: "), msg
    assert fragment in msg, msg


def test_non_utf8_file_is_one_line_naming_file(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    msg = _load_error(path)
    assert msg.startswith(f"{path.resolve()}: "), msg
    assert "UTF-8" in msg, msg


@pytest.mark.parametrize("name", ["missing.yaml", "sub/missing_world", "missing.yml"])
def test_non_existent_path(tmp_path, name):
    path = tmp_path / name
    msg = _load_error(path)
    assert str(path) in msg and "not found" in msg, msg


def test_directory_is_not_a_world(tmp_path):
    folder = tmp_path / "folder.yaml"
    folder.mkdir()
    msg = _load_error(folder)
    assert str(folder) in msg, msg


def test_unknown_world_name_lists_available():
    msg = _load_error("no_such_world")
    assert "'no_such_world'" in msg, msg
    assert "available:" in msg and "paper_lab" in msg.split("available:")[1], msg


# ------------------------------------------------------------------------------------ roles as data
def test_paper_lab_priorities_and_roles_come_from_the_file():
    spec = load_world("paper_lab")
    assert spec.names == ["level_1", "level_2"]
    assert spec.priority == {"level_1": 1, "level_2": 2}
    assert [spec.drones[n].role for n in spec.names] == ["level_1", "level_2"]
    assert spec.higher("level_2") == ["level_1"] and spec.higher("level_1") == []
    assert spec.lower("level_1") == ["level_2"]


def test_first_version_pad_and_zone_keys_still_load(paper_lab_dict):
    """A world file of the first version (top-level ``pad`` and ``zone``) gives the same world."""
    old = copy.deepcopy(paper_lab_dict)
    for name, key in (("level_1", "pad"), ("level_2", "zone")):
        site = old["drones"][name].pop("site")
        site.pop("kind")
        old[key] = site
        old["drones"][name].pop("priority")
    assert parse_world(old, "<old>") == parse_world(paper_lab_dict, "<new>").model_copy(
        update={
            "drones": {
                n: d.model_copy(update={"priority": None})
                for n, d in parse_world(paper_lab_dict).drones.items()
            }
        }
    )


def test_three_drones_in_list_order_without_priorities(paper_lab_dict):
    data = copy.deepcopy(paper_lab_dict)
    _third_drone(data)
    for d in data["drones"].values():
        d.pop("priority")
    spec = parse_world(data)
    assert spec.names == ["level_1", "level_2", "level_3"]
    assert spec.priority == {"level_1": 1, "level_2": 2, "level_3": 3}
    assert spec.higher("level_3") == ["level_1", "level_2"]
    assert spec.drones["level_3"].role == "level_2"


# ------------------------------------------------------------------------------------ extends
def test_shipped_paper_timeline_is_paper_lab_with_other_starts():
    base, variant = load_world("paper_lab"), load_world("paper_timeline")
    assert variant.name == "paper_timeline"
    assert variant.drones["level_2"].start.position == (1.0, -0.5, 0.0)
    assert variant.drones["level_1"].start.position == (-1.5, 1.0, 0.0)
    # Everything else, the cameras, sites and yaws included, is paper_lab's.
    for name in ("level_1", "level_2"):
        a, b = base.drones[name], variant.drones[name]
        assert b.model_copy(update={"start": a.start}) == a
        assert b.start.yaw == a.start.yaw
    assert (variant.tags, variant.boards, variant.physics) == (base.tags, base.boards, base.physics)


def test_extends_merges_mappings_and_replaces_other_values(tmp_path):
    _write(tmp_path, {
        "extends": "paper_lab", "name": "windy",
        "physics": {"wind": {"steady": [1.0, 0.0, 0.0]}},   # one key of a nested mapping
        "tags": [{"id": 0, "size": 0.2, "position": [0.0, 4.499, 1.0], "rpy": [1.5707963, 0.0, 0.0]}],
    }, "windy.yaml")  # fmt: skip
    base, spec = load_world("paper_lab"), load_world(tmp_path / "windy.yaml")
    assert spec.physics.wind.steady == (1.0, 0.0, 0.0)
    assert spec.physics.wind.gust_time_constant == base.physics.wind.gust_time_constant
    assert spec.physics.physics_hz == base.physics.physics_hz
    assert [t.id for t in spec.tags] == [0]  # a list replaces the base's, it does not append
    assert spec.drones == base.drones


def test_extends_a_relative_file_through_a_chain(tmp_path, paper_lab_dict):
    _write(tmp_path, {**paper_lab_dict, "name": "mine"}, "mine.yaml")
    (tmp_path / "sub").mkdir()
    _write(tmp_path, {"extends": "../mine.yaml", "name": "a", "flight_area": [-2.0, 2.0, -1.0, 4.0]},
           "sub/a.yaml")  # fmt: skip
    _write(tmp_path, {"extends": "a.yaml", "name": "b"}, "sub/b.yaml")
    spec = load_world(tmp_path / "sub" / "b.yaml")
    assert spec.name == "b" and spec.flight_area == (-2.0, 2.0, -1.0, 4.0)


@pytest.mark.parametrize(
    ("files", "fragment"),
    [
        ({"a.yaml": {"extends": "b.yaml", "name": "a"}, "b.yaml": {"extends": "a.yaml", "name": "b"}},
         "a cycle (a.yaml -> b.yaml -> a.yaml)"),
        ({"a.yaml": {"extends": "a.yaml", "name": "a"}}, "a cycle (a.yaml -> a.yaml)"),
        ({"a.yaml": {"extends": "no_such_world", "name": "a"}}, "unknown world 'no_such_world'"),
        ({"a.yaml": {"extends": ["paper_lab"], "name": "a"}}, "expected a world name or file"),
        ({"a.yaml": {"extends": "paper_lab", "drones": {"level_2": {"start": {"yaw": "x"}}}}},
         "drones.level_2.start.yaw"),
    ],
    ids=["cycle", "self", "unknown-base", "not-a-name", "bad-override"],
)  # fmt: skip
def test_bad_extends_is_one_line_naming_the_file(tmp_path, files, fragment):
    for name, data in files.items():
        _write(tmp_path, data, name)
    msg = _load_error(tmp_path / "a.yaml")
    assert msg.startswith(str(tmp_path)) and fragment in msg, msg
