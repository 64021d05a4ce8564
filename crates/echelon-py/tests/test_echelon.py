"""The echelon package end to end: scenarios and their errors, a mission stepped from Python,
members taken over by a controller of our own, and a run equal to the CLI's files."""

from __future__ import annotations

import json
import os
import pathlib
import pickle
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

import echelon
from conftest import interrupted

REPO = pathlib.Path(__file__).resolve().parents[3]
THREE_DOWN = REPO / "scenarios" / "field-6uav-3down.toml"


def test_builtins_are_listed_and_load_by_name():
    names = echelon.builtins()
    assert "field-6uav-3down" in names and "swarm-10k" in names
    s = echelon.Scenario.load("field-6uav-3down")
    assert (s.name, s.count, s.algorithm, s.seed) == ("field-6uav-3down", 6, "vlt", 7)
    assert echelon.Scenario.load(THREE_DOWN) == s


def test_a_scenario_round_trips_through_toml_and_a_dict():
    s = echelon.Scenario.load(THREE_DOWN)
    assert echelon.Scenario.from_toml(s.to_toml()) == s
    d = {
        "name": "square",
        "seed": 3,
        "swarm": {"count": 4, "spawn": {"kind": "random_box", "min": [0, 0, 0], "max": [4, 4, 2]}},
        "target": {"position": [20.0, 0.0, 5.0]},
        "params": {"lambda": 0.2},
    }
    t = echelon.Scenario.from_dict(d)
    assert (t.name, t.count, t.seed) == ("square", 4, 3)
    assert echelon.Scenario.from_toml(t.to_toml()) == t
    assert echelon.Mission(t).run().success


def test_a_patrol_from_a_dict_laps_and_reports_its_passes():
    d = {
        "name": "loop",
        "swarm": {"count": 4, "spawn": {"kind": "random_box", "min": [0, 0, 0], "max": [4, 4, 2]}},
        "mission": {
            "task": "patrol",
            "waypoints": [[10.0, 2.0, 5.0], [10.0, 10.0, 5.0], [2.0, 10.0, 5.0]],
            "hold": 5,
            "until": 900,
        },
    }
    s = echelon.Scenario.from_dict(d)
    assert s.task == "patrol" and s.waypoints[1] == (10.0, 10.0, 5.0)
    assert s.target == s.waypoints[-1]
    run = echelon.Mission(s).run()
    assert run.success
    task = run.metrics["task"]
    assert task["kind"] == "patrol" and task["laps"] >= 1
    assert [p["waypoint"] for p in task["passes"][:4]] == [0, 1, 2, 0]
    d["mission"]["until"] = 0
    with pytest.raises(echelon.ScenarioError) as caught:
        echelon.Scenario.from_dict(d, name="loop.json")
    assert caught.value.key == "mission.until"


@pytest.mark.parametrize(
    "change, key, words",
    [
        (lambda d: d["params"].update(lambda_=1), "params", "lambda_"),
        (lambda d: d["params"].update({"lambda": -0.1}), "params.lambda", "positive"),
        (lambda d: d["swarm"].update(count=0), "swarm.count", "at least 1"),
        (lambda d: d["target"].update(position=[1.0, 1.0]), "target.position", ""),
    ],
)
def test_bad_input_names_the_file_the_key_and_the_reason(change, key, words):
    d = {
        "name": "bad",
        "swarm": {"count": 3, "spawn": {"kind": "random_box", "min": [0, 0, 0], "max": [4, 4, 2]}},
        "target": {"position": [20.0, 0.0, 5.0]},
        "params": {},
    }
    change(d)
    with pytest.raises(echelon.ScenarioError) as caught:
        echelon.Scenario.from_dict(d, name="bad.json")
    e = caught.value
    assert isinstance(e, ValueError)
    assert e.file == "bad.json"
    assert e.key.startswith(key), (e.key, e.reason)
    assert words in e.reason or words in e.key
    assert str(e) == f"{e.file}: {e.key}: {e.reason}"


