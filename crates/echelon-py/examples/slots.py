"""Drive the PettingZoo environment with a scripted policy, and plot the formation error.

Every agent flies to its own slot: the anchor plus its slot's offset at the common altitude,
as far as the action allows, plus the virtual leader's last step (what a follower can see of
it between two views). Nothing of CBVLT's own controller is used, and the swarm still arrives.

    pip install "./crates/echelon-py[env]" matplotlib
    python crates/echelon-py/examples/slots.py [SCENARIO] [OUT.png]
"""

from __future__ import annotations

import sys

import numpy as np

from echelon.env import FormationParallelEnv


def fly(scenario: str = "field-6uav-3down", seed: int = 7):
    """Flies the scripted policy to the end; returns the mission's run and E per step."""
    env = FormationParallelEnv(scenario)
    env.reset(seed=seed)
    altitude = 5.0
    errors = []
    last_anchor = None
    while env.agents:
        m = env.mission
        anchor = np.array(m.virtual_leader) if m.virtual_leader is not None else None
        lead = anchor - last_anchor if anchor is not None and last_anchor is not None else 0.0
        last_anchor = anchor
        actions = {}
        for agent in env.agents:
            v = m.view(int(agent[4:]))
            if v is None:
                continue
            slot = v["anchor"] + np.append(v["offset"], 0.0)
            slot[2] = altitude
            step = (slot - v["position"]) * 0.5 + lead
            space = env.action_space(agent)
            actions[agent] = np.clip(step, space.low, space.high)
        before = m.iteration
        env.step(actions)
        if m.iteration > before:  # the last call finds the mission ended and steps no more
            errors.append(m.formation_error)
    return env.mission.finish(), np.array(errors)


def main() -> None:
    scenario = sys.argv[1] if len(sys.argv) > 1 else "field-6uav-3down"
    out = sys.argv[2] if len(sys.argv) > 2 else "slots.png"
    run, errors = fly(scenario)
    print(f"{scenario}: {'arrived' if run.success else 'failed'} ({run.reason}) after {len(errors)} steps")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(100 * errors)
    ax.axhline(2.0, color="grey", linestyle="--", linewidth=0.8)
    ax.set_xlabel("iteration")
    ax.set_ylabel("E (% of ε_r)")
    ax.set_yscale("log")
    ax.set_title(f"{scenario}, every UAV flown by the scripted go-to-slot policy")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"figure: {out}")


if __name__ == "__main__":
    main()
