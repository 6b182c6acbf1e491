"""Edit a copy of the ASP rules and see the effect on the plans.

The shipped ``hypotheses.lp`` assumes the continuity transitions into the goal (which random
exploration never observes). This script copies the rules, comments out the rule that makes a
hypothesis usable as an edge, and plans again: without it, no plan reaches the goal from what
three random episodes observed.

Run: ``python examples/edited_rules.py``
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from qreason.domains import get_task
from qreason.learner import Learner, LearnerSettings
from qreason.planner import Planner
from qreason.rules import shipped_rules_dir
from qreason.situation import situation_facts

RULE = "edge(S,T) :- hyp(S,T), not bar(S,T)."


def plans_with(rules_dir: Path | None, facts: str) -> list:
    """Every plan from hanging down to upright with these rules."""
    planner = Planner(rules_dir=rules_dir)
    planner.add_facts(facts)
    return planner.plans("-180/zero", "0/zero", depth=12)


def main() -> None:
    """Plan with the shipped rules and with the edited copy."""
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    for _ in range(3):
        learner.run_episode()
    facts = situation_facts(learner.space, learner.model, learner.transitions)
    with tempfile.TemporaryDirectory() as tmp:
        edited = Path(tmp) / "rules"
        shutil.copytree(shipped_rules_dir(), edited)
        source = (edited / "hypotheses.lp").read_text()
        assert RULE in source, "the shipped hypotheses.lp changed; update this example"
        (edited / "hypotheses.lp").write_text(source.replace(RULE, "% (edited out) " + RULE))
        before, after = plans_with(None, facts), plans_with(edited, facts)
    print(f"shipped rules: {len(before)} plans; shortest: {before[0].text() if before else '-'}")
    print(f"edited rules ({RULE!r} removed): {len(after)} plans"
          + (f"; shortest: {after[0].text()}" if after else " -- the goal is never observed, so it is unreachable"))


if __name__ == "__main__":
    main()
