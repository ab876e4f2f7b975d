"""The record of one episode: a line of ``episodes.jsonl``, read as a typed object.

The runner writes each finished episode's metrics (:func:`marl_land.runner.episode.run_episode`, plus the
provenance digest it was flown with) and each failed episode's record
(:func:`marl_land.runner.run.failure_record`) as one JSON object per line; the report, the comparison, the
tables, the replay, JUnit and the analysis scripts read them back through :func:`parse_episode` (which
:func:`marl_land.runner.rundir.read_episodes` calls on every line). A line becomes a
:class:`MeasuredEpisode` or, where it says ``"failed": true`` (the episode raised, or its worker process
died), a :class:`FailedEpisode`: the two kinds of :class:`EpisodeRecord`.

A record is its line: the dict ``json.loads`` makes of it, of a subclass whose attributes read its keys
when asked, so that:

* what is written stays exactly what the runner produced: the runner writes its dicts, and a record
  written again (``--retry-failed`` rewrites the lines it keeps) is the same JSON, key for key;
* the lines of older versions load as they are. Fields that older lines lack (marked *absent in older
  lines* below) read as ``None`` where the readers have always taken them as optional; any other field
  missing from a line raises ``KeyError`` when it is read, as indexing the line did;
* code that compares, copies or edits whole lines (:mod:`marl_land.runner.table` merges runs by
  comparing them, :mod:`marl_land.runner.replay` compares a replay's metrics with them) still can.

Units: times in s from the episode's start (the simulated clock), distances in m, image sizes in px of
the drone's rendered image. *Ground truth* is the simulator's (the env's privileged ``infos``, which no
policy sees); *the policy's own* is what the focus drone's policy reported (its state, its decision, its
threshold). The *focus* drone is the first drone whose agent the experiment compares (``level_2`` in the
paper's experiments): the ``level2_*`` figures are its, whatever its name. A drone's name in a key drops
its underscore (``level1`` for ``level_1``); the per-drone methods take either form.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, TypeAlias

__all__ = [
    "DetectorCounts",
    "Episode",
    "EpisodeRecord",
    "FailedEpisode",
    "MeasuredEpisode",
    "PairOutcome",
    "is_failed",
    "parse_episode",
    "parse_episodes",
]


def is_failed(record: Mapping[str, Any]) -> bool:
    """Whether a line of ``episodes.jsonl`` (a record or the plain dict of one) records a failed episode
    (an exception or a dead worker)."""
    return bool(record.get("failed"))


def _drone_key(drone: str) -> str:
    """A drone's name as the keys write it: ``level_1`` -> ``level1`` (a name without ``_`` is kept)."""
    return drone.replace("_", "")


@dataclass(frozen=True)
class DetectorCounts:
    """The focus drone's detector over the new frames its policy ran it on while it looked for Level I
    (states ``normal``, ``looking`` and ``waiting``; the paper's rule, waiting, only at its samples; not the
    frames its camera check found unusable): the policy's kept boxes scored against the ground-truth box
    of the highest-priority drone. All zero where the policy runs no detector."""

    frames: int
    """Frames scored."""
    hits: int
    """Frames with a kept box of IoU >= 0.5 with the true box."""
    misses: int
    """Frames where the true box was in the image and no kept box matched it."""
    false_positives: int
    """Kept boxes that matched no true box (summed over the frames)."""


@dataclass(frozen=True)
class PairOutcome:
    """One pair of drones (ground truth): ``pairs["<higher>|<lower>"]``, by priority."""

    min_separation_m: float | None
    """Smallest 3D distance between the two drones' centres while the higher one was airborne, m (None:
    it never was)."""
    min_separation_xy_m: float | None
    """The same, horizontal distance, m."""
    contacts: int
    """Contacts between the two (count)."""
    lower_first: bool
    """The lower-priority drone touched down while the higher-priority one flew."""


class EpisodeRecord(dict[str, Any]):
    """One line of ``episodes.jsonl``: the fields every line has, finished or failed.

    Build one with :func:`parse_episode`. The record is a dict of the line's keys and values as
    ``json.loads`` gave them (``json.dumps`` writes it back key for key); its attributes read those keys
    (see the module's docstring for absent keys). Its class is chosen when it is parsed.
    """

    __slots__ = ()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({super().__repr__()})"

    @property
    def failed(self) -> bool:
        """The episode did not finish: it raised, or its worker process died (a :class:`FailedEpisode`)."""
        return is_failed(self)

    @property
    def variant(self) -> str:
        """The variant's name: the compared drone's agent, plus ``[param=value, ...]`` for a sweep cell."""
        return self["variant"]

    @property
    def policy(self) -> str:
        """The name of the compared (focus) drone's agent file: what summaries and tables group by."""
        return self["policy"]

    @property
    def cell(self) -> dict[str, Any]:
        """The sweep values of the variant (``{"level_2.sigma": 150}``; ``{}`` without a sweep)."""
        return self.get("cell") or {}

    @property
    def episode(self) -> int:
        """The episode's index in its variant (0, 1, ...)."""
        return self["episode"]

    @property
    def seed(self) -> int:
        """The seed the episode was flown with: the experiment's ``seed`` + :attr:`episode` (the same for
        every variant)."""
        return self["seed"]

    @property
    def provenance(self) -> str | None:
        """The digest of the code, renderer and libraries that flew the episode
        (:mod:`marl_land.runner.provenance`). *Absent in older lines*: None."""
        return self.get("provenance")


