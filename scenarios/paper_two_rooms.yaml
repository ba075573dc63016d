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
  route: [[-8.5, -4.0], [-5.0, -4.0], [-5.0, 3.5], [-2.5, 3.5], [-2.5, 0.0],
          [7.5, 0.0], [7.5, 4.0], [4.0, 4.0], [4.0, -4.0], [7.5, -4.0], [7.5, 0.0]]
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
