"""Reading the files: bounded YAML, one-line errors (:func:`format_error`), worlds and agents."""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from marl_land import assets
from marl_land.config.agent import AgentSpec
from marl_land.config.world import WorldSpec
from marl_land.yaml_io import load_yaml

_Params = TypeVar("_Params", bound=BaseModel)


def format_error(source: str, err: ValidationError, prefix: str = "") -> str:
    """A pydantic error as the one line a user reads: ``<source>: <prefix><field.path>: <what is wrong>``,
    with the count of further errors (the CLI prints it after ``marl-land: error:``)."""
    first = err.errors()[0]
    loc = ".".join(str(part) for part in first["loc"])
    msg = first["msg"].removeprefix("Value error, ")
    more = f" (+{err.error_count() - 1} more)" if err.error_count() > 1 else ""
    # Cross-field checks (model validators) have no location: their messages name the fields themselves.
    where = f"{prefix}{loc}: " if loc else prefix.rstrip(".") + ": " if prefix else ""
    return f"{source}: {where}{msg}{more}"


def read_yaml(path: Path) -> dict:
    """Parse a YAML mapping within :mod:`marl_land.yaml_io`'s bounds; any problem -> one ``ValueError`` line
    naming the file."""
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def parse_world(data: dict, source: str = "<world>") -> WorldSpec:
    """Validate an already-parsed world mapping (``source`` names it in errors)."""
    try:
        return WorldSpec.model_validate(data)
    except ValidationError as err:
        raise ValueError(format_error(source, err)) from None


def load_world(name_or_path: str | Path) -> WorldSpec:
    """Load a world by shipped name (``"paper_lab"``) or by path, validated.

    A world file may start from another: ``extends: paper_lab`` (a shipped name, or a path relative to the
    file) takes that world and overrides what the file gives. Mappings merge key by key, to any depth
    (``drones: {level_2: {start: {position: [...]}}}`` moves one drone's start and keeps the rest);
    any other value, lists included, replaces the base's.

    Raises:
        ValueError: one line naming the file and the field path of the first problem.
    """
    path = assets.resolve("worlds", name_or_path)
    return parse_world(_world_data(path, ()), str(path))


def _world_data(path: Path, chain: tuple[Path, ...]) -> dict:
    """A world file's mapping with its ``extends`` chain merged in (base first)."""
    data = read_yaml(path)
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str) or not base:
        raise ValueError(f"{path}: extends: expected a world name or file, got {base!r}")
    relative = path.parent / base
    try:
        base_path = relative.resolve() if relative.is_file() else assets.resolve("worlds", base)
    except ValueError as err:
        raise ValueError(f"{path}: extends: {err}") from None
    if base_path in (*chain, path):
        loop = " -> ".join(p.name for p in (*chain, path, base_path))
        raise ValueError(f"{path}: extends: {base!r} closes a cycle ({loop})")
    return _merged(_world_data(base_path, (*chain, path)), data)


def _merged(base: dict, override: dict) -> dict:
    """``base`` with ``override``'s keys: mappings merged recursively, every other value replaced."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def load_agent(name_or_path: str | Path) -> AgentSpec:
    """Load an agent file by shipped name (``"level1_tag_follower"``) or by path, validated.

    Raises:
        ValueError: one line naming the file and the field path of the first problem.
    """
    path = assets.resolve("agents", name_or_path)
    data = read_yaml(path)
    try:
        return AgentSpec.model_validate({**data, "source": str(path)})
    except ValidationError as err:
        raise ValueError(format_error(str(path), err)) from None


def validate_params(model: type[_Params], agent: AgentSpec) -> _Params:
    """Validate an agent's ``params`` with a policy's parameter model; errors name the file and field."""
    try:
        return model.model_validate(agent.params)
    except ValidationError as err:
        raise ValueError(format_error(agent.source or "<agent>", err, prefix="params.")) from None
