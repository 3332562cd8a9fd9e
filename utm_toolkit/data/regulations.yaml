# Minimum distances between UAS and geofence elements: the paper's Tables 1-3
# (utm_toolkit/data/paper/regulations.md). One profile per country (Brazil by altitude band).
#
# Each rule: `element` (the published text), `kinds` (the element tags a World's buildings
# carry), optional `altitude` band [from, to] with units (default: the whole 0-400 ft range),
# and either `distance` (published value + unit; `distance_m` is the same in metres and is
# checked on load) or `no_fly: true` ("no-fly zone": the element may not be overflown).
# A user file in this format can be passed wherever a profile name is accepted.
format: utm-regulations/1
ceiling: {value: 400, unit: ft}
profiles:
  brazil:
    title: Brazil (DECEA ICA 100-40)
    region: South America
    rules:
      - {element: "people not involved in the operation, buildings, properties, structures and animals", kinds: [person, building, property, structure, animal], altitude: {from: 0, to: 400, unit: ft}, distance: {value: 30, unit: m}, distance_m: 30}
      - {element: "above crowds and populated areas", kinds: [crowd, populated_area], altitude: {from: 0, to: 400, unit: ft}, no_fly: true}
      - {element: "registered aerodromes, operating on approach/take-off zones", kinds: [aerodrome_approach], altitude: {from: 0, to: 131, unit: ft}, distance: {value: 5.6, unit: km}, distance_m: 5600}
      - {element: "registered aerodromes, operating outside approach/take-off zones", kinds: [aerodrome], altitude: {from: 0, to: 131, unit: ft}, distance: {value: 1.9, unit: km}, distance_m: 1900}
      - {element: "registered helipads with a height of up to 60 m", kinds: [helipad], altitude: {from: 0, to: 131, unit: ft}, distance: {value: 2, unit: km}, distance_m: 2000}
      - {element: "registered helipads with a height above 60 m", kinds: [helipad_elevated], altitude: {from: 0, to: 131, unit: ft}, distance: {value: 600, unit: m}, distance_m: 600}
      - {element: "agricultural aviation areas", kinds: [agricultural_area], altitude: {from: 0, to: 131, unit: ft}, distance: {value: 2, unit: km}, distance_m: 2000}
      - {element: "registered aerodromes", kinds: [aerodrome, aerodrome_approach], altitude: {from: 131, to: 400, unit: ft}, distance: {value: 9.3, unit: km}, distance_m: 9300}
      - {element: "registered helipads", kinds: [helipad, helipad_elevated], altitude: {from: 131, to: 400, unit: ft}, distance: {value: 3, unit: km}, distance_m: 3000}
      - {element: "agricultural aviation areas", kinds: [agricultural_area], altitude: {from: 131, to: 400, unit: ft}, distance: {value: 2, unit: km}, distance_m: 2000}
  australia:
    title: Australia
    region: Asia and Oceania
    rules:
      - {element: "person not directly associated with the operation", kinds: [person], distance: {value: 30, unit: m}, distance_m: 30}
  china:
    title: China
    region: Asia and Oceania
    rules:
      - {element: "national boundary lines, radio observations", kinds: [national_boundary, radio_observation], distance: {value: 5, unit: km}, distance_m: 5000}
      - {element: "landing points for manned aircraft, borderlines, satellite earth stations", kinds: [aerodrome, aerodrome_approach, helipad, helipad_elevated, borderline, satellite_station], distance: {value: 2, unit: km}, distance_m: 2000}
      - {element: "military reservation, thunderhead, buildings, tall towers, power grids, wind power", kinds: [military, thunderhead, building, tower, power_grid, wind_power], distance: {value: 1, unit: km}, distance_m: 1000}
      - {element: "high-speed railway", kinds: [high_speed_railway], distance: {value: 500, unit: m}, distance_m: 500}
      - {element: "warehouses with inflammable and explosive objects, petrol stations, electric power facilities, mountains", kinds: [explosives_warehouse, petrol_station, power_facility, mountain], distance: {value: 200, unit: m}, distance_m: 200}
  japan:
    title: Japan
    region: Asia and Oceania
    rules:
      - {element: "people and properties", kinds: [person, property, building, structure], distance: {value: 30, unit: m}, distance_m: 30}
      - {element: "over event sites with groups of people", kinds: [event_site, crowd], no_fly: true}
  uae:
    title: United Arab Emirates
    region: Asia and Oceania
    rules:
      - {element: "airports, heliports, airfields and controlled airspace", kinds: [aerodrome, aerodrome_approach, helipad, helipad_elevated, controlled_airspace], distance: {value: 5, unit: km}, distance_m: 5000}
      - {element: "crowds, public and private properties", kinds: [crowd, property, building, structure], distance: {value: 150, unit: m}, distance_m: 150}
  belgium:
    title: Belgium
    region: Europe
    rules:
      - {element: "airports", kinds: [aerodrome, aerodrome_approach], distance: {value: 2778, unit: m}, distance_m: 2778}
      - {element: "heliports", kinds: [helipad, helipad_elevated], distance: {value: 926, unit: m}, distance_m: 926}
      - {element: "buildings, people, animals", kinds: [building, person, animal], distance: {value: 50, unit: m}, distance_m: 50}
  czech_republic:
    title: Czech Republic
    region: Europe
    rules:
      - {element: "congested area", kinds: [congested_area], distance: {value: 150, unit: m}, distance_m: 150}
      - {element: "person not directly associated with the operation", kinds: [person], distance: {value: 100, unit: m}, distance_m: 100}
  croatia:
    title: Croatia
    region: Europe
    rules:
      - {element: "airport and approach/departure zone", kinds: [aerodrome, aerodrome_approach], distance: {value: 3, unit: km}, distance_m: 3000}
      - {element: "group of people", kinds: [crowd], distance: {value: 150, unit: m}, distance_m: 150}
      - {element: "people and structures", kinds: [person, structure, building], distance: {value: 30, unit: m}, distance_m: 30}
  germany:
    title: Germany
    region: Europe
    rules:
      - {element: "airports", kinds: [aerodrome, aerodrome_approach], distance: {value: 1.5, unit: km}, distance_m: 1500}
      - {element: "above people, accident and disaster areas, prisons, military installations, industrial areas and power stations", kinds: [person, crowd, accident_area, prison, military, industrial_area, power_station], no_fly: true}
  ireland:
    title: Ireland
    region: Europe
    rules:
      - {element: "airports", kinds: [aerodrome, aerodrome_approach], distance: {value: 8, unit: km}, distance_m: 8000}
      - {element: "aircraft in flight", kinds: [aircraft], distance: {value: 2, unit: km}, distance_m: 2000}
      - {element: "people, vessel, vehicle and structures", kinds: [person, vessel, vehicle, structure, building], distance: {value: 150, unit: m}, distance_m: 150}
  italy:
    title: Italy
    region: Europe
    rules:
      - {element: "airports", kinds: [aerodrome, aerodrome_approach], distance: {value: 5, unit: km}, distance_m: 5000}
      - {element: "congested areas", kinds: [congested_area], distance: {value: 150, unit: m}, distance_m: 150}
      - {element: "people and properties", kinds: [person, property, building, structure], distance: {value: 50, unit: m}, distance_m: 50}
  poland:
    title: Poland
    region: Europe
    rules:
      - {element: "airports", kinds: [aerodrome, aerodrome_approach], distance: {value: 5, unit: km}, distance_m: 5000}
  slovenia:
    title: Slovenia
    region: Europe
    rules:
      - {element: "crowds", kinds: [crowd], distance: {value: 300, unit: m}, distance_m: 300}
      - {element: "powerlines, roads, railways, etc.", kinds: [powerline, road, railway], distance: {value: 50, unit: m}, distance_m: 50}
  spain:
    title: Spain
    region: Europe
    rules:
      - {element: "airports", kinds: [aerodrome, aerodrome_approach], distance: {value: 8, unit: km}, distance_m: 8000}
  sweden:
    title: Sweden
    region: Europe
    rules:
      - {element: "people, animals and properties", kinds: [person, animal, property, building, structure], distance: {value: 50, unit: m}, distance_m: 50}
  switzerland:
    title: Switzerland
    region: Europe
    rules:
      - {element: "airfields", kinds: [aerodrome, aerodrome_approach], distance: {value: 5, unit: km}, distance_m: 5000}
      - {element: "crowds", kinds: [crowd], distance: {value: 100, unit: m}, distance_m: 100}
  uk:
    title: United Kingdom
    region: Europe
    rules:
      - {element: "congested area", kinds: [congested_area], distance: {value: 150, unit: m}, distance_m: 150}
      - {element: "person, object, vehicle", kinds: [person, structure, building, vehicle], distance: {value: 50, unit: m}, distance_m: 50}
