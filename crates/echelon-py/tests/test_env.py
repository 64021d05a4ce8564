"""The learning environments pass their own projects' test suites: PettingZoo's parallel API
and seed tests, Gymnasium's environment checker; and an episode behaves as documented."""

from __future__ import annotations

import numpy as np
import pytest

import importlib.util
import pathlib

from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import echelon
from echelon.env import FormationEnv, FormationParallelEnv

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def test_pettingzoo_parallel_api():
    parallel_api_test(FormationParallelEnv("field-6uav-3down"), num_cycles=300)


def test_pettingzoo_seed_test():
    parallel_seed_test(lambda: FormationParallelEnv("paper-5uav"))


def test_gymnasium_env_checker():
    check_env(FormationEnv("field-6uav-3down", agent=2), skip_render_check=True)


def test_an_episode_terminates_crashed_agents_and_ends_with_the_mission():
    env = FormationParallelEnv("field-6uav-3down")
    obs, _ = env.reset(seed=7)
    assert set(obs) == {f"uav_{i}" for i in range(6)}
    assert all(o.shape == env.observation_space("uav_0").shape for o in obs.values())
    gone = {}
    steps = 0
    while env.agents:
        # No actions: every member flies CBVLT.
        obs, rewards, terms, truncs, infos = env.step({})
        steps += 1
        for a, t in terms.items():
            if t and a not in gone:
                gone[a] = (steps, infos[a]["status"])
    # The scenario crashes UAVs 1, 3, 5 at 180, 220, 260: each is terminated as it falls...
    for uav, at in ((1, 180), (3, 220), (5, 260)):
        assert gone[f"uav_{uav}"] == (at, "crashed")
    # ...and the others when the mission arrives.
    assert env.mission.running is False and env.mission.finish().success
    assert {gone[f"uav_{i}"][1] for i in (0, 2, 4)} == {"active"}


def test_progress_is_measured_toward_the_waypoint_in_force():
    env = FormationParallelEnv("waypoint-tour")
    env.reset(seed=3)
    waypoints = [tuple(w) for w in env.scenario.waypoints]
    assert tuple(env.target_of()) == tuple(env.mission.goal) == waypoints[0]
    goals = [waypoints[0]]
    while env.agents:
        env.step({})
        goal = tuple(env.target_of())
        if goal != goals[-1]:
            goals.append(goal)
    # Each waypoint in turn, the last one the target: not the target from the start.
    assert goals == waypoints and waypoints[-1] == tuple(env.scenario.target)
    assert env.mission.finish().success


def test_keeping_on_a_moving_target_is_no_loss_of_progress():
    # Found by review: the approach was measured to where the target had been, so the virtual
    # leader on the escort point read -speed/λ (-0.5) every step.
    env = FormationParallelEnv("pursue-target")
    env.reset(seed=7)
    on = 0
    while env.agents:
        was_on = env.mission.virtual_leader == env.mission.goal
        _, rewards, _, _, _ = env.step({})
        if was_on and env.mission.virtual_leader == env.mission.goal and env.mission.goal_moves:
            for a, r in rewards.items():
                progress = r + env.mission._inner.phi(int(a[4:])) / env._views.eps
                assert abs(progress) < 1e-9, (a, progress)
            on += 1
    assert on > 100, on


def test_lt_progress_is_the_centroids_over_the_same_members_when_one_crashes():
    # Found by testing many scenarios: the centroid of the active members jumped when UAV 1
    # crashed, and every agent's progress read about 3 (1 is a full step toward the goal).
    env = FormationParallelEnv(echelon.Scenario.load("field-6uav-3down"))
    env.scenario = echelon.Mission(env.scenario, algorithm="lt").scenario
    env.reset(seed=7)
    most = 0.0
    while env.agents:
        _, rewards, _, _, _ = env.step({})
        for a, r in rewards.items():
            phi = env.mission._inner.phi(int(a[4:])) / env._views.eps
            most = max(most, r + phi)
    assert env.mission.finish().metrics["faults"], "UAVs crashed on the way"
    assert most <= 1.0 + 1e-9, most


