"""A scripted training loop: run episodes one at a time and print the model after each.

Run: ``python examples/scripted_training.py --episodes 6 --seed 0``
"""

from __future__ import annotations

import argparse

from qreason.domains import get_task
from qreason.learner import Learner, LearnerSettings


def main() -> None:
    """Train episode by episode; after each, print its outcome and the model learned so far."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    learner = Learner(get_task("cartpole"), LearnerSettings(seed=args.seed))
    for _ in range(args.episodes):
        summary = learner.run_episode()
        print(f"episode {summary.episode} ({summary.kind}): reward {summary.reward:.3f}, "
              f"{'balanced' if summary.balanced else 'not balanced'}, {len(summary.plans)} plans, "
              f"failed transitions {summary.failures}")
        if learner.model is not None:
            print("  " + learner.model.to_text().replace("\n", "\n  ").rstrip())
    # Everything learned is there to inspect: the model, the state space, the transitions, the traces.
    print(f"{len(learner.transitions)} observed transitions over {len(learner.space.states())} states; "
          f"last episode's forces: {learner.traces[-1].controls[:5, 0]} ...")


if __name__ == "__main__":
    main()
