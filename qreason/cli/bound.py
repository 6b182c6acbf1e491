"""``qreason bound``: the optimal-control bound on the episode reward, its trajectory and a replay check."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

from qreason.errors import InputError
from qreason.io import atomic_write_json, ensure_dir

REPLAY_TOLERANCE = 1e-3
_ROW = "{:<36} {:<28} {:>5} {:>8} {:>10} {:>10} {:>11}"


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bound`` parser."""
    p = sub.add_parser(
        "bound",
        help="the best episode reward physically possible (optimal control with CasADi + IPOPT)",
        description="Solve the swing-up as an optimal-control problem on the simulator's own RK4 "
        "(force limit, speed limit, 300 steps from hanging down) from several initial guesses, keep "
        "the best, replay its forces through the simulator as a check, and write bound.json and "
        "bound.png. IPOPT's own output is shown only with --log debug.",
    )
    p.add_argument("--out", default=".", metavar="DIR", help="output folder (default: the current folder)")
    p.add_argument("--starts", default="6", metavar="N",
                   help="initial guesses to try: 5 smooth ones (cosine ramps, a back-swing), then random "
                   "forces (default 6)")
    p.add_argument("--params", nargs="+", default=[], metavar="NAME=VALUE",
                   help="change the plant (fields of sim.cartpole.CartPoleParams), "
                   "e.g. --params pole_mass_kg=2 max_speed_rad_s=7")
    p.set_defaults(func=run)


def _params_type() -> Any:
    from sim.cartpole import CartPoleParams

    return CartPoleParams


def parse_params(items: list[str]) -> Any:
    """Build a ``CartPoleParams`` from ``NAME=VALUE`` strings; raise ``InputError`` on a bad one.

    :param items: the ``--params`` values.
    :returns: the plant with those fields changed from the paper's defaults.
    """
    params_type = _params_type()
    fields = {f.name: f for f in dataclasses.fields(params_type)}
    changes: dict[str, float | int] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not text.strip():
            raise InputError(f"--params expects NAME=VALUE, got {item!r}")
        if name not in fields:
            raise InputError(f"--params: unknown field {name!r}; known: {', '.join(fields)}")
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"--params {name}: {text!r} is not a number") from None
        if fields[name].type in {"int", int}:
            if not value.is_integer():
                raise InputError(f"--params {name} must be an integer, got {text!r}")
            value = int(value)
        changes[name] = value
    try:
        return params_type(**changes)
    except ValueError as exc:
        raise InputError(f"--params: {exc}") from None


def _parse_starts(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise InputError(f"--starts must be a whole number >= 1, got {text!r}") from None
    if n < 1:
        raise InputError(f"--starts must be >= 1, got {n}")
    return n


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


def run(args: argparse.Namespace) -> int:
    """Solve, print the table of starts and the bound, write the files; 1 when the replay check fails."""
    n_starts = _parse_starts(args.starts)
    params = parse_params(args.params)
    out = ensure_dir(args.out)

    from qreason.plots.bound import plot_bound
    from qreason.reference import Reference
    from sim.bound import StartResult, optimal_bound

    print(f"solving the swing-up from {n_starts} initial guesses (IPOPT, tol 1e-12); the best is kept")
    print(_ROW.format("start", "IPOPT status", "iter", "time [s]", "reward", "replay", "upright [s]"))

    def report(s: StartResult) -> None:
        print(_ROW.format(s.name, s.status, s.iterations, f"{s.solve_time_s:.1f}", _fmt(s.episode_reward, ".5f"),
                          _fmt(s.replay_reward, ".5f"), _fmt(s.swing_up_time_s, ".2f")), flush=True)

    result = optimal_bound(params, n_starts=n_starts, on_start=report)
    converged = sum(s.success for s in result.starts)
    same = sum(s.success and abs(s.episode_reward - result.bound) < 1e-6 for s in result.starts)
    print(f"bound: episode reward {result.bound:.5f} (mean of the {params.episode_steps} rewards of the state "
          f"after each step; {result.bound_pre_step:.5f} on the states before), best of {len(result.starts)} "
          f"starts ({converged} converged, {same} to this optimum), kept from {result.best_start!r}")
    upright = _fmt(result.swing_up_time_s, ".2f")
    print(f"swing-up: within {result.upright_tolerance_deg:g} deg of upright from {upright} s to the end; "
          f"peak |theta_dot| {max(abs(result.theta_dot_rad_s)) * 180 / math.pi:.1f} deg/s; "
          f"solve time {result.solve_time_s:.1f} s in all")
    passed = result.replay_error <= REPLAY_TOLERANCE
    print(f"replay check: simulator {result.replay_reward:.6f} vs solver {result.bound:.6f} "
          f"(difference {result.replay_error:.1e}, tolerance {REPLAY_TOLERANCE:g}): {'ok' if passed else 'FAILED'}")
    json_path = atomic_write_json(Path(out) / "bound.json", result.to_json())
    reference = Reference("optimal-control bound", result.bound, params.dt_s,
                          {"theta": result.theta_rad, "theta_dot": result.theta_dot_rad_s}, {"F": result.forces_n})
    atomic_write_json(Path(out) / "reference.json", reference.to_json())  # for [reference] file / --reference
    png_path = plot_bound(result, Path(out) / "bound.png")
    print(f"wrote {json_path}, {Path(out) / 'reference.json'} (the trajectory for figures) and {png_path}")
    if not passed:
        print("qreason bound: error: the simulator does not reproduce the solver's reward", file=sys.stderr)
        return 1
    return 0