def test_a_missing_file_and_a_broken_one_are_refused_with_their_names(tmp_path):
    with pytest.raises(echelon.ScenarioError) as caught:
        echelon.Scenario.load("no-such-scenario")
    assert caught.value.file == "no-such-scenario"
    broken = tmp_path / "broken.toml"
    broken.write_text(THREE_DOWN.read_text().replace("count = 6", "count = -6"))
    with pytest.raises(echelon.ScenarioError) as caught:
        echelon.Scenario.load(broken)
    assert caught.value.file == str(broken) and caught.value.key == "swarm.count"


def test_an_idle_key_is_warned_of_and_the_scenario_still_loads(tmp_path):
    text = (REPO / "scenarios" / "paper-5uav.toml").read_text() + "\n[params]\nresilient_f = 2\n"
    idle = tmp_path / "idle.toml"
    idle.write_text(text)
    with pytest.warns(echelon.IdleKeyWarning) as caught:
        s = echelon.Scenario.load(idle)
    assert s.count == 5
    (w,) = [w.message for w in caught]
    assert (w.file, w.key) == (str(idle), "params.resilient_f")
    assert "resilient = true" in w.reason and str(w).startswith(f"{idle}: params.resilient_f: ")
    assert s.idle_keys() == [(w.file, w.key, w.reason)]
    with pytest.warns(echelon.IdleKeyWarning):
        echelon.Scenario.from_toml(text, "idle.toml")
    # However deep in the package the file is loaded, the warning names the caller's line.
    for load in (echelon.Scenario.load, echelon.Mission, lambda f: echelon.sweep(f, runs=0)):
        with pytest.warns(echelon.IdleKeyWarning) as caught:
            load(str(idle))
        assert [w.filename for w in caught] == [__file__], load
    # Pickled and back, or with another seed: the same scenario, not warned of again.
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert pickle.loads(pickle.dumps(s)) == s
        s.with_seed(3)
        assert echelon.Scenario.load("paper-5uav").idle_keys() == []


def test_a_mission_steps_with_numpy_state():
    m = echelon.Mission("field-6uav-3down", seed=3)
    x = m.positions
    assert isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape == (6, 3)
    assert m.iteration == 0 and m.phase == "gathering" and m.running
    assert m.step() is True
    assert m.iteration == 1
    assert m.status == ["active"] * 6
    assert len(m.virtual_leader) == 3
    assert 0.0 <= m.formation_error
    assert list(m.events.columns) == ["iteration", "kind", "uav", "detail"]
    while m.step():
        pass
    assert not m.running and m.phase == "flight"
    run = m.finish()
    assert run.success and run.metrics["success"]
    with pytest.raises(RuntimeError):
        m.step()


def test_lt_and_another_seed_are_taken():
    m = echelon.Mission("field-6uav-3down", seed=11, algorithm="lt")
    assert m.virtual_leader is None and m.scenario.seed == 11 and m.scenario.algorithm == "lt"
    with pytest.raises(ValueError):
        echelon.Mission("field-6uav-3down", algorithm="abc")


def test_the_flocking_baseline_flies_from_python_where_lt_loses_its_leader():
    flock = echelon.Mission("leader-loss", algorithm="flocking")
    assert flock.scenario.algorithm == "flocking" and flock.virtual_leader is not None
    run = flock.run()
    assert run.success
    assert not echelon.Mission("leader-loss", algorithm="lt").run().success
    with pytest.raises(ValueError, match="flocking"):
        echelon.Mission("leader-loss", algorithm="boids")


def test_a_member_taken_over_flies_our_command_and_the_others_fly_cbvlt():
    a = echelon.Mission("field-6uav-3down")
    b = echelon.Mission("field-6uav-3down")
    before = a.positions.copy()
    a.step(commands={2: (0.0, 0.05, 0.0)})
    b.step()
    np.testing.assert_array_equal(a.positions[2], before[2] + [0.0, 0.05, 0.0])
    others = [0, 1, 3, 4, 5]
    np.testing.assert_array_equal(a.positions[others], b.positions[others])
    with pytest.raises(IndexError):
        a.step(commands={6: (0, 0, 0)})


