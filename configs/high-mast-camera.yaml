# ZeST-Nav profile: the simulated robot's camera on a 1.2 m mast, twice the tall grass's height (0.6 m),
# pitched 0.5 rad down (the default mount is 0.45 m, 0.35 rad). From a camera at height h the ground
# behind a grass edge d away is hidden for d * 0.6 / (h - 0.6): 4 d on session 9's 0.75 m mast
# (configs/mast-camera.yaml), d here, and the default camera, below the grass, sees nothing behind it.
# Grass tops that the camera labels passable are not taken for occluded solids. Every other key keeps
# its default. Measured in docs/navigation.md ("Session 30"): outdoors 37/60 with no hazard entry (the
# default camera: 37/60 with 12), the failures all timeouts; ZeST's whole Table I 205/240 (the default
# camera: 214/240); use with --config configs/high-mast-camera.yaml.
sim:
  camera:
    mount_xyz_m: [0.2, 0.0, 1.2]
    mount_rpy_rad: [0.0, 0.5, 0.0]
navigation:
  occluded_solid_use_labels: true
  occluded_solid_min_top_m: 0.65
