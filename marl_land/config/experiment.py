"""Experiment files (``experiments/*.yaml``): the spec and its loader."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field, ValidationError, field_validator, model_validator

from marl_land import assets
from marl_land.config.agent import RewardSpec
from marl_land.config.common import FiniteFloat, _Spec
from marl_land.config.loading import format_error, load_agent, load_world, read_yaml
from marl_land.config.scenario import FAULT_SWEEP, NO_FAULT, SENSOR_SETTINGS, SENSORS_SWEEP, ScenarioSpec
from marl_land.config.world import WorldSpec


class EnvOptionsSpec(_Spec):
    """Environment options of an experiment (see :mod:`marl_land.envs.landing`)."""

    render_cameras: bool = True
    reward: RewardSpec = RewardSpec()


class ExperimentSpec(_Spec):
    """An experiment file: a world, an agent file per drone, the scenario, episodes and seed.

    ``agents`` maps each drone of the world (by name) to an agent file. A drone may list several: each is
    a *policy* of the experiment, flown on the same episodes (same seeds, same scenarios). When several
    drones list agent files, the lists have one length and are read side by side: policy ``k`` flies the
    ``k``-th file of every such drone (two Tellos flying the same rule). ``sweep`` maps
    ``"<drone>.<param>"`` to a list of values; every combination is a cell, crossed with the policies.
    ``params`` fixes agent parameters for all episodes (same ``"<drone>.<param>"`` keys as the sweep, or
    nested ``{drone: {param: value}}``). Drone names are checked against the world when it is loaded.
    """

    name: str = ""
    """Defaults to the file's stem."""
    description: str = ""
    world: str = "paper_lab"
    agents: dict[str, str | list[str]]
    episodes: Annotated[int, Field(ge=1, le=100_000)] = 1
    seed: Annotated[int, Field(ge=0)] = 0
    """Episode ``i`` is seeded with ``seed + i`` for every policy and sweep cell."""
    max_time: Annotated[float, Field(gt=0, le=3600)] = 90.0
    """Simulated seconds before an episode is truncated."""
    scenario: ScenarioSpec = ScenarioSpec()
    params: dict[str, object] = {}
    sweep: dict[str, list[FiniteFloat | int | str | bool]] = {}
    env: EnvOptionsSpec = EnvOptionsSpec()
    video: bool = True
    """Write an MP4 of episode 0 of each policy (overview beside Level II's annotated camera)."""
    video_fps: Annotated[float, Field(gt=0, le=60)] = 10.0
    expect: dict[str, object] = {}
    """Thresholds on the summary metrics, for every policy or per policy (:mod:`marl_land.config.expect`);
    a run of a file with expectations checks them and exits 1 when one fails."""
    paper_timeline: bool = False
    """Set the paper's flight timeline (Level I seen at 11 s, landing decided at 37 s) beside episode 0's."""
    notes: str = ""
    """Text added under the timeline in ``summary.md`` (e.g. where and why the run differs from the paper)."""

    @field_validator("params", mode="after")
    @classmethod
    def _flatten(cls, params: dict[str, object]) -> dict[str, object]:
        flat: dict[str, object] = {}
        for key, value in params.items():
            if isinstance(value, dict):
                flat.update({f"{key}.{k}": v for k, v in value.items()})
            else:
                flat[key] = value
        for key in flat:
            _role_param(key)
        return flat

    @field_validator("sweep", mode="after")
    @classmethod
    def _sweep_keys(cls, sweep: dict[str, list[object]]) -> dict[str, list[object]]:
        for key, values in sweep.items():
            if key.startswith("scenario."):
                if key not in (FAULT_SWEEP, SENSORS_SWEEP):
                    raise ValueError(
                        f"{key!r}: of the scenario only {FAULT_SWEEP!r} and {SENSORS_SWEEP!r} can be swept"
                    )
                if key == SENSORS_SWEEP and (bad := [v for v in values if v not in SENSOR_SETTINGS]):
                    raise ValueError(f"{key}: {bad} are no sensor settings (one of {list(SENSOR_SETTINGS)})")
            else:
                _role_param(key)
            if not values:
                raise ValueError(f"{key}: needs at least one value")
        return sweep

    @field_validator("expect", mode="after")
    @classmethod
    def _expectations(cls, block: dict[str, object]) -> dict[str, object]:
        from marl_land.config.expect import parse_block  # pure: no simulator, no runner

        parse_block(block, where="")
        return block

    @model_validator(mode="after")
    def _swept_faults(self) -> ExperimentSpec:
        for fault in self.sweep.get(FAULT_SWEEP, []):
            if fault != NO_FAULT and fault not in self.scenario.faults:
                raise ValueError(
                    f"sweep: {FAULT_SWEEP}: {fault!r} is no fault of the scenario "
                    f"(faults: {sorted(self.scenario.faults)}, or {NO_FAULT!r})"
                )
        return self

    def scenario_for(self, cell: dict[str, object]) -> ScenarioSpec:
        """The scenario of a sweep cell: the file's, with only the cell's fault when it sweeps faults and
        the cell's sensor setting when it sweeps them."""
        scenario = self.scenario
        if (fault := cell.get(FAULT_SWEEP)) is not None:
            scenario = scenario.only(str(fault))
        if (setting := cell.get(SENSORS_SWEEP)) is not None:
            scenario = scenario.model_copy(update={"sensors": str(setting)})
        return scenario

    @model_validator(mode="after")
    def _policies(self) -> ExperimentSpec:
        lengths = {n: len(a) for n, a in self.agents.items() if isinstance(a, list)}
        if any(k == 0 for k in lengths.values()):
            raise ValueError(f"agents: an empty list of agent files for {sorted(lengths)}")
        if len(set(lengths.values())) > 1:
            raise ValueError(f"agents: the drones that list several agent files list as many each: {lengths}")
        return self

    @property
    def compared(self) -> list[str]:
        """The drones whose agent file varies between policies (those that list several), else the
        lowest-priority drone named: the first of them names each policy."""
        listed = [n for n, a in self.agents.items() if isinstance(a, list)]
        return listed or list(self.agents)[-1:]

    def policies(self) -> list[dict[str, str]]:
        """Drone -> agent file, per policy of the experiment (see the class docstring)."""
        count = max((len(a) for a in self.agents.values() if isinstance(a, list)), default=1)
        return [
            {n: (a[k] if isinstance(a, list) else a) for n, a in self.agents.items()} for k in range(count)
        ]

    def check_drones(self, world: WorldSpec) -> None:
        """Raise ``ValueError`` unless the agents, params, sweep and scenario name the world's drones (every
        drone an agent file, no other name)."""
        missing = [n for n in world.drones if n not in self.agents]
        unknown = [n for n in self.agents if n not in world.drones]
        if missing or unknown:
            raise ValueError(
                f"agents: world {world.name} flies {world.names}"
                + (f"; no agent file for {missing}" if missing else "")
                + (f"; no such drone {unknown}" if unknown else "")
            )
        for what, keys in (("params", self.params), ("sweep", self.sweep)):
            for key in keys:
                if key in (FAULT_SWEEP, SENSORS_SWEEP):
                    continue
                drone, _ = _role_param(key)
                if drone not in world.drones:
                    raise ValueError(f"{what}: {key!r}: no drone {drone!r} in world {world.name}")
        for what, by_drone in (
            ("scenario.start_jitter", self.scenario.start_jitter),
            ("scenario.camera_rate_hz", self.scenario.camera_rate_hz),
        ):
            for drone in by_drone:
                if drone not in world.drones:
                    raise ValueError(f"{what}: no drone {drone!r} in world {world.name}")
        for name, fault in self.scenario.faults.items():
            if fault.drone is not None and fault.drone not in world.drones:
                raise ValueError(
                    f"scenario.faults.{name}.drone: no drone {fault.drone!r} in world {world.name}"
                )


