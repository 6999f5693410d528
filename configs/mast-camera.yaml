# ZeST-Nav profile: the simulated robot's camera on a 0.3 m mast above the default mount, higher than the
# tall grass (0.6 m), so that it sees over the vegetation; with it, grass tops that the camera labels
# passable are no longer taken for occluded solids. Every other key keeps its default.
# Measured in docs/navigation.md ("Session 9") without the uninferred last tier and with the loop's
# occupancy veto at the planning value (0.5), with margins spreading from the hazard shadow's cells,
# which changed later (the last tier on in session 10; navigation.occupancy_lethal 0.4 and
# margins_from_inferred false in session 11) and are kept as measured here so that the figures hold;
# use with --config configs/mast-camera.yaml.
sim:
  camera:
    mount_xyz_m: [0.2, 0.0, 0.75]
navigation:
  occluded_solid_use_labels: true
  occluded_solid_min_top_m: 0.65
  uninferred_after_s: null
  occupancy_lethal: null
  margins_from_inferred: true
