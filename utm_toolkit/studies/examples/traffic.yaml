# A traffic study: the classic capacity curve. Every strategy plans the same generated
# demand (vertiports placed with `seed`, departures drawn with seed + run) for every demand
# level, separation and margin of the grid.
#   utm sweep traffic.yaml --out results/capacity
study: capacity-city
kind: traffic
worlds: [city:1:1000]
strategies:
  - none
  - layers
  - {name: deconflict, options: {hover: true}}
grid:
  flights: [25, 50, 100, 200]       # demand levels: flights per window
  separation: [[30, 10], [50, 15]]  # H, V (m)
  margin_m: [2]
demand:
  window_s: 900
  vertiports: 20                    # placed on free ground, or a CSV name,x,y[,weight]
  vertiport_spacing_m: 60
  arrivals: uniform                 # or poisson
  priorities: {0: 0.8, 1: 0.15, 2: 0.05}
runs: 3
seed: 0
max_delay_s: 600
vehicle: ardrone2
