"""Check everything an experiment's episodes will load before the run directory is made.

:func:`check` resolves the world's renderer (``gl`` named where it cannot run is an error), builds every
drone's policy of every variant (the policy name, role, ``params`` and the
calibration, checked against the world's cameras; a perception fault of the scenario must target a policy
that has perception to inject it into) and loads what they would otherwise load lazily on their
first frame, each file once: the detector's weights (with the runtime the agent file asks for; a file torch
or ONNX Runtime cannot read is one error line) and the learned policy's model file. A mistake in an agent
file, a weights file or a calibration then ends the command with one ``marl-land: error:`` line before
anything is written, instead of failing every episode of a run.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from marl_land import assets
from marl_land.runner.experiment import Resolved

PPO_MEMBERS = ("data", "policy.pth")
"""What a Stable-Baselines3 model archive holds at least (``model.save``)."""


def _agents_path(value: str) -> Path:
    """A path of an agent file's params: relative to ``agents/``, or absolute."""
    path = Path(value).expanduser()
    return path if path.is_absolute() else assets.data_dir("agents") / path


def check(resolved: Resolved) -> None:
    """Build every policy of ``resolved`` and load its detector weights and model files (each once).

    Raises:
        ValueError: one line naming the agent file or the file that does not load, and what is wrong.
    """
    from marl_land.envs.faults import PERCEPTION_KINDS
    from marl_land.policies.registry import build_policy
    from marl_land.sim.renderer import resolve_renderer

    world = resolved.world
    # The renderer every world of the run would resolve (the world file's, or MARL_LAND_RENDERER): gl named
    # where it cannot run is one line now, not a failed episode per seed.
    resolve_renderer(world.renderer)
    control_dt = 1.0 / world.physics.control_hz
    detectors: dict[tuple[str | None, str], str] = {}
    models: dict[Path, str] = {}
    for variant in resolved.variants:
        scenario = resolved.spec.scenario_for(variant.cell)
        for drone, agent in variant.agents.items():
            policy = build_policy(agent, world, control_dt, drone)
            source = agent.source or "<agent>"
            for name, fault in scenario.faults.items():
                target = fault.drone or world.names[-1]
                if (
                    fault.kind in PERCEPTION_KINDS
                    and target == drone
                    and not hasattr(policy, "perception_faults")
                ):
                    raise ValueError(
                        f"scenario.faults.{name}: {fault.kind} acts in a policy's perception, and {source} "
                        f"(policy {agent.policy}) flying {drone} has none to inject it into"
                    )
            params = getattr(policy, "params", None)
            if getattr(params, "detector", None) == "yolo":
                key = (params.weights, params.detector_backend)  # type: ignore[union-attr]
                detectors.setdefault(key, source)
            model = getattr(params, "model", None)
            if isinstance(model, str):
                models.setdefault(_agents_path(model), source)
    for (weights, backend), source in detectors.items():
        _load_detector(weights, backend, source)
    for path, source in models.items():
        _check_model(path, source)


def _load_detector(weights: str | None, backend: str, source: str) -> None:
    from marl_land.detection import Detector

    path = None if weights is None else _agents_path(weights)
    try:
        Detector.load(path, backend=backend)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ValueError(f"{source}: params.weights: {exc}") from None


def _check_model(path: Path, source: str) -> None:
    if not path.is_file():
        raise ValueError(f"{source}: params.model: file not found: {path}")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            broken = archive.testzip()
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"{source}: params.model: {path}: not a Stable-Baselines3 model ({exc})") from None
    missing = [m for m in PPO_MEMBERS if m not in names]
    if missing or broken is not None:
        what = f"no {', '.join(missing)}" if missing else f"a corrupt member {broken}"
        raise ValueError(
            f"{source}: params.model: {path}: not a Stable-Baselines3 model ({what}); "
            "train one with `marl-land baseline train` or name a saved model"
        )
