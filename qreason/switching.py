"""Discovered switching landmarks, tuned by bisection on a qualitative outcome (no reward used).

When a planned transition fails because the motion *turned short* of the landmark it aimed at
(the position stayed in its interval and the velocity went to zero, e.g. the pole stops at
-94.4 deg on its way to -90 deg), the interval is split by a new landmark

    x_s = turn + u (far_end - turn),   0 <= u <= 1,

between the turning point and the interval's far end. Re-expressed over the refined state
space, the plan that worked (push, fail, swing back, reach the goal) becomes "push until x_s,
then brake": the unchanged executor switches the force at the new landmark. ``u = 0`` is the
plan as it was executed (known good); ``u = 1`` switches at once (known bad). The switching
point is tuned across episodes by bisection on *did the plan reach the goal with no failed
step?* — a qualitative outcome, bracketed by a known-good and a known-bad value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["SwitchingLandmark", "Bisection"]


@dataclass
class Bisection:
    """Bisection on a pass/fail outcome between a known-good and a known-bad value.

    :param good: a value known to pass.
    :param bad: a value known to fail.
    :param tolerance: stop when ``|bad - good|`` is below this.
    :param margin: once converged, use ``good`` moved this far towards the known-good side
        (a safety margin under noise).
    :param backoff: after a failure in use (converged), move ``good`` this far back.
    """

    good: float = 0.0
    bad: float = 1.0
    tolerance: float = 0.02
    margin: float = 0.0
    backoff: float = 0.02
    history: list[tuple[float, bool]] = field(default_factory=list)
    tuning_trials: int = 0
    origin: float = 0.0
    recheck: bool = False

    @property
    def converged(self) -> bool:
        """Whether the bracket is narrower than the tolerance (and no re-check is pending)."""
        return not self.recheck and abs(self.bad - self.good) < self.tolerance

    def reopen(self, margin: float | None = None) -> Bisection:
        """A fresh tuner for a changed plant, starting from this one's result.

        The next trial re-checks the value in use. If it passes, the old bracket stands (tuned
        again at the cost of that one trial); if it fails, bisection starts again between the
        original known-good end (``origin``) and the failed value.

        :param margin: the new tuner's safety margin (default: this one's).
        """
        return Bisection(good=self.good, bad=self.bad, tolerance=self.tolerance,
                         margin=self.margin if margin is None else margin, backoff=self.backoff,
                         origin=self.origin, recheck=True)

    @property
    def value(self) -> float:
        """The value to try next (the midpoint), or the one to use once converged."""
        if self.converged or self.recheck:
            toward_good = -1.0 if self.bad > self.good else 1.0
            return self.good + toward_good * self.margin
        return 0.5 * (self.good + self.bad)

    def record(self, value: float, passed: bool) -> None:
        """Learn from one trial of ``value``."""
        self.history.append((value, passed))
        if self.recheck:
            self.recheck = False
            self.tuning_trials += 1
            if not passed:
                self.good, self.bad = self.origin, value
            return
        if not self.converged:
            self.tuning_trials += 1
        if self.converged:
            if not passed:  # a failure in use: back off towards the known-good side
                step = -self.backoff if self.bad > self.good else self.backoff
                self.good += step
            return
        if passed:
            self.good = value
        else:
            self.bad = value

    @property
    def probes(self) -> int:
        """How many trials were made, in tuning and in use."""
        return len(self.history)


@dataclass
class SwitchingLandmark:
    """A landmark discovered where a transition failed short of its target.

    :param variable: the position variable it splits.
    :param turn: where the motion turned (the failed try's turning point).
    :param far_end: the end of the interval away from the landmark aimed at.
    :param aimed: the landmark the failed step aimed at.
    :param failed: the transition that failed, in the state names of the time.
    :param tuner: the bisection on ``u``.
    """

    variable: str
    turn: float
    far_end: float
    aimed: float
    failed: tuple[str, str]
    tuner: Bisection = field(default_factory=Bisection)

    def at(self, u: float) -> float:
        """The landmark's value for the execution parameter ``u``."""
        return self.turn + u * (self.far_end - self.turn)

    @property
    def value(self) -> float:
        """The landmark's value now (the one being tried, or the tuned one)."""
        return self.at(self.tuner.value)

    def reason(self, unit: str = "") -> str:
        """Why the landmark exists, in words."""
        import math

        def show(x: float) -> str:
            return f"{math.degrees(x):.1f} deg" if unit == "rad" else f"{x:.4g} {unit}".rstrip()

        trials = self.tuner.tuning_trials
        state = (f"tuned in {trials} {'episode' if trials == 1 else 'episodes'}" if self.tuner.converged
                 else f"being tuned ({self.tuner.tuning_trials} trials so far)")
        return (
            f"switch at {self.variable} = {show(self.value)}: a landmark discovered where "
            f"{self.failed[0]} -> {self.failed[1]} failed, the motion turning at {show(self.turn)} "
            f"short of {show(self.aimed)}; the plan that then worked pushes until here and brakes. "
            f"Switching later (towards {show(self.far_end)}) the swing-up fails; {state}."
        )
