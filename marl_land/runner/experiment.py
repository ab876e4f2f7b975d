"""An experiment resolved into what its episodes need: the world, the agents of each variant, the seeds.

A *variant* is one policy of the experiment (an agent file per drone; the files of the compared drones
vary) crossed with one cell of the sweep grid; every variant flies the
same episodes (episode ``i`` seeded ``seed + i``), so variants differ only in what is being compared. A
sweep may also fly one of the scenario's faults per cell (key ``scenario.faults``) or one sensor setting
(key ``scenario.sensors``: ``ideal``, ``documented``; :meth:`~marl_land.config.ExperimentSpec.scenario_for`):
the episode's other draws stay the same.
The resolved form is self-contained (world and agent files embedded): it is what ``config.yaml`` stores,
so ``--resume`` replays exactly what was started even if the files changed since.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from marl_land.config import (
    FAULT_SWEEP,
    SENSORS_SWEEP,
    AgentSpec,
    ExperimentSpec,
    WorldSpec,
    load_agent,
    load_world,
    parse_world,
)


@dataclass(frozen=True)
class Variant:
    """One policy configuration of an experiment.

    Attributes:
        name: unique, readable: the compared drone's agent name, plus ``[param=value, ...]`` for a sweep cell.
        policy: name of the compared drone's agent file (what summaries group by).
        agents: the agent spec per drone, with the experiment's parameter overrides applied.
        cell: the sweep values of this variant (``{"level_2.sigma": 150, ...}``).
    """

    name: str
    policy: str
    agents: dict[str, AgentSpec]
    cell: dict[str, Any]


@dataclass(frozen=True)
class Resolved:
    """An experiment with its world and agents loaded."""

    spec: ExperimentSpec
    world: WorldSpec
    variants: list[Variant]
    source: str

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved configuration (written as ``config.yaml``)."""
        return {
            "experiment": self.spec.model_dump(mode="json"),
            "source": self.source,
            "world": self.world.model_dump(mode="json"),
            "agents": {
                v.name: {r: a.model_dump(mode="json") for r, a in v.agents.items()} for v in self.variants
            },
            "variants": [{"name": v.name, "policy": v.policy, "cell": v.cell} for v in self.variants],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "config.yaml") -> Resolved:
        """Rebuild from :meth:`to_dict`'s output (``--resume``)."""
        try:
            spec = ExperimentSpec.model_validate(data["experiment"])
            world = parse_world(data["world"], f"{source}: world")
            variants = [
                Variant(
                    v["name"],
                    v["policy"],
                    {r: AgentSpec.model_validate(a) for r, a in data["agents"][v["name"]].items()},
                    dict(v["cell"]),
                )
                for v in data["variants"]
            ]
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{source}: not a marl_land run configuration (missing {exc})") from None
        except Exception as exc:  # pydantic errors of an edited file
            raise ValueError(f"{source}: invalid run configuration: {str(exc).splitlines()[0]}") from None
        return cls(spec, world, variants, data.get("source", source))


def _with_params(agent: AgentSpec, params: dict[str, Any]) -> AgentSpec:
    return agent.model_copy(update={"params": {**agent.params, **params}}) if params else agent


def resolve(spec: ExperimentSpec, source: str | Path = "<experiment>") -> Resolved:
    """Load the experiment's world and agents and expand its policies x sweep cells.

    Raises:
        ValueError: the agents, params or sweep name drones the world does not fly (or miss one).
    """
    world = load_world(spec.world)
    spec.check_drones(world)
    keys = list(spec.sweep)
    cells = [dict(zip(keys, values, strict=True)) for values in itertools.product(*spec.sweep.values())]
    loaded: dict[str, AgentSpec] = {}
    variants = []
    for files in spec.policies():
        agents = {d: loaded.setdefault(ref, load_agent(ref)) for d, ref in files.items()}
        policy = Path(files[spec.compared[0]]).stem
        for cell in cells:
            overrides: dict[str, dict[str, Any]] = {d: {} for d in agents}
            for key, value in {**spec.params, **cell}.items():
                if key in (FAULT_SWEEP, SENSORS_SWEEP):  # scenario cells: ExperimentSpec.scenario_for
                    continue
                drone, _, param = key.partition(".")
                overrides[drone][param] = value
            label = ", ".join(f"{k.split('.', 1)[1]}={v}" for k, v in cell.items())
            variants.append(
                Variant(
                    f"{policy}[{label}]" if label else policy,
                    policy,
                    {d: _with_params(a, overrides[d]) for d, a in agents.items()},
                    cell,
                )
            )
    return Resolved(spec, world, variants, str(source))