def test_a_view_is_what_the_controller_decides_from():
    m = echelon.Mission("field-6uav-3down")
    for _ in range(80):
        m.step()
    v = m.view(0)
    assert v["position"].shape == (3,) and v["anchor"].shape == (3,)
    k = len(v["desired"])
    assert k == 5 and v["neighbours"].shape == (k, 3)
    # In shape, each neighbour is near its desired distance.
    np.testing.assert_allclose(np.linalg.norm(v["neighbours"], axis=1), v["desired"], atol=0.1)
    np.testing.assert_allclose(v["position"], m.positions[0])
    assert all(o["kind"] in ("sphere", "cylinder", "box") for o in v["obstacles"])
    assert m.view(17) is None


def test_a_scripted_controller_that_holds_two_members_is_compared_on_the_same_seed():
    # Members 0 and 1 hover where they are for 30 steps: the swarm's E rises over CBVLT's.
    held = echelon.Mission("field-6uav-3down")
    free = echelon.Mission("field-6uav-3down")
    for _ in range(60):
        held.step()
        free.step()
    at = held.positions[:2].copy()
    for _ in range(30):
        held.step(commands={0: (0, 0, 0), 1: (0, 0, 0)})
        free.step()
    np.testing.assert_array_equal(held.positions[:2], at)
    assert held.formation_error > free.formation_error + 0.01


def cli():
    for candidate in (
        os.environ.get("ECHELON_BIN"),
        REPO / "target" / "release" / "echelon",
        REPO / "target" / "debug" / "echelon",
    ):
        if candidate and pathlib.Path(candidate).exists():
            return str(candidate)
    if os.environ.get("CI"):
        pytest.fail("no echelon binary: build it (cargo build -p echelon-cli) or set ECHELON_BIN")
    pytest.skip("no echelon binary built")


