"""echelon: UAV swarm formation control by consensus-based virtual leader tracking (CBVLT).

The Rust core flies the missions; this package gives it to Python: scenarios from files,
built-ins, TOML or dicts; missions stepped one iteration at a time with numpy state; members
taken over by your own controller; and finished runs as pandas DataFrames, or saved as the same
files `echelon run` writes.

    >>> import echelon
    >>> run = echelon.Mission(echelon.Scenario.load("field-6uav-3down")).run()
    >>> run.metrics["success"]
    True
"""

from __future__ import annotations

import io
import json
import operator
import os
import warnings
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple

import pandas as pd

from . import _echelon

__all__ = ["ScenarioError", "IdleKeyWarning", "Scenario", "Mission", "Run", "builtins", "sweep", "summarize"]


class ScenarioError(ValueError):
    """A scenario was refused: the file, the key in it and the reason, as the CLI says them."""

    def __init__(self, file: str, key: str, reason: str) -> None:
        super().__init__(f"{file}: {key}: {reason}")
        self.file = file
        self.key = key
        self.reason = reason

    def __reduce__(self):  # picklable, for executors that ship errors back
        return (ScenarioError, (self.file, self.key, self.reason))


class IdleKeyWarning(UserWarning):
    """A valid scenario sets a key that does nothing for its swarm (a `resilient_f` without
    `resilient`, subswarm keys for a swarm flown as one formation): the file, the key and why,
    as the CLI's `warning:` lines say them. The scenario still loads."""

    def __init__(self, file: str, key: str, reason: str) -> None:
        super().__init__(f"{file}: {key}: {reason} (the key does nothing here)")
        self.file = file
        self.key = key
        self.reason = reason

    def __reduce__(self):
        return (IdleKeyWarning, (self.file, self.key, self.reason))


_HERE = os.path.dirname(os.path.abspath(__file__))


def _user_stacklevel() -> int:
    """The `stacklevel` of the first caller outside this package, seen from the function that
    calls this one: a warning then names the user's line, however deep in the package
    (`Mission("name")`, `sweep`) the scenario was loaded."""
    import sys

    frame, level = sys._getframe(2), 2
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_HERE):
        frame, level = frame.f_back, level + 1
    return level


def _said(inner: "_echelon.Scenario") -> "Scenario":
    """The scenario, each idle key in it warned of (IdleKeyWarning) at the user's line."""
    for file, key, reason in inner.idle_keys():
        warnings.warn(IdleKeyWarning(file, key, reason), stacklevel=_user_stacklevel())
    return Scenario(inner)


def builtins() -> List[str]:
    """The names of the built-in scenarios (`Scenario.load(name)` loads one)."""
    return list(_echelon.builtins())