class FailedEpisode(EpisodeRecord):
    """The line of an episode that did not finish (``"failed": true``): it measured nothing."""

    __slots__ = ()

    @property
    def error_type(self) -> str:
        """The exception's type name, or ``"WorkerDied"`` (:data:`marl_land.runner.task.WORKER_DIED`) for a
        worker process (Ray task) that died."""
        return self["error_type"]

    @property
    def error(self) -> str:
        """The exception's message on one line (for a dead worker: the signal or exit code)."""
        return self["error"]

    @property
    def traceback(self) -> str:
        """The traceback file, relative to the run directory (``failures/<variant>__<episode>.txt``)."""
        return self["traceback"]


class MeasuredEpisode(EpisodeRecord):
    """The line of a finished episode: its metrics (:mod:`marl_land.runner.episode` computes them).

    Ground truth: the mission (:attr:`success`, :attr:`all_on_target`, :attr:`contact`,
    :attr:`lower_first`), each drone's outcome (:meth:`landed`, :meth:`on_target`, :meth:`crashed`,
    :meth:`landing_error_m`, :meth:`landed_at_s`), the separations (:attr:`min_separation_m`,
    :attr:`min_separation_xy_m`, :attr:`intrusion_s`, :attr:`pairs`), :attr:`scenario`, :attr:`events` and
    :attr:`sim_time_s`. The focus drone's policy's own: :attr:`level2_state_s`, :attr:`level2_waiting_s`,
    :attr:`level2_sees_level1_s`, :attr:`decision_at_s` and :attr:`sigma_px`. The policy's against the
    ground truth: :attr:`decision_latency_s` and :attr:`detector`. Of the host: :attr:`detector_backend`
    and :attr:`wall_time_s`.
    """

    __slots__ = ()

    # -- the mission (ground truth)

    @property
    def success(self) -> bool:
        """The mission: every drone landed on its own site, none crashed, no drone-drone contact, and no
        drone touched down while one of higher priority still flew (:attr:`lower_first`)."""
        return self["success"]

    @property
    def all_on_target(self) -> bool:
        """Every drone landed on its own site (crashes, contacts and order aside)."""
        return self["all_on_target"]

    @property
    def contact(self) -> bool:
        """Any drone-drone contact during the episode."""
        return self["contact"]

    @property
    def lower_first(self) -> bool:
        """A lower-priority drone touched down while a higher-priority one flew (any pair's
        :attr:`PairOutcome.lower_first`): the hazard the priority scheme exists to avoid."""
        return self["lower_first"]

    # -- each drone (ground truth; ``drone``: ``"level_1"`` or ``"level1"``)

    def landed(self, drone: str) -> bool:
        """The drone was down at the end of the episode (on its site or not)."""
        return self[f"{_drone_key(drone)}_landed"]

    def on_target(self, drone: str) -> bool:
        """The drone landed on its own site."""
        return self[f"{_drone_key(drone)}_on_target"]

    def crashed(self, drone: str) -> bool:
        """The drone crashed or left the arena."""
        return self[f"{_drone_key(drone)}_crashed"]

    def landing_error_m(self, drone: str) -> float | None:
        """Horizontal distance from the drone's centre to its site's centre at the end, m (None: it did not
        land)."""
        return self[f"{_drone_key(drone)}_landing_error_m"]

    def landed_at_s(self, drone: str) -> float | None:
        """The drone's (last) touch-down time, s (None: it was not down at the end)."""
        return self[f"{_drone_key(drone)}_landed_at_s"]

    # -- separations (ground truth)

    @property
    def min_separation_m(self) -> float | None:
        """Smallest 3D distance between two drones' centres while the higher-priority one of the pair was
        airborne, over all pairs, m (None: no such moment)."""
        return self["min_separation_m"]

    @property
    def min_separation_xy_m(self) -> float | None:
        """The same, horizontal distance, m."""
        return self["min_separation_xy_m"]

    @property
    def intrusion_s(self) -> float:
        """Time the drones spent inside the safety cylinder of an airborne higher-priority drone, s (summed
        over the drones inside)."""
        return self["intrusion_s"]

    @property
    def pairs(self) -> dict[str, PairOutcome] | None:
        """Per pair ``"<higher>|<lower>"`` (the drones' names, by priority) its :class:`PairOutcome`.
        *Absent in older lines* (two drones only, before N-drone worlds): None."""
        pairs = self.get("pairs")
        if pairs is None:
            return None
        return {name: PairOutcome(**pair) for name, pair in pairs.items()}

    # -- the focus drone's policy (its own reports, timed by the simulated clock)

    @property
    def level2_state_s(self) -> dict[str, float]:
        """Time the focus drone's policy spent in each of its states (``takeoff``, ``normal``, ``looking``,
        ``waiting``, ``moving``, ``landing``, ...), s."""
        return self["level2_state_s"]

    @property
    def level2_waiting_s(self) -> float:
        """Time the focus drone's policy spent in state ``waiting``, s."""
        return self["level2_waiting_s"]

    @property
    def level2_sees_level1_s(self) -> float | None:
        """When the focus drone's policy first switched to ``waiting`` (it detected Level I), s (None:
        never). Read as optional: None where absent."""
        return self.get("level2_sees_level1_s")

    @property
    def decision_at_s(self) -> float | None:
        """When the focus drone's policy decided Level I had landed (its first switch to ``moving``), s
        (None: it never decided). Read as optional: None where absent."""
        return self.get("decision_at_s")

    @property
    def decision_latency_s(self) -> float | None:
        """:attr:`decision_at_s` minus Level I's true touch-down, s: the policy's decision against the ground
        truth (negative: a premature, unsafe decision; None: no decision or Level I never down)."""
        return self["decision_latency_s"]

    @property
    def sigma_px(self) -> float | None:
        """The focus drone's landing threshold (the paper's sigma) at its image size, px (None: its policy
        has none). Read as optional: None where absent."""
        return self.get("sigma_px")

    @property
    def detector(self) -> DetectorCounts:
        """The focus drone's detector scored against the ground truth (:class:`DetectorCounts`)."""
        return DetectorCounts(**self["detector"])

    @property
    def detector_backend(self) -> str | None:
        """The runtime of the focus drone's YOLO forward, ``"torch"`` or ``"onnx"`` (None: no YOLO detector
        ran: the oracle, or no avoidance). *Absent in older lines*: None."""
        return self.get("detector_backend")

    # -- the episode

    @property
    def scenario(self) -> dict[str, Any]:
        """The scenario as drawn for this episode (start jitter, wind, latencies, noise, the drawn
        ``faults``, ...: :mod:`marl_land.envs.scenario`, :mod:`marl_land.envs.faults`); ground truth."""
        return self["scenario"]

    @property
    def events(self) -> list[dict[str, Any]]:
        """The world's events in time order, each a mapping with ``"time"`` (s) and ``"type"`` (``takeoff``,
        ``landed``, ``contact`` or ``crash``) and more (:mod:`marl_land.sim.world`, without positions);
        ground truth."""
        return self["events"]

    @property
    def sim_time_s(self) -> float:
        """The episode's length on the simulated clock, s (it ends when every drone is down or at the
        experiment's ``max_time``)."""
        return self["sim_time_s"]

    @property
    def wall_time_s(self) -> float:
        """Host time the episode took to fly, s (depends on the machine; not a result)."""
        return self["wall_time_s"]


