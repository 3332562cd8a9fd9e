"""`utm traffic`: demand in, a strategy, files and metrics out (many drones, one sky)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..io.inputs import check_number, shown


def add(sub: argparse._SubParsersAction) -> None:
    """Register this group's subcommands on the `utm` parser."""
    p = sub.add_parser(
        "traffic",
        help="plan many drones at once: demand, strategies, conflicts, intents, flying",
        description="Plan a demand of many flights with a traffic strategy (none, layers, "
        "deconflict or a plugin), count losses of separation exactly, and optionally fly "
        "every accepted flight (monitoring its conformance to its F3548 operational intent) "
        "and view them. --out writes flights.csv, trajectories.csv, intents.json, "
        "intents_local.json and metrics.json (and flown.csv with --fly); --json prints the "
        "metrics.",
    )
    p.add_argument("--world", default="city:1:2000", metavar="SRC",
                   help="world: city:SEED[:SIZE_M], .world/.sdf file, ... (default "
                        "city:1:2000)")
    d = p.add_argument_group("demand")
    d.add_argument("--demand", metavar="CSV",
                   help="demand file (flight_id,start_x,start_y,goal_x,goal_y,"
                        "requested_departure_s,priority); default: generated")
    d.add_argument("--flights", type=int, default=100, metavar="N",
                   help="generated flights (default 100)")
    d.add_argument("--window", type=float, default=900.0, metavar="S",
                   help="departure window (s, default 900)")
    d.add_argument("--vertiports", default="40", metavar="N|CSV",
                   help="number of vertiports placed on free ground, or a CSV name,x,y"
                        "[,weight] (default 40)")
    d.add_argument("--vertiport-spacing", type=float, default=60.0, metavar="M",
                   help="minimum distance between placed vertiports (m, default 60)")
    d.add_argument("--arrivals", default="uniform", choices=("uniform", "poisson"),
                   help="departure process (default uniform)")
    d.add_argument("--priorities", default="0:0.8,1:0.15,2:0.05", metavar="P:W,...",
                   help="priority classes and their shares (default 0:0.8,1:0.15,2:0.05)")
    d.add_argument("--seed", type=int, default=0, help="seed of the demand (default 0)")
    d.add_argument("--write-demand", metavar="CSV", help="also write the demand used here")
    s = p.add_argument_group("strategy")
    s.add_argument("--strategy", default="deconflict",
                   help="none, layers, deconflict, corridors or a plugin (see "
                        "--list-strategies)")
    s.add_argument("--option", "-o", action="append", default=[], metavar="KEY=VALUE",
                   help="strategy option (repeatable), e.g. -o hover=false")
    s.add_argument("--list-strategies", action="store_true",
                   help="list the registered strategies and exit")
    s.add_argument("--separation", default="30,10", metavar="H,V",
                   help="horizontal and vertical separation (m, default 30,10)")
    s.add_argument("--margin", type=float, default=2.0, metavar="M",
                   help="building margin every trajectory keeps (m, default 2)")
    s.add_argument("--regulation", metavar="NAME|FILE",
                   help="regulation profile: per-building margins (at least --margin), "
                        "no-fly elements and zones, as in utm plan (see `utm regulations`)")
    s.add_argument("--max-delay", type=float, default=600.0, metavar="S",
                   help="largest accepted arrival delay (s, default 600)")
    s.add_argument("--vehicle", default="ardrone2", metavar="NAME|FILE",
                   help="vehicle preset whose limits time the flights (default ardrone2)")
    s.add_argument("--cruise-speed", type=float, default=None, metavar="M_S",
                   help="cruise speed (m/s, default the vehicle's)")
    s.add_argument("--resolution", type=float, default=0.0, metavar="M",
                   help="lattice cell size (m, default automatic)")
    s.add_argument("--allowance", default="0,0", metavar="H,V",
                   help="tracking-error allowance of the intents beyond half the separation "
                        "(m, default 0,0; --robust adds the measured envelope)")
    s.add_argument("--robust", action="store_true",
                   help="plan with the vehicle's measured tracking envelope in --wind: its "
                        "errors added to the margin and the intents' allowance, its landing "
                        "delay holding the pads, its cruise speed (implied by --fly)")
    s.add_argument("--envelope", metavar="FILE",
                   help="the envelope file to plan with (utm vehicle envelope --out); "
                        "default: measured for --wind (cached)")
    s.add_argument("--constraints", metavar="FILE",
                   help="airspace constraints published during the day (ED-269, F3548, "
                        "GeoJSON with times, utm-constraints/1; seconds from --epoch): each "
                        "flight planned against those known at 0, every affected flight "
                        "replanned, re-routed, held, diverted or rejected at each later "
                        "publication; --out adds events.jsonl")
    s.add_argument("--notify-latency", type=float, default=5.0, metavar="S",
                   help="how long after its publication a constraint reaches the operators "
                        "(s, default 5, F3548's)")
    o = p.add_argument_group("output")
    o.add_argument("--out", metavar="DIR", help="write the result files into DIR")
    o.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    o.add_argument("--fly", action="store_true",
                   help="fly every accepted flight closed loop (quadrotor + PID, batched)")
    o.add_argument("--dt", type=float, default=0.01, metavar="S",
                   help="--fly control period (s, default 0.01)")
    o.add_argument("--wind", default="0,0,0", metavar="X,Y,Z",
                   help="constant wind (m/s) flown with --fly and planned for with --robust")
    o.add_argument("--gust", type=float, default=None, metavar="STD",
                   help="gust deviation (m/s; default a fifth of the wind's speed)")
    o.add_argument("--noise", default="0.05,0.05", metavar="P,V",
                   help="sensor noise deviations of --fly and --robust: position (m), "
                        "velocity (m/s) (default 0.05,0.05)")
    o.add_argument("--fly-seed", type=int, default=0, metavar="S",
                   help="seed of the gusts and the noise of --fly (default 0)")
    o.add_argument("--georef", metavar="LAT,LON",
                   help="WGS84 origin of the world frame, for the F3548 intents of a world "
                        "without one (geodata worlds have their own)")
    o.add_argument("--epoch", metavar="RFC3339", default=None,
                   help="the time of second 0 of the traffic (default 2026-01-01T00:00:00Z)")
    o.add_argument("--view", action="store_true",
                   help="animate the traffic in meshcat (live server on 127.0.0.1)")
    o.add_argument("--html", metavar="FILE", help="write the animated scene as static HTML")
    o.add_argument("--png", metavar="FILE",
                   help="write the figure of conflicts and delays over time")
    o.add_argument("--intents", type=int, default=0, metavar="N",
                   help="draw the intents of the first N accepted flights in the scene")
    o.add_argument("--speedup", type=float, default=20.0, metavar="X",
                   help="animation speed over real time (default 20)")
    o.add_argument("--port", type=int, default=None, help="port of the live viewer")
    p.set_defaults(func=_cmd_traffic)


