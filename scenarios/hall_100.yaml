# A chain of 100 followers down the 400 m hall (worlds/hall.yaml), for scale (issue 12): the
# leader starts at x = -40 heading east with the chain straight behind it (150 m, back to
# x = -190), and drives 230 m along the clear lane with three gentle lane changes (1 m, 2 m,
# 1 m), at 0.3 m/s.
# Kinematic: the chain's length, not its physics, is what this scenario exercises.
name: hall_100
world: ../worlds/hall.yaml
seed: 1
duration_s: 780
mode: kinematic
timing: {control_period_s: 0.03, physics_substeps: 8}

leader:
  start: {x: -40.0, y: 0.0, yaw_deg: 0}
  route: [[-20.0, 0.0], [0.0, 1.0], [40.0, 1.0], [60.0, -1.0], [100.0, -1.0], [120.0, 0.0],
          [190.0, 0.0]]

formation:
  followers: 100

controller:
  preset: paper

recovery: align_and_sweep
