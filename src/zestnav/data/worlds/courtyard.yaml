# An example hand-drawn world (see docs/sim.md, "World files"). Open courtyard.png in any
# paint program: every pixel is 5 cm, north (largest y) is up, and each colour below is
# one terrain class of zestnav/data/terrains.yaml.
version: 1
name: courtyard
resolution_m: 0.05
origin_xy: [0.0, 0.0]            # map-frame corner of the PNG's bottom-left pixel
start: [1.0, 1.0, 0.0]           # x, y, psi
goal: [11.0, 7.0, 0.5]           # x, y, radius_m
class_map: courtyard.png
legend:
  "#80807c": pavement
  "#548c3c": short_grass
  "#96aa46": tall_grass
  "#968c7d": gravel
  "#604830": mud
  "#6e6c68": rock
  "#5a3e28": tree_trunk
  "#c8c8c3": wall
  "#aa783c": boxes
terrain_overrides:
  tall_grass: {speed_factor: 0.45}
meta: {author: ZeST-Nav, description: "walled courtyard; a mud puddle on the diagonal shortcut"}
