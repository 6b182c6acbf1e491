"""A planning query from Python: train briefly, then ask the planner for every plan to the goal.

Run: ``python examples/plan_query.py``
"""

from __future__ import annotations

import numpy as np

from qreason.domains import get_task
from qreason.learner import Learner, LearnerSettings
from qreason.planner import Planner
from qreason.plans import choose_plan
from qreason.situation import situation_facts


def main() -> None:
    """Induce a model from the experimentation episodes, then plan from hanging down to upright."""
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    for _ in range(3):  # the experimentation episodes: afterwards the model and transitions exist
        learner.run_episode()
    planner = Planner()
    planner.add_facts(situation_facts(learner.space, learner.model, learner.transitions))
    plans = planner.plans("-180/zero", "0/zero", depth=12)
    print(f"{len(plans)} plans up to depth 12 (ground {planner.timing.ground_s * 1e3:.1f} ms, "
          f"solve {planner.timing.solve_s * 1e3:.1f} ms); the shortest:")
    for plan in plans[:5]:
        print("  " + plan.text())
    picked = choose_plan(plans, np.random.default_rng(0))  # uniform, through a seeded generator
    print(f"chosen at random: {picked.text()}")


if __name__ == "__main__":
    main()
