# A chain of 25 followers in the 400 m hall (worlds/hall.yaml), for the long-chain runs of
# docs/chains.md (issue 13): the leader starts at x = -40 heading east with the chain straight
# behind it (37.5 m, back to x = -77.5), and drives hall_100's route at 0.3 m/s for 360 s. The
# whole chain passes the first 1 m lane change (x = -20 to 0) and the head the second (x = 40
# to 60, 2 m).
name: hall_25
world: ../worlds/hall.yaml
seed: 1
duration_s: 360
mode: kinematic
timing: {control_period_s: 0.03, physics_substeps: 8}

leader:
  start: {x: -40.0, y: 0.0, yaw_deg: 0}
  route: [[-20.0, 0.0], [0.0, 1.0], [40.0, 1.0], [60.0, -1.0], [100.0, -1.0], [120.0, 0.0],
          [190.0, 0.0]]

formation:
  followers: 25
  spawn: along_route

controller:
  preset: paper

recovery: align_and_sweep
