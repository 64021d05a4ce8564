"""`echelon.sweep` and `echelon.summarize`: a sweep's runs as a DataFrame with `runs.csv`'s
columns, flown here on rayon or mapped in chunks through any `concurrent.futures.Executor`
(a Dask cluster's `Client.get_executor()`, a process pool), and the `summary.json` figures of
such a DataFrame. Each run is determined by (scenario, run index) alone, so wherever the runs
fly the rows are the same."""

from __future__ import annotations

import io
import json
import operator
import os
from concurrent.futures import Executor
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import pandas as pd

from . import _echelon

Rows = List[Tuple[str, List[int]]]


def _algorithms(algorithm: str) -> List[str]:
    """As `echelon sweep --algorithm` reads it: a name, a comma-separated list, or "both"."""
    if algorithm == "both":
        return ["lt", "vlt"]
    names = [a.strip() for a in algorithm.split(",")]
    for a in names:
        if a not in ("vlt", "lt", "flocking"):
            raise ValueError(
                f'algorithm must be "vlt", "lt", "flocking", a comma-separated list of them '
                f'or "both", not {algorithm!r}'
            )
    if len(set(names)) != len(names):
        raise ValueError(f"algorithm: {algorithm!r} names one twice")
    return names


def _vary(vary: "str | Iterable[str]") -> Tuple[bool, bool]:
    what = [vary] if isinstance(vary, str) else list(vary)
    what = [w for part in what for w in part.split(",") if w]
    unknown = set(what) - {"faults", "obstacles", "spawn"}
    if unknown:
        raise ValueError(f"vary: unknown {sorted(unknown)}, expected faults, obstacles or spawn")
    return "faults" in what, "obstacles" in what


def _chunk(scenario, indices: Sequence[int], algorithms: Sequence[str], faults: bool, obstacles: bool) -> Rows:
    """Runs `indices` of the sweep (a task an executor's worker runs)."""
    return _echelon.sweep_rows(scenario._inner, list(indices), list(algorithms), faults, obstacles)


def sweep(
    scenario,
    runs: int,
    vary: "str | Iterable[str]" = (),
    algorithm: Optional[str] = None,
    executor: Optional[Executor] = None,
    chunk: int = 64,
) -> pd.DataFrame:
    """Flies `runs` variants of `scenario` (a `Scenario` or a name), each determined by the
    scenario and its run index: what `echelon sweep` flies. Returns a DataFrame with runs.csv's
    columns (and `recovery`, each run's recovery iterations, which the summary needs); its
    `attrs` hold the plan for `summarize`.

    `vary`: "faults", "obstacles" (or both). `algorithm`: "vlt", "lt", "flocking", a
    comma-separated list of them, or "both" (lt, vlt), as `echelon sweep --algorithm` takes it;
    by default the scenario's own.
    `executor`: map chunks of `chunk` run indices through it instead of running here (for
    example `distributed.Client(...).get_executor()`); the DataFrame is the same either way.
    A process pool must spawn its workers (`mp_context=multiprocessing.get_context("spawn")`):
    a forked copy of a process that has flown runs has no rayon threads to fly more.
    Here, the runs fly on rayon with the GIL released, and Ctrl-C stops the sweep.
    """
    from . import Scenario

    if isinstance(scenario, (str, os.PathLike)):
        scenario = Scenario.load(scenario)
    runs, chunk = operator.index(runs), operator.index(chunk)
    if runs < 0:
        raise ValueError(f"runs must be 0 or more, not {runs}")
    if chunk < 1:
        raise ValueError(f"chunk must be 1 or more, not {chunk}")
    algorithms = _algorithms(scenario.algorithm if algorithm is None else algorithm)
    faults, obstacles = _vary(vary)
    if executor is None:
        rows = _chunk(scenario, range(runs), algorithms, faults, obstacles)
    else:
        starts = range(0, runs, chunk)
        parts = [range(s, min(s + chunk, runs)) for s in starts]
        results = executor.map(
            _chunk,
            [scenario] * len(parts),
            [list(p) for p in parts],
            [algorithms] * len(parts),
            [faults] * len(parts),
            [obstacles] * len(parts),
        )
        rows = [row for part in results for row in part]
    text = _echelon.runs_header() + "\n" + "".join(line + "\n" for line, _ in rows)
    frame = pd.read_csv(io.StringIO(text), keep_default_na=False, na_values={
        "min_separation": [""], "max_flight_pct": [""], "recovery_max": [""],
    })
    frame["recovery"] = [list(r) for _, r in rows]
    frame.attrs.update(
        scenario=scenario.name,
        runs=runs,
        algorithms=algorithms,
        vary={"faults": faults, "obstacles": obstacles},
    )
    return frame


def summarize(frame: pd.DataFrame) -> Dict[str, Any]:
    """The `summary.json` figures of a sweep's DataFrame (from `sweep`): success rates with
    their 95 % Wilson intervals, collisions, flight and recovery quantiles, per algorithm."""
    a = frame.attrs
    missing = {"scenario", "runs", "algorithms", "vary"} - set(a)
    if missing:
        raise ValueError(f"not a sweep's DataFrame (no {sorted(missing)} in its attrs)")
    rows = [
        (str(r.algorithm), bool(r.success), int(r.collisions), int(r.flight_iterations),
         None if pd.isna(r.max_flight_pct) else float(r.max_flight_pct),
         [int(x) for x in r.recovery])
        for r in frame.itertuples(index=False)
    ]
    text = _echelon.summary_json(
        a["scenario"], int(a["runs"]), list(a["algorithms"]),
        bool(a["vary"]["faults"]), bool(a["vary"]["obstacles"]), rows,
    )
    return json.loads(text)
