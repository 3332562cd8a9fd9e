# A planner study: every planner on the same random ground pairs of each world, for every
# combination of the grid's margins and airspaces; run r of every planner uses seed seed + r.
#   utm sweep planners.yaml --out results/planners [--workers 2] [--resume]
# Every planner here comes with `pip install utm-toolkit`; Theta* is a plugin: install it
# (`pip install plugins/utm-thetastar` from the source tree) and uncomment its line.
study: planners-city
kind: planners
description: grid A* against an OMPL planner on a generated city
worlds:
  - city:7:300                      # any world source `utm plan --world` takes
  # - {source: helsinki, name: hki}  # with load options: levels, bbox, resolution_m, ...
planners:
  - astar3d
  - {name: astar2d, options: {heuristic: manhattan}}
  # - thetastar                     # the plugin in plugins/utm-thetastar
  - {name: rrtconnect, options: {}}
grid:
  margin_m: [0, 2]
  airspace: [levels, "band:40,100"]
  regulation: [null]                # profile names (`utm regulations`) or files
pairs: 10                           # random valid pairs per cell (or pairs_file: FILE)
runs: 2
seed: 0
time_budget_s: 5
smooth: true
batch: auto                         # runs per task; auto: about 8 tasks per worker
