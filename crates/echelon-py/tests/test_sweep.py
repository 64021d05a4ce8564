"""Sweeps from Python equal the CLI's files, and stay the same run for run when mapped through
an executor: a process pool, and a real Dask cluster of two worker processes."""

from __future__ import annotations

import json
import multiprocessing
import subprocess
from concurrent.futures import ProcessPoolExecutor

import pandas as pd
import pytest

import echelon
from conftest import interrupted
from test_echelon import cli


def test_a_sweep_is_the_clis_runs_csv_and_summary(tmp_path):
    frame = echelon.sweep("field-6uav-3down", 120, vary="faults", algorithm="both")
    subprocess.run(
        [cli(), "-q", "sweep", "field-6uav-3down", "--runs", "120", "--vary", "faults",
         "--algorithm", "both", "--out", str(tmp_path)],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    written = pd.read_csv(tmp_path / "runs.csv", keep_default_na=False,
                          na_values={"min_separation": [""], "recovery_max": [""]})
    pd.testing.assert_frame_equal(frame.drop(columns="recovery"), written)
    assert len(frame) == 240 and set(frame.algorithm) == {"lt", "vlt"}
    summary = json.loads((tmp_path / "summary.json").read_text())
    mine = echelon.summarize(frame)
    for key in ("scenario", "runs", "completed", "interrupted", "vary", "lt", "vlt"):
        assert mine[key] == summary[key], key


def test_a_sweep_mapped_through_an_executor_is_the_same_row_for_row():
    here = echelon.sweep("field-6uav-3down", 50, vary=["faults", "obstacles"])
    # Spawned, not forked: a fork of a process whose rayon threads are running has no threads.
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=spawn) as pool:
        there = echelon.sweep("field-6uav-3down", 50, vary=["faults", "obstacles"], executor=pool, chunk=7)
    pd.testing.assert_frame_equal(here, there)
    assert echelon.summarize(here) == echelon.summarize(there)


def test_a_sweep_on_a_dask_cluster_of_two_worker_processes_is_the_local_one():
    import distributed
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            there = echelon.sweep("field-6uav-2down", 60, vary="faults",
                                  executor=client.get_executor(), chunk=10)
    here = echelon.sweep("field-6uav-2down", 60, vary="faults")
    pd.testing.assert_frame_equal(here, there)


def test_a_scenario_pickles_with_its_seed():
    import pickle

    s = echelon.Scenario.load("field-6uav-3down").with_seed(41)
    t = pickle.loads(pickle.dumps(s))
    assert t == s and t.seed == 41


def test_a_scenario_pickles_with_the_algorithm_a_mission_gave_it():
    import pickle

    s = echelon.Mission("paper-5uav", algorithm="flocking", seed=9).scenario
    for t in (pickle.loads(pickle.dumps(s)), echelon.Scenario.from_toml(s.to_toml())):
        assert t == s and (t.algorithm, t.seed) == ("flocking", 9)


def test_a_sweep_takes_the_algorithms_the_cli_takes():
    frame = echelon.sweep("paper-5uav", 3, algorithm="flocking,vlt")
    assert list(frame.algorithm) == ["flocking", "vlt"] * 3


def test_bad_sweep_choices_are_refused():
    with pytest.raises(ValueError, match="vary"):
        echelon.sweep("paper-5uav", 2, vary="wind")
    with pytest.raises(ValueError, match="algorithm"):
        echelon.sweep("paper-5uav", 2, algorithm="boids")
    with pytest.raises(ValueError, match="twice"):
        echelon.sweep("paper-5uav", 2, algorithm="vlt,vlt")
    # An empty sweep without a word, before: every chunk of none.
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as pool, pytest.raises(ValueError, match="chunk"):
        echelon.sweep("paper-5uav", 20, executor=pool, chunk=0)
    with pytest.raises(ValueError, match="runs"):
        echelon.sweep("paper-5uav", -3)
    with pytest.raises(ValueError, match="attrs"):
        echelon.summarize(pd.DataFrame())


def test_ctrl_c_stops_a_sweep():
    code, _, err, took = interrupted(
        "import echelon; print('go', flush=True); "
        "echelon.sweep('field-6uav-3down', 1000000, vary='faults')",
        timeout=30,
    )
    assert took < 10
    assert code != 0 and "KeyboardInterrupt" in err, err[-500:]


def test_a_sweep_flies_the_scenarios_own_algorithm_by_default():
    df = echelon.sweep("paper-3uav-lt", runs=2)
    assert list(df["algorithm"]) == ["lt", "lt"]