def _priorities(text: str) -> dict[int, float]:
    from ..io.limits import MAX_PRIORITY, MAX_SUMMED

    def bad(_m: str = "") -> InputError:
        return InputError(f"--priorities {shown(text)}: expected PRIORITY:SHARE,..., e.g. "
                          f"0:0.8,1:0.2 (priorities 0..{MAX_PRIORITY}, each once; shares "
                          f"from 0 to {MAX_SUMMED:g}, not all 0)")

    if text.count(",") > MAX_PRIORITY:
        raise bad()
    out: dict[int, float] = {}
    for part in text.split(","):
        k, sep, v = part.partition(":")
        if not sep:
            raise bad()
        cls = check_number(k, "", 0, MAX_PRIORITY, integer=True, error=bad)
        if cls in out:
            raise bad()
        # shares are normalised by their sum, which must stay finite
        out[cls] = check_number(v, "", 0.0, MAX_SUMMED, error=bad)
    if not sum(out.values()) > 0:
        raise bad()
    return out


def _options(items: list[str]) -> dict[str, Any]:
    opts: dict[str, Any] = {}
    for item in items:
        k, sep, v = item.partition("=")
        if not sep or not k.strip():
            raise InputError(f"--option {item!r}: expected KEY=VALUE")
        opts[k.strip().replace("-", "_")] = v.strip()
    return opts


