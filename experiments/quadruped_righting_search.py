"""Is there an open-loop motion that rights the quadruped from its back? (issue 15)

Finds ``--starts`` states where the quadruped lies tilted past 120 degrees after a drop
(``torso_upright < -0.5`` after 50 zero-action steps), then tries ``--patterns`` random
constant and ``--patterns`` random sinusoidal 12-dimensional action patterns (amplitude,
phase per joint, one frequency) for ``--steps`` steps from the first two states; the 15
best are then run from every state, counting the states each rights (``torso_upright``
above 0.8).

    python experiments/quadruped_righting_search.py --starts 8 --patterns 100 --steps 150
"""

from __future__ import annotations

import argparse

import numpy as np

from founder_gym.envs.dmc_tasks import make_dmc

UPRIGHT = 0.8


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=8)
    p.add_argument("--patterns", type=int, default=100)
    p.add_argument("--steps", type=int, default=150)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    env = make_dmc("quadruped", "stand", random=np.random.RandomState(args.seed))
    physics, dim = env.physics, env.action_spec().shape[0]
    rng = np.random.default_rng(args.seed)
    starts = []
    while len(starts) < args.starts:
        env.reset()
        for _ in range(50):
            env.step(np.zeros(dim))
        if physics.torso_upright() < -0.5:
            starts.append(physics.get_state().copy())

    def rights(state: np.ndarray, pattern: tuple) -> bool:
        with physics.reset_context():
            physics.set_state(state)
        amp, phase, freq = pattern
        for t in range(args.steps):
            env.step(amp * np.sin(2 * np.pi * freq * t + phase) if freq else amp)
            if physics.torso_upright() > UPRIGHT:
                return True
        return False

    patterns = [(rng.uniform(-1, 1, dim), 0.0, 0.0) for _ in range(args.patterns)]
    patterns += [
        (rng.uniform(0, 1, dim), rng.uniform(0, 2 * np.pi, dim), rng.uniform(0.02, 0.3))
        for _ in range(args.patterns)
    ]
    first = [sum(rights(s, q) for s in starts[:2]) for q in patterns]
    best = np.argsort(first)[::-1][:15]
    print(f"{len(patterns)} patterns; right at least one of 2 states: {sum(f > 0 for f in first)}")
    print(f"pattern  kind  states righted (of {len(starts)})")
    for i in best:
        kind = "sin" if patterns[i][2] else "const"
        print(f"{i:7d}  {kind:5s} {sum(rights(s, patterns[i]) for s in starts)}")


if __name__ == "__main__":
    main()
