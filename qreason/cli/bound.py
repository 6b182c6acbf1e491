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
                   "e.g. --params pole_mass_kg=2 max_speed_rad_s=7 track_half_length_m=2.4 (a track: the "
                   "cart stays on it at every step)")
    p.add_argument("--domain", metavar="NAME|FILE.toml",
                   help="take the plant and the end condition from a domain description whose plant is "
                   "sim.plant:CartPolePlant (its [plant] kwargs, then --params; its [success] tolerances "
                   "over its last_s, e.g. |x| <= 0.5 m over the last 2 s for cartpole-track)")
    p.add_argument("--end", nargs="+", default=[], metavar="VAR=TOL",
                   help="bound |VAR| over the episode's last --end-s seconds (VAR: x, x_dot, theta, theta_dot; "
                   "theta in radians from upright); replaces the domain's end condition")
    p.add_argument("--end-s", default=None, metavar="S",
                   help="the seconds --end applies to (default: the domain's last_s, else 2)")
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


def _number(text: str, what: str, positive: bool = True) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value) or (positive and value <= 0):
        raise InputError(f"{what} must be a positive number, got {text!r}")
    return value


def domain_plant(name_or_path: str) -> tuple[dict[str, Any], dict[str, float], float | None]:
    """The cart-pole fields, the end tolerances (simulator state names) and ``last_s`` of a description.

    :param name_or_path: a shipped domain's name or a ``.toml`` file (read as data: nothing imported).
    :raises InputError: not a cart-pole description, or a tolerance on a variable the simulator lacks.
    """
    from qreason.domainfile import load_description
    from qreason.domains import description_path
    from sim.plant import FULL_OBSERVATIONS, OBSERVATIONS

    text = str(name_or_path)
    desc = load_description(description_path(text)[0])
    where = f"--domain {text}"
    if desc.plant.get("factory") != "sim.plant:CartPolePlant":
        raise InputError(f"{where}: the bound solves the cart-pole simulator; this description's plant is "
                         f"{desc.plant.get('factory') or desc.plant.get('gymnasium')!r}")
    if desc.observe is not None:
        raise InputError(f"{where}: its variables are computed from the observation (observe = ...); the bound "
                         "needs them as the plant reports them")
    kwargs = dict(desc.plant_kwargs())
    observed = FULL_OBSERVATIONS if kwargs.pop("full_state", False) else OBSERVATIONS
    names = desc.domain.names
    if len(names) != len(observed):
        raise InputError(f"{where}: {len(names)} variables for a plant observing {len(observed)}")
    fields = desc.task_fields
    tolerances = {observed[names.index(n)]: float(t) for n, t in dict(fields["success_tolerance"]).items()}
    last_s = fields["success_steps"] * desc.domain.dt_s
    return kwargs, tolerances, last_s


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
    from sim.bound import STATE_NAMES, EndCondition, StartResult, optimal_bound

    base: dict[str, Any] = {}
    limits: dict[str, float] = {}
    last_s: float | None = None
    if args.domain:
        base, limits, last_s = domain_plant(args.domain)
    if args.end:
        limits = {}
        for item in args.end:
            name, sep, text = (p.strip() for p in item.partition("="))
            if not sep or name not in STATE_NAMES:
                raise InputError(f"--end expects VAR=TOL with VAR one of {', '.join(STATE_NAMES)}, got {item!r}")
            limits[name] = _number(text, f"--end {name}")
    if args.end_s is not None:
        if not (args.end or args.domain):
            raise InputError("--end-s needs an end condition: give --end VAR=TOL or --domain NAME")
        last_s = _number(args.end_s, "--end-s")
    params = parse_params([f"{k}={v}" for k, v in base.items()] + list(args.params))
    end = None
    if limits:
        steps = max(1, min(params.episode_steps, int(round((last_s or 2.0) / params.dt_s))))
        end = EndCondition(steps, limits)
    out = ensure_dir(args.out)

    from qreason.plots.bound import plot_bound
    from qreason.reference import Reference

    if params.track_half_length_m is not None:
        print(f"track: the cart stays within +-{params.track_half_length_m:g} m at every step")
    if end is not None:
        shown = ", ".join(f"|{k}| <= {math.degrees(v):g} deg" if k == "theta" else f"|{k}| <= {v:g}"
                          for k, v in sorted(end.limits.items()))
        print(f"end condition: {shown} over the last {end.last_steps} steps")
    print(f"solving the swing-up from {n_starts} initial guesses (IPOPT, tol 1e-12); the best is kept")
    print(_ROW.format("start", "IPOPT status", "iter", "time [s]", "reward", "replay", "upright [s]"))

    def report(s: StartResult) -> None:
        print(_ROW.format(s.name, s.status, s.iterations, f"{s.solve_time_s:.1f}", _fmt(s.episode_reward, ".5f"),
                          _fmt(s.replay_reward, ".5f"), _fmt(s.swing_up_time_s, ".2f")), flush=True)

    result = optimal_bound(params, n_starts=n_starts, on_start=report, end=end)
    converged = sum(s.success for s in result.starts)
    same = sum(s.success and abs(s.episode_reward - result.bound) < 1e-6 for s in result.starts)
    print(f"bound: episode reward {result.bound:.5f} (mean of the {params.episode_steps} rewards of the state "
          f"after each step; {result.bound_pre_step:.5f} on the states before), best of {len(result.starts)} "
          f"starts ({converged} converged, {same} to this optimum), kept from {result.best_start!r}")
    upright = _fmt(result.swing_up_time_s, ".2f")
    print(f"swing-up: within {result.upright_tolerance_deg:g} deg of upright from {upright} s to the end; "
          f"peak |theta_dot| {max(abs(result.theta_dot_rad_s)) * 180 / math.pi:.1f} deg/s; "
          f"solve time {result.solve_time_s:.1f} s in all")
    print(f"cart: largest |x| {max(abs(float(v)) for v in result.x_m):.2f} m, at the end x = {result.x_m[-1]:.2f} m, "
          f"x_dot = {result.x_dot_m_s[-1]:.2f} m/s")
    on_track = params.track_half_length_m is None or result.replay_max_abs_x_m <= params.track_half_length_m
    passed = result.replay_error <= REPLAY_TOLERANCE and on_track
    print(f"replay check: simulator {result.replay_reward:.6f} vs solver {result.bound:.6f} "
          f"(difference {result.replay_error:.1e}, tolerance {REPLAY_TOLERANCE:g}): {'ok' if passed else 'FAILED'}")
    # the domain it was solved for (qreason bench reuses a bound.json only for its own domain)
    solved_for = args.domain or ("cartpole" if not (args.params or args.end) else None)
    json_path = atomic_write_json(Path(out) / "bound.json", {**result.to_json(), "domain": solved_for})
    variables = {"theta": result.theta_rad, "theta_dot": result.theta_dot_rad_s}
    if params.track_half_length_m is not None or {"x", "x_dot"} & set(limits):  # the cart matters here
        variables |= {"x": result.x_m, "x_dot": result.x_dot_m_s}
    reference = Reference("optimal-control bound", result.bound, params.dt_s, variables, {"F": result.forces_n})
    atomic_write_json(Path(out) / "reference.json", reference.to_json())  # for [reference] file / --reference
    png_path = plot_bound(result, Path(out) / "bound.png")
    print(f"wrote {json_path}, {Path(out) / 'reference.json'} (the trajectory for figures) and {png_path}")
    if not passed:
        what = "reward" if on_track else "trajectory on the track"
        print(f"qreason bound: error: the simulator does not reproduce the solver's {what}", file=sys.stderr)
        return 1
    return 0
