"""`utm vehicle list|envelope`: the vehicle presets, and their measured tracking envelopes."""

from __future__ import annotations

import argparse
import json
from typing import Any


def add(sub: argparse._SubParsersAction) -> None:
    """Register this group's subcommands on the `utm` parser."""
    p = sub.add_parser("vehicle", help="vehicle presets and their measured tracking envelopes",
                       description="List the vehicle presets, or measure a vehicle's "
                       "tracking envelope: a seeded Monte Carlo of the CasADi model and the "
                       "controller over representative manoeuvres, per wind class.")
    vs = p.add_subparsers(dest="vehicle_command", metavar="SUBCOMMAND")
    vs.required = True
    ls = vs.add_parser("list", help="the vehicle presets")
    ls.set_defaults(func=_list)
    env = vs.add_parser(
        "envelope", help="measure the p99.9 tracking errors per wind class",
        description="Fly the vehicle's representative manoeuvres closed loop in winds of each "
        "class's mean speed from random directions (gusts and sensor noise included, seeded) "
        "and report the p99.9 horizontal and vertical tracking errors from its 4D reference "
        "and its landing delay. utm traffic --envelope FILE plans with them.")
    env.add_argument("vehicle", metavar="NAME|FILE", help="a preset (ardrone2, crazyflie) or "
                     "a vehicle file")
    env.add_argument("--wind", default="0,5", metavar="W[,W...]",
                     help="mean wind speeds of the classes (m/s, default 0,5)")
    env.add_argument("--gust", type=float, default=None, metavar="STD",
                     help="gust deviation (m/s; default a fifth of the class's wind)")
    env.add_argument("--noise", default="0.05,0.05", metavar="P,V",
                     help="sensor noise deviations: position (m), velocity (m/s) "
                     "(default 0.05,0.05)")
    env.add_argument("--runs", type=int, default=12, metavar="N",
                     help="manoeuvre runs per class (default 12)")
    env.add_argument("--landings", type=int, default=48, metavar="N",
                     help="landings per class, for the landing delay (default 48)")
    env.add_argument("--cruise-speed", type=float, default=None, metavar="M_S",
                     help="cruise speed (m/s; default the vehicle's, slower in wind: the "
                     "robust cruise)")
    env.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    env.add_argument("--out", metavar="FILE", help="write the envelope file (JSON)")
    env.add_argument("--json", action="store_true", help="print the envelope file's object")
    env.set_defaults(func=_envelope)


def _list(args: argparse.Namespace) -> int:
    from ..dynamics.quad import list_vehicles, load_vehicle

    for name in list_vehicles():
        v = load_vehicle(name)
        print(f"{name:<12} cruise {v.cruise_speed_m_s:g} m/s, max {v.max_speed_m_s:g} m/s, "
              f"climb {v.max_climb_m_s:g} m/s, {v.mass_kg:g} kg")
    return 0


def _envelope(args: argparse.Namespace) -> int:
    from ..io.inputs import check_number
    from ..io.outputs import check_output_file
    from ..sim.envelope import measure_envelope, write_envelopes
    from ..sim.flight import check_noise
    from ._common import check_arg, parse_numbers

    winds = parse_numbers(args.wind, "--wind", "mean wind speeds in m/s, e.g. 0,5", None,
                          limit=100.0)
    for w in winds:
        check_number(w, "--wind", 0.0, 100.0, unit="m/s")
    check_arg(args, "gust", 0.0, 50.0, unit="m/s")
    check_arg(args, "runs", 1, 10_000, integer=True)
    check_arg(args, "landings", 1, 10_000, integer=True)
    check_arg(args, "seed", 0, 2**31 - 1, integer=True)
    check_arg(args, "cruise_speed", 0.1, 100.0, unit="m/s")
    noise = check_noise(args.noise)
    if args.out is not None:
        check_output_file(args.out, "--out")
    envs = [measure_envelope(args.vehicle, float(w), gust_m_s=args.gust, sensor_noise=noise,
                             runs=args.runs, landings=args.landings, seed=args.seed,
                             cruise_speed_m_s=args.cruise_speed)
            for w in sorted(set(winds))]
    if args.out is not None:
        write_envelopes(args.out, envs)
    if args.json:
        doc: dict[str, Any] = {"format": "utm-envelope/1", "vehicle": envs[0].vehicle,
                               "classes": [e.to_json() for e in envs]}
        print(json.dumps(doc))
        return 0
    for e in envs:
        print(f"{e.vehicle} wind {e.wind_m_s:g} m/s (gust {e.gust_m_s:g}): p{e.quantile * 100:g} "
              f"horizontal {e.horizontal_m:.2f} m, vertical {e.vertical_m:.2f} m, landing "
              f"delay {e.landing_delay_s:.2f} s at {e.cruise_speed_m_s:.2f} m/s "
              f"({e.runs} runs, {e.landings} landings)")
    if args.out is not None:
        print(f"wrote {args.out}")
    return 0
