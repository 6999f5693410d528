# ZeST-Nav profile: configs/high-mast-camera.yaml (the simulated camera on a 1.2 m mast, twice the tall
# grass's height, pitched 0.5 rad down; grass tops labelled passable are not taken for occluded solids) with
# a faster speed factor on labelled ground, f(n) = clip(1 - exp((n0 - n) W2), 0, 1) with W2 = 1.0 and
# n0 = -0.5 (the default W2 = 0.5, n0 = -1): f(0) stays 0.39 on unlabelled ground, one answer gives 0.78
# instead of 0.63, two 0.92 instead of 0.78. Below the grass the default camera cannot see the ground a
# faster robot reaches sooner (session 26: the same speed factor, more hazard entries); from the mast it can.
# And the escape manoeuvre for vetoed stalls (navigation.escape_after_s: 8), and (session 32) the hazard
# shadow by the nearest labelled ground (hazard_shadow_nearest) with the shortcut through what the shadow
# guessed (unshadowed_shortcut_ratio: 1.3), which open the ford the shadow and hole filling closed. Every
# other key keeps its default. Measured with every method in session 33 (the MPPI kernel without fast-math;
# docs/navigation.md, "Session 33"): ZeST's Table I 227/240 (outdoor 50/60, indoor 59/60, mud_trap 59/60,
# grass_passage 59/60, no collision) against the default's 212/240; geometric 68/240 (0/60 on both traps),
# CoNVOI-style 9/240, ground truth 239/240. Session 32 (the fast-math kernel): 229/240; 221/240 without the
# session 32 keys ("Session 31"), 216/240 without the escape either.
# Session 35 made the two session 32 keys the defaults (they stay listed here) and stopped the unshadowed
# shortcut from planning again on the strict grid when the shadow lent nothing; re-measured then (ZeST only):
# 228/240 (outdoor 51/60, indoor 60/60, mud_trap 59/60, grass_passage 58/60, no collision), against the
# default camera's 218/240 (docs/navigation-bench-session35-high-mast-fast-seed{0,1,2}.json).
# Session 37 made relaxed_shortcut_ratio 1.3 and hazard_prior_m 2.5 the defaults; the profile keeps both off: with
# them, outdoors 47/60 against 51/60 (session 38, docs/navigation-sweeps-session38-high-mast-fast-with-session37-*).
# Session 39 made no_path_clock_progress and the speck rule (margin_source_support 0.5, flat only, 0.3 m clearance)
# the defaults; the profile keeps them off (not measured with it).
# Use with --config configs/high-mast-fast.yaml.
sim:
  camera:
    mount_xyz_m: [0.2, 0.0, 1.2]
    mount_rpy_rad: [0.0, 0.5, 0.0]
navigation:
  occluded_solid_use_labels: true
  occluded_solid_min_top_m: 0.65
  escape_after_s: 8.0
  hazard_shadow_nearest: true
  unshadowed_shortcut_ratio: 1.3
  relaxed_shortcut_ratio: 0.0
  hazard_prior_m: 0.0
  no_path_clock_progress: false
  margin_source_support: 0.0
control:
  w2: 1.0
  n0: -0.5
