"""Theta* (plugin) against the grid A* on the paper's map stack, through the compare API:
median planning time and route length, and ratios to astar3d, measured in one run."""

from __future__ import annotations


def run(quick: bool = False) -> str:
    """Plan random valid ground pairs on the paper's maps with each planner; return a table."""
    from utm_toolkit.compare import compare, random_pairs, scenarios_from_pairs
    from utm_toolkit.geometry.occupancy import load_grid
    from utm_toolkit.paper import paper_maps_dir
    from utm_toolkit.planners.registry import available

    grid = load_grid(paper_maps_dir())
    n = 4 if quick else 20
    pairs = random_pairs(grid, n, seed=11, margin_m=2.0)
    scenarios = scenarios_from_pairs(pairs, grid=grid, margin_m=2.0)
    planners: list = ["astar3d", "astar2d", ("astar3d", {"reduce": 5})]
    have = available()
    for name in ("thetastar", "lazythetastar"):
        if name in have:
            planners += [name, (name, {"reduce": 5})]
    res = compare(scenarios, planners, runs=1, seed=0)
    s = res.summary().set_index("config")
    ref_t = s.loc["astar3d", "time_median_ms"]
    ref_l = s.loc["astar3d", "length_median_m"]
    lines = [f"paper maps 7x200x200 @ 1 m, {n} random ground pairs, margin 2 m",
             f"{'planner':<28} {'ok':>4} {'time ms':>9} {'x astar3d':>9} {'length m':>9} "
             f"{'x astar3d':>9}"]
    for cfg, r in s.iterrows():
        lines.append(f"{cfg:<28} {int(r.solved):>4d} {r.time_median_ms:>9.2f} "
                     f"{r.time_median_ms / ref_t:>9.1f} {r.length_median_m:>9.1f} "
                     f"{r.length_median_m / ref_l:>9.3f}")
    return "\n".join(lines)