class Scenario:
    """A validated scenario (SPEC 5). Build one with `load`, `from_toml` or `from_dict`."""

    __slots__ = ("_inner",)

    def __init__(self, inner: "_echelon.Scenario") -> None:
        self._inner = inner

    @staticmethod
    def load(path_or_name: "str | os.PathLike[str]") -> "Scenario":
        """A scenario file, or else the name of a built-in (see `echelon.builtins()`). Each key
        it sets that does nothing for its swarm is warned of (`IdleKeyWarning`)."""
        return _said(_echelon.Scenario.load(os.fspath(path_or_name)))

    @staticmethod
    def from_toml(text: str, name: str = "<string>") -> "Scenario":
        """A scenario from TOML text; errors name `name` as the file. Idle keys are warned of
        (`IdleKeyWarning`)."""
        return _said(_echelon.Scenario.from_toml(text, name))

    @staticmethod
    def from_dict(d: Mapping[str, Any], name: str = "<dict>") -> "Scenario":
        """A scenario from a dict of the same tables and keys as a scenario file. Idle keys are
        warned of (`IdleKeyWarning`)."""
        try:
            text = json.dumps(d, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ScenarioError(name, "(file)", f"not a table of scenario keys: {e}") from None
        return _said(_echelon.Scenario.from_json(text, name))

    def to_toml(self) -> str:
        """The scenario as TOML: `Scenario.from_toml(s.to_toml()) == s`. A seed past TOML's
        integers (2^63 - 1; half of a sweep's run seeds are) cannot be written: ValueError,
        where the text had silently kept the file's seed (pickling keeps any seed)."""
        if self.seed > _TOML_MAX:
            raise ValueError(
                f"seed {self.seed} is past TOML's largest integer (2^63 - 1): to_toml() cannot "
                "write it (pickle the Scenario, or give a smaller seed)"
            )
        return self._inner.to_toml()

    def idle_keys(self) -> List[Tuple[str, str, str]]:
        """Each key the file sets that does nothing for this scenario: (file, key, why)."""
        return self._inner.idle_keys()

    def with_seed(self, seed: int) -> "Scenario":
        """The same scenario with another seed."""
        return Scenario(self._inner.with_seed(_seed(seed)))

    name = property(lambda self: self._inner.name, doc="The scenario's name.")
    seed = property(lambda self: self._inner.seed, doc="The seed it flies with.")
    count = property(lambda self: self._inner.count, doc="How many UAVs.")
    algorithm = property(lambda self: self._inner.algorithm, doc='"vlt", "lt" or "flocking".')
    target = property(lambda self: self._inner.target, doc="Where the mission ends (x, y, z).")
    task = property(lambda self: self._inner.task, doc='"goto", "waypoints", "patrol", "scan" or "pursue".')
    waypoints = property(
        lambda self: self._inner.waypoints,
        doc="The task's waypoints (x, y, z), in order; the target alone for goto.",
    )

    def __eq__(self, other: object) -> bool:
        # The seed beside the text: one past TOML's integers is not in it.
        # The algorithm too: with such a seed the text is the file's, whatever flies it.
        return (
            isinstance(other, Scenario)
            and (self.seed, self.algorithm) == (other.seed, other.algorithm)
            and self._inner == other._inner
        )

    def __reduce__(self):
        # Picklable (for executors): its text, the file its errors name, its seed and its
        # algorithm (given apart: a seed past what the text can hold leaves the text the
        # file's, algorithm and all).
        return (_rebuild, (self._inner.to_toml(), self._inner.origin, self.seed, self.algorithm))

    def __repr__(self) -> str:
        return repr(self._inner)


# TOML's integers are 64-bit signed.
_TOML_MAX = 2**63 - 1


def _rebuild(text: str, origin: str, seed: int, algorithm: Optional[str] = None) -> Scenario:
    # Unpickled, not loaded: its idle keys were warned of where it was loaded.
    s = Scenario(_echelon.Scenario.from_toml(text, origin))
    if algorithm is not None and algorithm != s.algorithm:
        s = Scenario(s._inner.with_algorithm(algorithm))
    return s.with_seed(seed)


Command = Tuple[float, float, float]


def _seed(seed: int) -> int:
    """A seed, checked: an integer in [0, 2^64)."""
    seed = operator.index(seed)
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed must be in [0, 2^64), got {seed}")
    return seed


class Mission:
    """A mission in progress (SPEC 4).

    `step()` runs one iteration and returns whether the mission goes on; `run()` flies it to
    the end and returns a `Run`. `step(commands={uav: (dx, dy, dz)})` takes members over for
    that step (your controller); the others fly CBVLT. `view(uav)` is a member's local view as
    arrays, what a controller decides from. The GIL is released while Rust computes.
    """

    def __init__(
        self,
        scenario: "Scenario | str",
        seed: Optional[int] = None,
        algorithm: Optional[str] = None,
    ) -> None:
        if isinstance(scenario, (str, os.PathLike)):
            scenario = Scenario.load(scenario)
        if not isinstance(scenario, Scenario):
            raise TypeError(
                "Mission takes a Scenario, a file path or a built-in name, got "
                f"{type(scenario).__name__}"
            )
        seed = None if seed is None else _seed(seed)
        self._inner = _echelon.Mission(scenario._inner, seed, algorithm)

    def step(self, commands: Optional[Mapping[int, Iterable[float]]] = None) -> bool:
        """One iteration; False once the mission has ended. `commands` maps members taken
        over to their own steps (dx, dy, dz), clamped to max_step + λ."""
        if commands:
            # operator.index: a UAV number is an integer (1.7 is not UAV 1).
            commands = {
                operator.index(k): tuple(float(x) for x in v) for k, v in commands.items()
            }
            return self._inner.step(commands)
        return self._inner.step()

    def run(self) -> "Run":
        """Flies to the end; the mission is finished after it. Ctrl-C stops it between two
        steps (KeyboardInterrupt) and leaves the mission unfinished where it was."""
        return Run(self._inner.run())

    def finish(self) -> "Run":
        """Ends the mission where it is and returns what it produced so far."""
        return Run(self._inner.finish())

    def view(self, uav: int) -> Optional[Dict[str, Any]]:
        """Member `uav`'s local view: position, offset, anchor, neighbours (relative) with their
        desired distances, sensed bodies (relative) and obstacles within ε_r."""
        return self._inner.view(uav)

    positions = property(
        lambda self: self._inner.positions, doc="(N, 3) float64 positions."
    )
    status = property(
        lambda self: list(self._inner.status), doc='Per member: "active", "comm_lost", "crashed".'
    )
    phase = property(lambda self: self._inner.phase, doc='"gathering" or "flight".')
    iteration = property(lambda self: self._inner.iteration, doc="The last iteration run.")
    formation_error = property(
        lambda self: self._inner.formation_error, doc="E of the last row, a fraction of ε_r."
    )
    virtual_leader = property(
        lambda self: self._inner.virtual_leader, doc="(x, y, z), or None for LT."
    )
    goal = property(
        lambda self: self._inner.goal,
        doc="(x, y, z): where the leader flies for now (the task's waypoint in force).",
    )
    goal_moves = property(
        lambda self: self._inner.goal_moves,
        doc="Whether the goal in force moves on its own (a pursued target's escort point).",
    )
    running = property(lambda self: self._inner.running, doc="Whether the mission goes on.")
    scenario = property(lambda self: Scenario(self._inner.scenario), doc="The scenario flown.")

    @property
    def events(self) -> pd.DataFrame:
        """The events so far, with events.csv's columns."""
        rows = self._inner.events
        return pd.DataFrame(rows, columns=["iteration", "kind", "uav", "detail"]).astype(
            {"uav": "Int64"}
        )


class Run:
    """What a finished mission produced: `metrics` (metrics.json as a dict), `trajectory` and
    `events` (DataFrames with the CSV files' columns), and `save(dir)`."""

    def __init__(self, data: "_echelon.RunData") -> None:
        self._data = data
        self._metrics: Optional[Dict[str, Any]] = None
        self._trajectory: Optional[pd.DataFrame] = None

    @property
    def metrics(self) -> Dict[str, Any]:
        """metrics.json, as a dict."""
        if self._metrics is None:
            self._metrics = json.loads(self._data.metrics_json())
        return self._metrics

    @property
    def trajectory(self) -> pd.DataFrame:
        """trajectory.csv (SPEC 6): one row per member and iteration."""
        if self._trajectory is None:
            self._trajectory = pd.read_csv(io.StringIO(self._data.trajectory_csv()))
        return self._trajectory

    @property
    def events(self) -> pd.DataFrame:
        """events.csv."""
        frame = pd.read_csv(io.StringIO(self._data.events_csv()), keep_default_na=False)
        frame["uav"] = pd.to_numeric(frame["uav"]).astype("Int64")
        return frame

    @property
    def success(self) -> bool:
        """Whether it arrived."""
        return self._data.success

    @property
    def reason(self) -> str:
        """Why it ended."""
        return self._data.reason

    def save(self, directory: "str | os.PathLike[str]") -> None:
        """Writes trajectory.csv, events.csv, metrics.json and scenario.toml into `directory`,
        as `echelon run` does (each file atomically)."""
        self._data.save(os.fspath(directory))


from ._sweep import summarize, sweep  # noqa: E402  (needs Scenario above)
