"""What a step costs from Python over what it costs in Rust, on one scenario.

    python crates/echelon-py/bench.py [SCENARIO] [MISSIONS]

Flies MISSIONS missions step by step from Python (`Mission.step()`, one call a step), and the
same missions by `Mission.run()` (the whole loop in Rust, one call), and prints the cost per
step of each and the difference: the binding's overhead per step. Repeated 5 times for the
spread."""

import sys
import time

import echelon


def per_step(name: str, missions: int, python_loop: bool) -> float:
    steps, elapsed = 0, 0.0
    for seed in range(missions):
        m = echelon.Mission(name, seed=seed)
        start = time.perf_counter()
        if python_loop:
            while m.step():
                pass
            steps += m.iteration
        else:
            run = m.run()
            steps += run.metrics["phases"]["gathering"]["iterations"]
            steps += run.metrics["phases"]["flight"]["iterations"]
        elapsed += time.perf_counter() - start
    return elapsed / steps


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "field-6uav-3down"
    missions = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    for _ in range(5):
        py = per_step(name, missions, True)
        rust = per_step(name, missions, False)
        print(
            f"{name}: step() from Python {py * 1e6:.2f} us, in Rust {rust * 1e6:.2f} us, "
            f"overhead {(py - rust) * 1e6:.2f} us per step"
        )


if __name__ == "__main__":
    main()