def test_a_learner_stepped_after_its_episode_is_told_so():
    env = FormationEnv("field-6uav-3down", agent=1)
    env.reset(seed=7)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(3, dtype=np.float32))
        done = term or trunc
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, dtype=np.float32))
    env.close()
    assert env.mission is None


def test_an_env_let_go_is_collected():
    # Its spaces were an lru_cache on the class's methods, which kept every env alive.
    import gc
    import weakref

    env = FormationParallelEnv("paper-5uav")
    env.observation_space("uav_0"), env.action_space("uav_0")
    gone = weakref.ref(env)
    del env
    gc.collect()
    assert gone() is None


def test_the_observation_is_the_local_view_padded_and_masked():
    env = FormationParallelEnv("field-6uav-3down", max_neighbours=3)
    obs, _ = env.reset()
    for _ in range(60):
        obs, *_ = env.step({})
    o = obs["uav_0"]
    v = env.mission.view(0)
    np.testing.assert_allclose(o[0:3], v["position"] - v["anchor"], rtol=1e-6, atol=1e-6)
    # Three of five neighbours fit, nearest first, each with its desired distance and mask 1.
    block = o[5 : 5 + 15].reshape(3, 5)
    assert (block[:, 4] == 1.0).all()
    norms = np.linalg.norm(block[:, :3], axis=1)
    assert (np.diff(norms) >= -1e-6).all()
    for d in block[:, 3]:
        assert np.isclose(v["desired"], d, atol=1e-5).any(), d


def test_a_learner_that_hovers_is_penalised_against_one_that_flies_cbvlt():
    def episode_return(act):
        env = FormationEnv("field-6uav-3down", agent=0)
        env.reset(seed=1)
        total = 0.0
        for _ in range(150):
            _, r, term, trunc, _ = env.step(act(env))
            total += r
            if term or trunc:
                break
        return total

    hover = episode_return(lambda env: np.zeros(3, dtype=np.float32))
    # A go-to-slot policy: the member's own slot from its view, at most the action bound.
    def to_slot(env):
        v = env.mission.view(0)
        goal = v["anchor"] + np.append(v["offset"], 0.0) - v["position"]
        goal[2] = 5.0 - v["position"][2]
        return np.clip(goal, env.action_space.low, env.action_space.high).astype(np.float32)

    assert episode_return(to_slot) > hover


@pytest.mark.parametrize("scenario", ["field-6uav-3down", "field-6uav-2down", "paper-5uav"])
def test_the_example_go_to_slot_policy_flies_every_uav_to_the_target(scenario):
    spec = importlib.util.spec_from_file_location("slots", EXAMPLES / "slots.py")
    slots = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(slots)
    run, errors = slots.fly(scenario)
    assert run.success, run.reason
    assert run.metrics["collisions"] == 0
    assert len(errors) == run.metrics["phases"]["gathering"]["iterations"] + run.metrics[
        "phases"
    ]["flight"]["iterations"]


def test_unseeded_episodes_differ_and_follow_from_the_first_seed():
    # field-6uav-3down spawns at random in a box: each seed another start. Every unseeded
    # reset used to return to the scenario's seed, so every episode was the same.
    def starts(env, first_seed):
        obs = [env.reset(seed=first_seed)[0]["uav_0"]]
        obs += [env.reset()[0]["uav_0"] for _ in range(3)]
        return obs

    a = starts(FormationParallelEnv("field-6uav-3down"), 11)
    for x, y in zip(a, a[1:]):
        assert not np.array_equal(x, y)
    b = starts(FormationParallelEnv("field-6uav-3down"), 11)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    # The first unseeded episode is the scenario's own seed.
    env = FormationParallelEnv("field-6uav-3down")
    first = env.reset()[0]["uav_0"]
    own = FormationParallelEnv("field-6uav-3down").reset(seed=env.scenario.seed)[0]["uav_0"]
    np.testing.assert_array_equal(first, own)
    assert env.mission.scenario.seed == env.scenario.seed


def test_a_negative_observation_size_is_refused():
    with pytest.raises(ValueError, match="max_neighbours"):
        FormationParallelEnv("paper-5uav", max_neighbours=-1)