def _list_strategies() -> int:
    from ..traffic.strategies import available, registry_problems

    for name, e in available().items():
        summary = getattr(e.cls, "summary", "")
        print(f"{name:<12} {f'{e.distribution} {e.version}'.strip():<18} {summary}")
    for prob in registry_problems():
        print(f"skipped {prob.entry_point} from {prob.distribution}: {prob.reason}",
              file=sys.stderr)
    return 0


def _cmd_traffic(args: argparse.Namespace) -> int:
    if args.list_strategies:
        return _list_strategies()
    from ..geometry.loaders import load_world
    from ..traffic.core import plan_traffic
    from ..traffic.demand import generate_demand, place_vertiports, read_demand, read_vertiports
    from ..traffic.lattice import build_lattice
    from ..traffic.strategies import make_strategy

    opts = _options(args.option)
    make_strategy(args.strategy, **opts)  # a bad name or option fails before any work
    _check_numbers_and_outputs(args)
    robust = args.robust or args.fly or args.envelope is not None
    from ..sim.envelope import GUST_SHARE
    from ..sim.flight import _wind_vector, check_flight_options, check_noise
    from ..traffic.intents import parse_epoch

    wind = _wind_vector(args.wind)
    wind_h = math.hypot(wind[0], wind[1])
    gust = GUST_SHARE * wind_h if args.gust is None else args.gust
    noise = check_noise(args.noise)
    if args.fly or robust:
        check_flight_options(args.vehicle, args.wind, gust, args.cruise_speed, args.dt)
    parse_epoch(args.epoch)  # an epoch that is not RFC3339 fails before any work
    georef = _georef(args.georef)
    envelopes = None
    if args.envelope is not None:
        from ..sim.envelope import read_envelopes

        envelopes = read_envelopes(args.envelope)
    world = load_world(args.world)
    constraints = None
    if args.constraints is not None:
        from ..geometry.constraints import read_constraints

        constraints = read_constraints(args.constraints, world=world, epoch=args.epoch)
        for note in constraints.warnings:
            print(f"utm traffic: {args.constraints}: {note}", file=sys.stderr)
    if args.regulation is not None:
        from ..traffic.lattice import traffic_model

        traffic_model(world, args.margin, args.regulation)  # a bad profile fails now
    envelope = None
    margin = args.margin
    if robust:
        from ..sim.envelope import envelope_for, measure_envelope

        envelope = (envelope_for(envelopes, wind_h, f"--envelope {args.envelope}")
                    if envelopes is not None else
                    measure_envelope(args.vehicle, wind_h, gust_m_s=gust, sensor_noise=noise,
                                     cruise_speed_m_s=args.cruise_speed))
        margin = args.margin + math.hypot(envelope.horizontal_m, envelope.vertical_m)
    if args.demand:
        demand = read_demand(args.demand)
    else:
        if Path(args.vertiports).suffix.lower() == ".csv":
            ports = read_vertiports(args.vertiports)
        else:
            n_ports = _vertiport_count(args.vertiports)
            # pads whose columns keep the margin planned at (the envelope's included)
            lattice = build_lattice(world, margin, args.resolution, regulation=args.regulation)
            ports = place_vertiports(lattice, n_ports, args.seed, args.vertiport_spacing)
        demand = generate_demand(ports, args.flights, args.window, args.seed, args.arrivals,
                                 _priorities(args.priorities))
    if args.write_demand is not None:
        demand.to_csv(args.write_demand)
    result = plan_traffic(world, demand, args.strategy, args.separation,
                          margin_m=args.margin, max_delay_s=args.max_delay,
                          vehicle=args.vehicle, cruise_speed_m_s=args.cruise_speed,
                          resolution_m=args.resolution, regulation=args.regulation,
                          tracking_allowance_m=args.allowance, strategy_options=opts,
                          envelope=envelope, epoch=args.epoch, georef=georef,
                          constraints=constraints, notify_latency_s=args.notify_latency)
    metrics = dict(result.metrics)
    flight = None
    if args.fly:
        from ..traffic.fly import fly_traffic

        flight = fly_traffic(result, args.vehicle, dt_s=args.dt, wind=tuple(wind), gust_m_s=gust,
                             sensor_noise=noise, seed=args.fly_seed)
        metrics.update(flight.metrics())
        result.metrics.update(flight.metrics())
        if constraints is not None:
            from ..traffic.dynamic import constraint_intrusions

            n = len(constraint_intrusions(result.constraints, args.notify_latency,
                                          dict(flight.tracks)))
            metrics["flown_constraint_intrusions"] = n
            result.metrics["flown_constraint_intrusions"] = n
    if args.out is not None:
        out = result.write(args.out, flight)
        if demand.vertiports:
            _write_vertiports(demand.vertiports, out / "vertiports.csv")
    if args.png is not None:
        from ..traffic.view import save_traffic_figure

        save_traffic_figure(result, args.png)
    if args.json:
        from ..traffic.core import _jsonable

        print(json.dumps(_jsonable(metrics), allow_nan=False))
    else:
        print(format_metrics(metrics))
        if args.out:
            flown = ", flown.csv" if flight is not None else ""
            events = ", events.jsonl" if constraints is not None else ""
            print(f"wrote            {Path(args.out) / 'flights.csv'}, trajectories.csv, "
                  f"intents.json, intents_local.json, metrics.json{flown}{events}")
        if args.png:
            print(f"wrote            {args.png}")
    if args.view or args.html:
        from ..traffic.view import traffic_scene
        from ..viz import ViewerServer
        from ..viz.html import write_html

        scene = traffic_scene(result, flight, intents=args.intents, speedup=args.speedup)
        for note in scene.notes:
            print(f"utm traffic: {note}", file=sys.stderr)
        if args.html:
            print(f"wrote            {write_html(scene, args.html)}")
        if args.view:
            ViewerServer(scene, port=args.port).serve_forever()
    return 0


