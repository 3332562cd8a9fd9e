"""`utm simulate`: plan with every `utm plan` option, fly the route, print the metrics."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ._common import add_plan_arguments, check_arg, run_plan_from_args


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm simulate`."""
    p = sub.add_parser(
        "simulate",
        help="plan a route and fly it with the quadrotor model",
        description="Plan a route (same options as `utm plan`), fly it closed loop with a "
        "cascaded PID on a CasADi quadrotor model (take-off, route, landing) and print the "
        "flight metrics.",
    )
    add_plan_arguments(p)
    g = p.add_argument_group("flight")
    g.add_argument("--vehicle", default="ardrone2", metavar="NAME|FILE",
                   help="vehicle preset (ardrone2, crazyflie) or a YAML parameter file")
    g.add_argument("--wind", default="0,0,0", metavar="X,Y,Z",
                   help="constant wind (m/s, world ENU), default 0,0,0")
    g.add_argument("--gust", type=float, default=0.0, metavar="STD",
                   help="gust standard deviation (m/s), seeded by --seed (default 0)")
    g.add_argument("--cruise-speed", type=float, default=None, metavar="M_S",
                   help="horizontal cruise speed (m/s), default the vehicle's")
    g.add_argument("--dt", type=float, default=0.01, metavar="S",
                   help="control period (s), default 0.01")
    g.add_argument("--integrator", default="rk4", choices=("rk4", "cvodes"),
                   help="rk4 (fixed step, fast; default) or cvodes (adaptive, reference)")
    g.add_argument("--out", metavar="DIR",
                   help="write route.json, trajectory.csv and flight.json into DIR")
    g.add_argument("--json", action="store_true", help="print one JSON object of metrics")
    g.add_argument("--view", action="store_true",
                   help="show the route and the flown drone in the browser")
    p.set_defaults(func=_cmd_simulate)


def format_flight(f: object) -> str:
    """Plain-text summary of a FlightResult."""
    from ..sim.flight import FlightResult

    assert isinstance(f, FlightResult)
    clear = "n/a (no world)" if f.min_clearance_m is None else f"{f.min_clearance_m:.2f} m"
    lines = [
        f"status         {f.status}",
        f"vehicle        {f.vehicle} ({f.integrator}, dt {f.dt_s:g} s, cruise "
        f"{f.cruise_speed_m_s:g} m/s)",
        f"flight time    {f.flight_time_s:.2f} s",
        f"cross-track    max {f.max_cross_track_m:.3f} m, rms {f.rms_cross_track_m:.3f} m",
        f"landing error  {f.landing_error_m:.3f} m",
        f"clearance      {clear} (margin {f.margin_m:g} m)"
        + ("  ** LEFT THE MARGIN **" if f.margin_violated else ""),
        f"max speed      {f.max_speed_m_s:.2f} m/s",
        f"max tilt       {f.max_tilt_deg:.1f} deg",
        f"energy         {f.energy_j:.0f} J (rotor mechanical power integral)",
        f"real-time      x{f.realtime_factor:.1f} ({f.wall_time_s:.2f} s wall)",
    ]
    if f.message:
        lines.append(f"note           {f.message}")
    return "\n".join(lines)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..dynamics.quad import load_vehicle
    from ..io.outputs import atomic_write, check_output_dir
    from ..sim.flight import check_flight_options, fly, write_trajectory_csv

    # validate the output folder and the flight options before spending time on planning
    out = check_output_dir(args.out, "--out") if args.out is not None else None
    check_arg(args, "gust", 0.0, 1e3, unit="m/s")
    vehicle = load_vehicle(args.vehicle)
    check_flight_options(vehicle, args.wind, args.gust, args.cruise_speed, args.dt,
                         args.integrator)
    result, problem = run_plan_from_args(args)
    if not result.solved:
        print(f"utm simulate: no route to fly: planner {result.planner!r} returned "
              f"{result.status}" + (f" ({result.message})" if result.message else ""),
              file=sys.stderr)
        return 1
    flight = fly(
        result, vehicle, world=getattr(problem, "world", None),
        margin_m=getattr(problem, "margin_m", None), wind=args.wind, gust_m_s=args.gust,
        cruise_speed_m_s=args.cruise_speed, dt_s=args.dt, integrator=args.integrator,
        seed=args.seed,
    )
    flown_check = _flown_constraints(args, flight, result)
    if out is not None:
        # each file through a temporary name: a full disk leaves no truncated file
        atomic_write(out / "route.json", json.dumps(result.to_json(), allow_nan=False),
                     "--out route.json")
        write_trajectory_csv(flight, out / "trajectory.csv")
        atomic_write(out / "flight.json", json.dumps(_flight_json(flight, flown_check),
                                                     allow_nan=False), "--out flight.json")
    if args.json:
        print(json.dumps(_flight_json(flight, flown_check), allow_nan=False))
    else:
        print(format_flight(flight))
        if flown_check is not None:
            print(f"constraints    {len(flown_check['intrusions'])} intrusions of the flown "
                  f"trajectory into {flown_check['checked_volumes']} restricting volumes "
                  "(exact 4D check)")
        if args.out:
            print(f"wrote          {Path(args.out) / 'route.json'}, trajectory.csv, flight.json")
    if args.view:
        from ..viz import show

        show(world=problem.world, grid=problem.grid, routes=[result], flight=flight,
             margin_m=problem.margin_m, serve=True,
             constraints=getattr(args, "constraint_set", None))
    return 0


def _flown_constraints(args: argparse.Namespace, flight: object, result: object
                       ) -> dict[str, Any] | None:
    """The exact 4D check of the flown trajectory (its samples, straight lines between
    them) against the restricting constraints; None without constraints."""
    from ..geometry.constraints import TimedPieces, intrusions
    from ..sim.flight import FlightResult

    cs = getattr(args, "constraint_set", None)
    assert isinstance(flight, FlightResult)
    if cs is None or flight.start_s is None:
        return None
    ids = [a.strip() for a in (args.authorised or "").split(",") if a.strip()]
    relevant = cs.restricting(ids)
    found = intrusions(relevant, TimedPieces.from_rows(flight.start_s + flight.t,
                                                      flight.states[:, 0:3]))
    return {"checked_volumes": len(relevant.volume_refs()),
            "intrusions": [x.to_json() for x in found],
            "timing": dict(getattr(result, "info", {}).get("timing", {}))}


def _flight_json(flight: object, check: dict[str, Any] | None) -> dict[str, Any]:
    from ..sim.flight import FlightResult

    assert isinstance(flight, FlightResult)
    out = flight.to_json()
    if check is not None:
        out["constraints"] = check
    return out
