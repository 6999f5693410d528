# Robot profile for the oracle's prompt: a small, light skid-steer field robot like the
# paper's TerraSentia (EarthSense). Values in reference_terrains are traversability in [0, 1]:
# 1 = effortless (flat pavement), 0 = impassable (walls, trunks, deep water).
name: TerraSentia
description: a small, lightweight four-wheel skid-steer field robot used for under-canopy crop scouting
size:
  length_m: 0.54
  width_m: 0.35
  height_m: 0.35
  mass_kg: 14.5
ground_clearance_m: 0.06
mobility:
  drive: skid-steer
  max_step_m: 0.05
  max_slope_deg: 20.0
  max_speed_mps: 1.0
  notes: small wheels; it gets stuck in deep mud, dense tall vegetation and water, and cannot climb curbs
reference_terrains:
  - {name: flat pavement, value: 1.0, note: "asphalt, concrete, indoor floor"}
  - {name: dirt path, value: 0.9, note: "packed, dry"}
  - {name: short grass, value: 0.8, note: "mowed lawn"}
  - {name: gravel, value: 0.7, note: "small loose stones"}
  - {name: leaves and forest floor, value: 0.6, note: "thin litter over soil, small twigs"}
  - {name: tall grass, value: 0.4, note: "dense vegetation above the robot's clearance"}
  - {name: mud, value: 0.2, note: "wet, soft soil where wheels sink"}
  - {name: bushes, value: 0.1, note: "dense shrubs"}
  - {name: water, value: 0.0, note: "puddles deeper than the clearance, ponds"}
  - {name: obstacle, value: 0.0, note: "walls, tree trunks, rocks, furniture, people, sky"}