def test_a_run_saves_the_files_the_cli_writes_for_the_same_seed(tmp_path):
    run = echelon.Mission("field-6uav-3down", seed=4).run()
    run.save(tmp_path / "py")
    subprocess.run(
        [cli(), "-q", "run", "field-6uav-3down", "--seed", "4", "--out", str(tmp_path / "cli")],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    for name in ("trajectory.csv", "events.csv", "scenario.toml"):
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    py, ours = (json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("py", "cli"))
    for timing in ("wall_time_s", "planning_time_s"):
        py.pop(timing), ours.pop(timing)
    assert py == ours
    # And in memory: the DataFrames are the files.
    t = pd.read_csv(tmp_path / "cli" / "trajectory.csv")
    pd.testing.assert_frame_equal(run.trajectory, t)
    assert list(run.events.columns) == ["iteration", "kind", "uav", "detail"]
    assert run.metrics["seed"] == 4


def test_a_seed_past_tomls_integers_is_not_lost():
    # Half of a sweep's run seeds are past 2^63 - 1: to_toml() wrote the file's seed instead,
    # and scenarios of different seeds compared equal.
    s = echelon.Scenario.load("paper-6uav-3down")
    big = s.with_seed(2**63 + 5)
    assert big != s and big != s.with_seed(2**63 + 6) and big == s.with_seed(2**63 + 5)
    with pytest.raises(ValueError, match="2\\^63"):
        big.to_toml()
    again = pickle.loads(pickle.dumps(big))
    assert again.seed == 2**63 + 5 and again == big


def test_a_path_is_taken_wherever_a_scenario_is():
    # Scenario.load took a pathlib.Path; Mission and sweep raised AttributeError.
    m = echelon.Mission(THREE_DOWN, seed=1)
    assert m.step()
    df = echelon.sweep(THREE_DOWN, runs=2)
    assert len(df) == 2


def test_ctrl_c_stops_a_run_between_two_steps_and_leaves_the_mission_unfinished():
    # Found by review: run() held the interrupt until the whole mission had flown.
    code, out, err, took = interrupted(
        "import echelon; m = echelon.Mission('swarm-10k'); print('go', flush=True)\n"
        "try:\n    m.run()\nexcept KeyboardInterrupt:\n"
        "    print('stopped', m.iteration, m.running, flush=True)"
    )
    assert took < 5, "stopped within a slice of steps"
    assert code == 0, err[-500:]
    word, iteration, running = out.split()
    assert word == "stopped" and int(iteration) > 0 and running == "True", out


def test_a_step_too_long_to_square_is_clamped_not_dropped():
    m = echelon.Mission("field-6uav-3down")
    before = np.array(m.positions[0])
    m.step({0: (1e200, 0.0, 0.0)})
    moved = np.array(m.positions[0]) - before
    most = 0.3 + 0.1  # the defaults' max_step + λ
    assert abs(np.linalg.norm(moved) - most) < 1e-9 and moved[0] > 0, moved


def test_bad_seeds_scenarios_and_uav_numbers_say_what_is_wrong():
    s = echelon.Scenario.load("field-6uav-3down")
    with pytest.raises(ValueError, match="seed must be in"):
        echelon.Mission(s, seed=-1)
    with pytest.raises(ValueError, match="seed must be in"):
        s.with_seed(2**64)
    with pytest.raises(TypeError, match="Mission takes a Scenario.*dict"):
        echelon.Mission({"name": "x"})
    with pytest.raises(TypeError):
        echelon.Mission(s).step({1.7: (0.0, 0.0, 0.0)})


def test_save_clears_what_an_earlier_run_left_in_the_directory(tmp_path):
    # Found by review: a large swarm's formation.csv stayed beside a small run's files, and
    # `echelon plot` refused the directory (its rows did not match the trajectory's).
    stale = ["formation.csv", "altitude.png", "altitude.svg", "replay.html", "vehicle.csv"]
    for name in stale:
        (tmp_path / name).write_text("an earlier run's\n")
    (tmp_path / "notes.txt").write_text("mine\n")
    echelon.Mission("paper-5uav").run().save(tmp_path)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["events.csv", "metrics.json", "notes.txt", "scenario.toml", "trajectory.csv"]


def test_an_algorithm_given_is_refused_where_the_file_would_be():
    # Found by review: subswarms flew under LT, and the scenario could not round-trip.
    text = (
        'name = "sub"\nseed = 1\n[swarm]\ncount = 70\n'
        'spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [30.0, 30.0, 3.0] }\n'
        '[formation]\nshape = "auto"\nsubswarm = 16\n[target]\nposition = [60.0, 60.0, 5.0]\n'
    )
    s = echelon.Scenario.from_toml(text)
    with pytest.raises(echelon.ScenarioError, match="only for algorithm") as e:
        echelon.Mission(s, algorithm="lt")
    assert e.value.key == "formation.subswarm"
    with pytest.raises(echelon.ScenarioError, match="only for algorithm"):
        echelon.sweep(s, 2, algorithm="lt")
    assert echelon.Mission(s, algorithm="vlt").scenario == s


def test_a_seed_past_toml_and_another_algorithm_pickle_and_compare_whole():
    # Found by review: such a scenario pickled back as the file's algorithm, and compared
    # equal to the same seed under another one.
    s = echelon.Scenario.load("field-6uav-3down")
    lt = echelon.Mission(s, seed=2**63 + 5, algorithm="lt").scenario
    vlt = echelon.Mission(s, seed=2**63 + 5, algorithm="vlt").scenario
    back = pickle.loads(pickle.dumps(lt))
    assert (back.algorithm, back.seed) == ("lt", 2**63 + 5) and back == lt
    assert lt != vlt
