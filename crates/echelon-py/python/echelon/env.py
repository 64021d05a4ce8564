"""Learning environments over echelon missions: a PettingZoo `ParallelEnv` with one agent per
UAV, and a Gymnasium `Env` with one learner among CBVLT-flown members.

Action: a member's step `(dx, dy, dz)` this iteration, a `Box` bounded by the largest step
CBVLT can command (max_step + λ). Members not acting (in the Gymnasium env: all but the learner)
fly CBVLT.

Observation: a fixed-size float32 vector of the member's local view (see `Mission.view`), each
part padded with zeros and masked:
    position - anchor (3), slot offset (2),
    `max_neighbours` x (relative position (3), desired distance (1), mask (1)),
    `max_sensed` x (relative position (3), mask (1)),
    `max_obstacles` x (vector to the nearest surface point (3), mask (1)).
Nearest first; a member with no view (dropped from the formation) sees zeros.

Reward, per member and step (documented weights, all adjustable):
    - formation error: -phi_i / epsilon_r (Eq. 22, the member's own);
    + progress: the virtual leader's (LT: the swarm centroid's) approach this step to the goal
      it flew for (the task's waypoint in force, the task a timed plan's order gave), over
      lambda (1 for a full step toward it); for a moving target, how much nearer it is than
      before, each distance to where the target was then (0 for tracking it exactly);
    - collision: `collision_penalty` (10) if a body or an obstacle surface is within two body
      radii;
    - separation: `separation_penalty` (1) if the nearest body is closer than half the
      formation spacing.
An agent whose UAV crashes or loses its link is terminated; all are terminated when the mission
ends (arrival or failure), and truncated instead when it ran out of `max_iterations`.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Tuple

import numpy as np

from . import Mission, Scenario

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - the environments need gymnasium
    raise ImportError("echelon.env needs gymnasium (pip install gymnasium pettingzoo)") from e


class _Views:
    """The observation layout and the reward of one scenario."""

    def __init__(
        self,
        scenario: Scenario,
        max_neighbours: int,
        max_sensed: int,
        max_obstacles: int,
        collision_penalty: float,
        separation_penalty: float,
    ) -> None:
        self.scenario = scenario
        self.k, self.s, self.o = max_neighbours, max_sensed, max_obstacles
        self.size = 5 + 5 * self.k + 4 * self.s + 4 * self.o
        self.eps = float(scenario._inner.param("epsilon_r"))
        self.lam = float(scenario._inner.param("lambda"))
        self.body = float(scenario._inner.param("uav_radius"))
        self.limit = float(scenario._inner.param("max_step")) + self.lam
        self.spacing = float(scenario._inner.spacing)
        self.collision_penalty = collision_penalty
        self.separation_penalty = separation_penalty
        self.action_space = spaces.Box(-self.limit, self.limit, shape=(3,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.size,), dtype=np.float32)

    def observe(self, mission: Mission, uav: int) -> np.ndarray:
        out = np.zeros(self.size, dtype=np.float32)
        v = mission.view(uav)
        if v is None:
            return out
        out[0:3] = v["position"] - v["anchor"]
        out[3:5] = v["offset"]
        at = 5

        def block(rows: np.ndarray, extra: Optional[np.ndarray], count: int, width: int) -> None:
            nonlocal at
            order = np.argsort(np.linalg.norm(rows, axis=1), kind="stable")[:count]
            for r, k in enumerate(order):
                base = at + r * width
                out[base : base + 3] = rows[k]
                if extra is not None:
                    out[base + 3] = extra[k]
                out[base + width - 1] = 1.0
            at += count * width

        block(v["neighbours"], v["desired"], self.k, 5)
        block(v["sensed"], None, self.s, 4)
        block(v["obstacle_vectors"], None, self.o, 4)
        return out

    def anchor(self, mission: Mission) -> np.ndarray:
        vl = mission.virtual_leader
        if vl is not None:
            return np.array(vl)
        alive = [i for i, s in enumerate(mission.status) if s == "active"]
        return mission.positions[alive].mean(axis=0) if alive else np.zeros(3)

    def reward(self, mission: Mission, uav: int, progress: float) -> float:
        r = -mission._inner.phi(uav) / self.eps + progress
        v = mission.view(uav)
        if v is not None:
            near = [np.linalg.norm(v["sensed"], axis=1), np.linalg.norm(v["obstacle_vectors"], axis=1)]
            near = np.concatenate(near)
            if near.size and near.min() < 2 * self.body:
                r -= self.collision_penalty
            bodies = np.linalg.norm(v["sensed"], axis=1)
            if bodies.size and bodies.min() < 0.5 * self.spacing:
                r -= self.separation_penalty
        return float(r)


def _ends(mission: Mission) -> Tuple[bool, bool]:
    """(terminated, truncated) of the whole mission after a step."""
    if mission.running:
        return False, False
    run_out = any(
        kind == "mission_failed" and "max_iterations" in detail
        for _, kind, _, detail in mission._inner.events
    )
    return (not run_out), run_out


try:
    from pettingzoo import ParallelEnv
except ImportError:  # pragma: no cover - only the Gymnasium env without pettingzoo
    ParallelEnv = object  # type: ignore[assignment,misc]


class FormationParallelEnv(ParallelEnv):
    """One agent per UAV of `scenario` (a `Scenario` or a name); see the module's docstring
    for the action, the observation and the reward."""

    metadata = {"name": "echelon_formation_v0", "render_modes": []}

    def __init__(
        self,
        scenario: "Scenario | str",
        max_neighbours: int = 8,
        max_sensed: int = 8,
        max_obstacles: int = 4,
        collision_penalty: float = 10.0,
        separation_penalty: float = 1.0,
        render_mode: Optional[str] = None,
    ) -> None:
        if isinstance(scenario, (str, os.PathLike)):
            scenario = Scenario.load(scenario)
        # A negative size made a corrupt observation layout.
        for name, value in [
            ("max_neighbours", max_neighbours),
            ("max_sensed", max_sensed),
            ("max_obstacles", max_obstacles),
        ]:
            if int(value) != value or value < 0:
                raise ValueError(f"{name} must be a whole number, 0 or more, not {value!r}")
        self.scenario = scenario
        self._views = _Views(
            scenario, max_neighbours, max_sensed, max_obstacles, collision_penalty, separation_penalty
        )
        self.possible_agents = [f"uav_{i}" for i in range(scenario.count)]
        self.agents: list = []
        self.render_mode = render_mode
        self.mission: Optional[Mission] = None
        # Where unseeded episodes draw their seeds from (see `reset`).
        self._seeds: Optional[np.random.Generator] = None

    # The same space object every call (built once per scenario): no cache to keep the env.
    def observation_space(self, agent: str) -> spaces.Box:
        return self._views.observation_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._views.action_space

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """A new episode. `seed` flies that seed and starts the sequence later unseeded episodes
        draw theirs from; the first unseeded episode flies the scenario's own seed and starts it
        from that. So every unseeded episode is another one (as Gymnasium's environments have
        it), and a run of episodes is the same from the same first seed."""
        if seed is not None:
            self._seeds = np.random.default_rng(seed)
        elif self._seeds is None:
            seed = self.scenario.seed
            self._seeds = np.random.default_rng(seed)
        else:
            seed = int(self._seeds.integers(0, 2**63))
        self.mission = Mission(self.scenario, seed=seed)
        self.agents = list(self.possible_agents)
        self._last = self._views.anchor(self.mission)
        self._last_positions = np.array(self.mission.positions)
        self._goal = self.target_of()
        obs = {a: self._views.observe(self.mission, int(a[4:])) for a in self.agents}
        return obs, {a: {} for a in self.agents}

    def step(self, actions: Dict[str, Any]):
        m = self.mission
        commands = {int(a[4:]): np.asarray(u, dtype=np.float64) for a, u in actions.items()}
        m.step(commands={k: tuple(v) for k, v in commands.items() if k < self.scenario.count})
        anchor = self._views.anchor(m)
        goal = self._goal
        before = self._last
        if m.virtual_leader is None:
            # LT's centroid, before and after over the same members: one that crashed or lost
            # its link would move the centroid by more than anyone flew.
            alive = [i for i, s in enumerate(m.status) if s == "active"]
            if alive:
                before = self._last_positions[alive].mean(axis=0)
        # A moving target is measured where it is now: keeping on it is no loss.
        now = self.target_of() if m.goal_moves else goal
        approach = np.linalg.norm(goal - before) - np.linalg.norm(now - anchor)
        progress = approach / self._views.lam
        self._last, self._goal = anchor, self.target_of()
        self._last_positions = np.array(m.positions)
        ended, run_out = _ends(m)
        status = m.status
        obs, rewards, terms, truncs, infos = {}, {}, {}, {}, {}
        for a in self.agents:
            i = int(a[4:])
            obs[a] = self._views.observe(m, i)
            rewards[a] = self._views.reward(m, i, float(progress))
            terms[a] = ended or status[i] != "active"
            truncs[a] = run_out
            infos[a] = {"status": status[i]}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def target_of(self) -> np.ndarray:
        """Where the leader flies for now (the mission's goal)."""
        return np.array(self.mission.goal)

    def render(self) -> None:
        return None

    def close(self) -> None:
        self.mission = None


class FormationEnv(gymnasium.Env):
    """One learner, UAV `agent` of `scenario`, among CBVLT-flown members; the same action,
    observation and reward as `FormationParallelEnv`'s agents."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: "Scenario | str", agent: int = 0, **kwargs: Any) -> None:
        self._env = FormationParallelEnv(scenario, **kwargs)
        self.agent = f"uav_{agent}"
        if self.agent not in self._env.possible_agents:
            raise ValueError(f"no UAV {agent} in a swarm of {self._env.scenario.count}")
        self.observation_space = self._env.observation_space(self.agent)
        self.action_space = self._env.action_space(self.agent)

    @property
    def mission(self) -> Optional[Mission]:
        return self._env.mission

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        obs, infos = self._env.reset(seed=seed, options=options)
        return obs[self.agent], infos[self.agent]

    def step(self, action):
        if self.agent not in self._env.agents:
            raise RuntimeError(f"{self.agent}'s episode is over (terminated or truncated): reset()")
        obs, rewards, terms, truncs, infos = self._env.step({self.agent: action})
        a = self.agent
        return obs[a], rewards[a], terms[a], truncs[a], infos[a]

    def close(self) -> None:
        self._env.close()