def _georef(text: str | None) -> Any:
    """``--georef LAT,LON`` as the world frame's origin (None without it)."""
    if text is None:
        return None
    from ..geometry.georef import Georef
    from ._common import parse_numbers

    lat, lon = parse_numbers(text, "--georef", "LAT,LON in WGS84 degrees", 2, limit=180.0)
    try:
        return Georef.centred(lat, lon)
    except InputError as e:
        raise InputError(f"--georef {shown(text)}: {e}") from None


def _check_numbers_and_outputs(args: argparse.Namespace) -> None:
    """Every number against the limits of :mod:`utm_toolkit.io.limits`, and every output
    path, before the (slow) planning: an absurd speed or separation never reaches the
    kernels, a bad --out is found now."""
    from ..io.limits import (
        MAX_DURATION_S,
        MAX_FLIGHTS,
        MAX_MARGIN_M,
        MAX_RESOLUTION_M,
        MAX_SEED,
        MAX_SIZE_M,
        MIN_CRUISE_SPEED_M_S,
        MIN_DT_S,
        MIN_RESOLUTION_M,
    )
    from ..io.outputs import check_output_dir, check_output_file
    from ._common import check_arg, parse_numbers

    check_arg(args, "flights", 1, MAX_FLIGHTS, integer=True)
    check_arg(args, "seed", 0, MAX_SEED, integer=True)
    check_arg(args, "window", 0.0, MAX_DURATION_S, lo_open=True, unit="s")
    check_arg(args, "vertiport_spacing", 0.0, MAX_SIZE_M, unit="m")
    if args.demand is None:
        if Path(args.vertiports).suffix.lower() != ".csv":
            _vertiport_count(args.vertiports)
        _priorities(args.priorities)
    check_arg(args, "margin", 0.0, MAX_MARGIN_M, unit="m")
    check_arg(args, "max_delay", 0.0, MAX_DURATION_S, unit="s")
    check_arg(args, "notify_latency", 0.0, 3600.0, unit="s")
    check_arg(args, "cruise_speed", MIN_CRUISE_SPEED_M_S, 100.0, unit="m/s")
    check_arg(args, "resolution", 0.0, MAX_RESOLUTION_M, unit="m (0: automatic)")
    if args.resolution and args.resolution < MIN_RESOLUTION_M:
        raise InputError(f"--resolution {args.resolution:g}: expected 0 (automatic) or a "
                         f"number of m >= {MIN_RESOLUTION_M:g}")
    check_arg(args, "dt", MIN_DT_S, 1.0, unit="s")
    check_arg(args, "gust", 0.0, 50.0, unit="m/s")
    check_arg(args, "fly_seed", 0, 2**31 - 1, integer=True)
    check_arg(args, "speedup", 0.0, 1e6, lo_open=True)
    check_arg(args, "intents", 0, 1_000_000, integer=True)
    check_arg(args, "port", 0, 65535, integer=True)
    for flag in ("separation", "allowance"):
        vals = parse_numbers(getattr(args, flag), f"--{flag}", "H,V in metres", 2,
                             limit=MAX_SIZE_M)
        if min(vals) < 0:
            raise InputError(f"--{flag} {getattr(args, flag)}: expected H,V >= 0 m")
    if args.out is not None:
        check_output_dir(args.out, "--out")
    for flag in ("write_demand", "png", "html"):
        if getattr(args, flag) is not None:
            check_output_file(getattr(args, flag), "--" + flag.replace("_", "-"),
                              create_parent=True)


