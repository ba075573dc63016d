# The paper's experiment (Section IV): the leader drives from a cluttered room through a door
# into a second, empty room and keeps driving there. The follower runs the paper's controller
# with the paper's exact parameters (ERRATA, last section).
name: paper_two_rooms
world: ../worlds/two_rooms.yaml
seed: 1
duration_s: 180
mode: dynamic
timing: {control_period_s: 0.03, physics_substeps: 8}

leader:
  start: {x: -8.5, y: -1.0, yaw_deg: -90}
  # Through the clutter to the door (docs/worlds.md), straight on into the empty room, then
  # one and a half laps of a 2.2 m radius circle centred at (6.2, 2.2), as 15 degree chords.
  route: [[-8.5, -4.0], [-5.0, -4.0], [-5.0, 3.5], [-2.5, 3.5], [-2.5, 0.0], [6.2, 0.0],
          [6.769, 0.075], [7.3, 0.295], [7.756, 0.644], [8.105, 1.1], [8.325, 1.631],
          [8.4, 2.2], [8.325, 2.769], [8.105, 3.3], [7.756, 3.756], [7.3, 4.105],
          [6.769, 4.325], [6.2, 4.4], [5.631, 4.325], [5.1, 4.105], [4.644, 3.756],
          [4.295, 3.3], [4.075, 2.769], [4.0, 2.2], [4.075, 1.631], [4.295, 1.1],
          [4.644, 0.644], [5.1, 0.295], [5.631, 0.075], [6.2, 0.0], [6.769, 0.075],
          [7.3, 0.295], [7.756, 0.644], [8.105, 1.1], [8.325, 1.631], [8.4, 2.2],
          [8.325, 2.769], [8.105, 3.3], [7.756, 3.756], [7.3, 4.105], [6.769, 4.325],
          [6.2, 4.4]]
  v_max: 0.3          # v_L_bar, m/s
  omega_max: 2.0      # omega_L_bar, rad/s

formation:
  followers: 1

controller:
  preset: paper

recovery: align_and_sweep

sensors:
  lidar: {}
  camera: {}
  odometry: {}