def _role_param(key: str) -> tuple[str, str]:
    drone, _, param = key.partition(".")
    if not drone or not param:
        raise ValueError(f"{key!r}: expected '<drone>.<parameter>' (e.g. 'level_2.sigma')")
    return drone, param


def parse_experiment(data: dict, source: str = "<experiment>", name: str = "") -> ExperimentSpec:
    """Validate an already-parsed experiment mapping (``source`` names it in errors)."""
    try:
        spec = ExperimentSpec.model_validate(data)
    except ValidationError as err:
        raise ValueError(format_error(source, err)) from None
    return spec if spec.name else spec.model_copy(update={"name": name or "experiment"})


def load_experiment(name_or_path: str | Path) -> tuple[ExperimentSpec, Path]:
    """Load an experiment by shipped name (``"paper"``) or by path, validated, with its file; the world and
    agent files it names are checked to exist and validate too.

    Raises:
        ValueError: one line naming the file and the field path of the first problem.
    """
    path = assets.resolve("experiments", name_or_path)
    spec = parse_experiment(read_yaml(path), str(path), name=path.stem)
    try:
        world = load_world(spec.world)
    except ValueError as exc:
        raise ValueError(f"{path}: world: {exc}") from None
    try:
        spec.check_drones(world)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    for drone, refs in spec.agents.items():
        for ref in refs if isinstance(refs, list) else [refs]:
            try:
                agent = load_agent(ref)
            except ValueError as exc:
                raise ValueError(f"{path}: agents.{drone}: {exc}") from None
            role = world.drones[drone].role
            if agent.role != role:
                raise ValueError(
                    f"{path}: agents.{drone}: {agent.source} is an agent for {agent.role}, and {drone} "
                    f"(landing on a {world.site(drone).kind}) needs one for {role}"
                )
    return spec, path