def _vertiport_count(text: str) -> int:
    from ..io.limits import MAX_VERTIPORTS

    n: int = check_number(text, "--vertiports", 2, MAX_VERTIPORTS, integer=True,
                          error=lambda _m: InputError(
                              f"--vertiports {shown(text)}: expected a number of vertiports "
                              f"from 2 to {MAX_VERTIPORTS}, or a .csv file"))
    return n


def _write_vertiports(ports: Any, path: Path) -> None:
    import csv

    from ..io.outputs import atomic_open

    with atomic_open(path, "vertiports CSV") as fh:
        w = csv.writer(fh)
        w.writerow(("name", "x", "y", "weight"))
        for v in ports:
            w.writerow((v.name, repr(v.x), repr(v.y), repr(v.weight)))


def format_metrics(m: dict[str, Any]) -> str:
    """Plain-text summary of the traffic metrics."""

    def f(v: Any, unit: str = "", nd: int = 1) -> str:
        if v is None:
            return "n/a"
        if isinstance(v, float):
            return f"{v:.{nd}f}{unit}"
        return f"{v}{unit}"

    rule = (f"regulation {m['regulation']}, margins {m['margin_m']:g}-"
            f"{m['margin_max_m']:g} m" if m.get("regulation") else f"margin {m['margin_m']:g} m")
    lines = [
        f"strategy         {m['strategy']} on {m['world']} (H {m['separation_h_m']:g} m, "
        f"V {m['separation_v_m']:g} m, {rule})",
        f"flights          {m['flights_accepted']}/{m['flights_requested']} accepted, "
        f"{m['flights_rejected']} rejected",
        f"conflicts        {m['conflict_pairs']} pairs, {m['los_events']} LoS events; min "
        f"separation {f(m['min_separation_m'], ' m', 2)}",
    ]
    if "unmanaged_conflict_pairs" in m:
        lines.append(f"unmanaged        {m['unmanaged_conflict_pairs']} pairs, "
                     f"{m['unmanaged_los_events']} events (removed "
                     f"{m['conflict_pairs_removed']} pairs)")
    lines += [
        f"delay            mean {f(m['delay_mean_s'], ' s')}, p95 {f(m['delay_p95_s'], ' s')}, "
        f"max {f(m['delay_max_s'], ' s')}",
        f"extra distance   mean {f(m['extra_distance_mean_m'], ' m')}, "
        f"max {f(m['extra_distance_max_m'], ' m')}",
        f"planning         {f(m['planning_time_s'], ' s', 2)} "
        f"({f(m['planning_time_per_flight_ms'], ' ms', 1)} per flight)",
        f"throughput       {f(m['throughput_per_h'], ' flights/h', 0)}",
    ]
    if "intent_conflict_pairs" in m:
        ip = m["intersecting_intent_pairs"]
        lines.append(f"intents          {m['intent_volumes']} volumes, intersecting pairs: "
                     f"{ip['equal_priority']} of equal priority, {ip['different_priority']} "
                     f"of different; every trajectory inside its intent: "
                     f"{'yes' if m['trajectories_inside_intents'] else 'NO'}; tightness max "
                     f"{f(m['intent_tightness_max'], 'x', 2)}")
    if "envelope" in m:
        e = m["envelope"]
        lines.append(f"robust           envelope {e['horizontal_m']:.2f} m / "
                     f"{e['vertical_m']:.2f} m in {e['wind_m_s']:g} m/s wind: margin "
                     f"{m['margin_m']:.2f} m, planned {m['planning_separation_m'][0]:.1f} m / "
                     f"{m['planning_separation_m'][1]:.1f} m apart, pads held "
                     f"{m['pad_dwell_s']:.1f} s, cruise {e['cruise_speed_m_s']:.2f} m/s")
    if "flights_affected" in m:
        lines.append(
            f"constraints      {m['constraints']} in {m['constraints_file'] or 'the set'}, "
            f"{len(m['publications'])} publications: {m['flights_affected']} flights "
            f"affected, {m['flights_replanned']} replanned, {m['flights_rerouted']} "
            f"re-routed, {m['flights_held']} held, {m['flights_diverted']} diverted, "
            f"{m['flights_landed']} landed, {m['flights_rejected_by_constraint']} rejected, "
            f"{m['flights_unresolved']} unresolved; intrusions "
            f"{m['constraint_intrusions']}; replanning max "
            f"{f(m['replanning_time_max_s'], ' s', 2)} per publication")
    for reason, n in m.get("rejected_reasons", {}).items():
        lines.append(f"rejected         {n} x {reason}")
    if "flown_flights" in m:
        lines += [
            f"flown            {m['flown_landed']}/{m['flown_flights']} landed in "
            f"{f(m['fly_wall_time_s'], ' s', 1)} wall",
            f"flown separation min {f(m['flown_min_separation_m'], ' m', 2)}, "
            f"{m['flown_conflict_pairs']} pairs in LoS, {m['flown_los_events']} events",
            f"flown clearance  min {f(m['flown_min_clearance_m'], ' m', 2)} (margin "
            f"{m['flown_margin_m']:g} m kept: {'yes' if m['flown_margin_kept'] else 'NO'})",
            f"conformance      min {f(100 * (m['conformance_min'] or 0), ' %', 2)}, "
            f"{m['flights_nonconforming']} flights non-conforming (F3548: "
            f"{m['f3548_thresholds']['min_conformance_percent']:g} %, at most "
            f"{m['f3548_thresholds']['max_excursions_per_flight_hour']:g} excursions/h of "
            f"{m['f3548_thresholds']['max_duration_per_excursion_s']:g} s)",
            f"deviation        max {f(m['deviation_max_h_m'], ' m', 2)} horizontal, "
            f"{f(m['deviation_max_v_m'], ' m', 2)} vertical",
        ]
    return "\n".join(lines)
