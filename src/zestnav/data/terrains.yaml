# ZeST-Nav simulator terrain classes (see docs/sim.md).
# Each class: id (1..255, 0 is reserved for sky/none), name, color [R, G, B] 0..255,
# texture {amplitude: relative brightness noise 0..1, scale_m: feature size, metres},
# height_m (column height above the ground plane), traversability {mean, std} in [0, 1],
# speed_factor (0..1, multiplies the commanded speed), hazard (stuck on entry), solid (collision).
version: 1
classes:
  - {id: 1, name: pavement, color: [128, 128, 124], texture: {amplitude: 0.10, scale_m: 0.15},
     height_m: 0.0, traversability: {mean: 0.95, std: 0.03}, speed_factor: 1.0, hazard: false, solid: false}
  - {id: 2, name: floor, color: [176, 160, 136], texture: {amplitude: 0.06, scale_m: 0.40},
     height_m: 0.0, traversability: {mean: 0.95, std: 0.03}, speed_factor: 1.0, hazard: false, solid: false}
  - {id: 3, name: short_grass, color: [84, 140, 60], texture: {amplitude: 0.25, scale_m: 0.08},
     height_m: 0.0, traversability: {mean: 0.85, std: 0.05}, speed_factor: 0.9, hazard: false, solid: false}
  - {id: 4, name: tall_grass, color: [150, 170, 70], texture: {amplitude: 0.35, scale_m: 0.05},
     height_m: 0.6, traversability: {mean: 0.6, std: 0.1}, speed_factor: 0.5, hazard: false, solid: false}
  - {id: 5, name: gravel, color: [150, 140, 125], texture: {amplitude: 0.30, scale_m: 0.03},
     height_m: 0.0, traversability: {mean: 0.75, std: 0.07}, speed_factor: 0.8, hazard: false, solid: false}
  - {id: 6, name: mud, color: [96, 72, 48], texture: {amplitude: 0.20, scale_m: 0.30},
     height_m: 0.0, traversability: {mean: 0.05, std: 0.03}, speed_factor: 0.2, hazard: true, solid: false}
  - {id: 7, name: water, color: [60, 95, 140], texture: {amplitude: 0.12, scale_m: 0.50},
     height_m: 0.0, traversability: {mean: 0.03, std: 0.02}, speed_factor: 0.1, hazard: true, solid: false}
  - {id: 8, name: rock, color: [110, 108, 104], texture: {amplitude: 0.25, scale_m: 0.12},
     height_m: 0.7, traversability: {mean: 0.05, std: 0.03}, speed_factor: 0.0, hazard: false, solid: true}
  - {id: 9, name: tree_trunk, color: [90, 62, 40], texture: {amplitude: 0.30, scale_m: 0.04},
     height_m: 3.0, traversability: {mean: 0.0, std: 0.02}, speed_factor: 0.0, hazard: false, solid: true}
  - {id: 10, name: wall, color: [200, 200, 195], texture: {amplitude: 0.04, scale_m: 0.50},
     height_m: 2.0, traversability: {mean: 0.0, std: 0.02}, speed_factor: 0.0, hazard: false, solid: true}
  - {id: 11, name: boxes, color: [170, 120, 60], texture: {amplitude: 0.15, scale_m: 0.20},
     height_m: 0.6, traversability: {mean: 0.05, std: 0.03}, speed_factor: 0.0, hazard: false, solid: true}