Episode: TypeAlias = MeasuredEpisode | FailedEpisode
"""What :func:`parse_episode` returns: a finished episode or a failed one."""


def parse_episode(line: str | bytes | Mapping[str, Any]) -> Episode:
    """The record of one line of ``episodes.jsonl``: a JSON text, or its object (a dict, copied; a record
    is returned as it is). A :class:`FailedEpisode` where the line says ``"failed": true``, else a
    :class:`MeasuredEpisode`.

    Raises:
        ValueError: the text is not JSON, the line is not a JSON object, or an identity field present
            (``variant``, ``policy``: text; ``episode``, ``seed``: integers) has another type.
    """
    if isinstance(line, MeasuredEpisode | FailedEpisode):
        return line
    data: Any = json.loads(line) if isinstance(line, str | bytes) else line
    if not isinstance(data, Mapping):
        raise ValueError(f"an episode record is a JSON object, got {type(data).__name__}")
    for key, kind in (("variant", str), ("policy", str), ("episode", int), ("seed", int)):
        value = data.get(key)
        if value is not None and (not isinstance(value, kind) or isinstance(value, bool)):
            raise ValueError(f"episode record: {key!r} must be {kind.__name__}, got {value!r}")
    return FailedEpisode(data) if is_failed(data) else MeasuredEpisode(data)


def parse_episodes(lines: Iterable[str | bytes | Mapping[str, Any]]) -> list[Episode]:
    """:func:`parse_episode` of each line, in order."""
    return [parse_episode(line) for line in lines]
