# Airspace structures against free airspace (issue 24): the same generated demand flown
# unmanaged (none), with heading-allocated levels (layers), strategically deconflicted in
# free airspace (deconflict), and on fixed air routes (corridors: the street network of the
# Helsinki extract, a grid of lanes over the generated city, both generated for the world
# and certified against the margin), for every demand level.
#   utm sweep structures.yaml --out results/structures
# The capacity plot (conflicts, delay, rejected share against demand) shows where each
# structure stops absorbing demand; metrics.json of every run holds the corridors'
# per-edge peak occupancy against capacity.
study: structures
kind: traffic
worlds: [helsinki, city:1:1000]
strategies:
  - none
  - layers
  - deconflict
  - {name: corridors, options: {network: auto}}
grid:
  flights: [50, 100, 200, 300, 400]   # demand levels: flights per 15 min window
  separation: [[30, 10]]              # H, V (m)
  margin_m: [2]
demand:
  window_s: 900
  vertiports: 40
  vertiport_spacing_m: 60
  arrivals: uniform
  priorities: {0: 0.8, 1: 0.15, 2: 0.05}
runs: 2
seed: 0
max_delay_s: 600
vehicle: ardrone2
