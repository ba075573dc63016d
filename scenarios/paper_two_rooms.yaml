# The paper's experiment (Section IV): the leader drives from a cluttered room through a door
# into a second, empty room and keeps driving there. The follower runs the paper's controller
# with the paper's exact parameters (paper note 17).
name: paper_two_rooms
world: ../worlds/two_rooms.yaml
seed: 1
duration_s: 200
mode: dynamic
timing: {control_period_s: 0.03, physics_substeps: 8}

leader:
  start: {x: -8.5, y: -1.0, yaw_deg: -90}
  # Through the clutter to the door, on into the empty room, then 1.75 laps of
  # a circle of radius 3.1 m centred at (6.0, 0.8), as 15 degree chords. The radius is chosen
  # for chains: in a steady turn of radius R each follower runs inside its leader, at
  # r_k^2 = R^2 - k rho_d^2 (docs/chains.md), so R = 3.1 m holds three followers.
  # Past the clutter the route turns the corner of the desk at (-1.0, 1.3) 0.7 m west and 0.8 m
  # south of it: the follower, cutting the corner, meets the desk, Algorithm 1 stops it and
  # turns it away, and the leader leaves its field of view for seconds (paper note 61).
  route: [[-8.5, -4.0], [-5.0, -4.0], [-5.0, 3.5], [-1.7, 3.5], [-1.7, 0.5], [0.9, 0.5],
          [1.4, 0.0], [2.6, 0.0],
          [4.45, -1.885], [5.198, -2.194], [6.0, -2.3], [6.802, -2.194], [7.55, -1.885],
          [8.192, -1.392], [8.685, -0.75], [8.994, -0.002], [9.1, 0.8], [8.994, 1.602],
          [8.685, 2.35], [8.192, 2.992], [7.55, 3.485], [6.802, 3.794], [6.0, 3.9],
          [5.198, 3.794], [4.45, 3.485], [3.808, 2.992], [3.315, 2.35], [3.006, 1.602],
          [2.9, 0.8], [3.006, -0.002], [3.315, -0.75], [3.808, -1.392], [4.45, -1.885],
          [5.198, -2.194], [6.0, -2.3], [6.802, -2.194], [7.55, -1.885], [8.192, -1.392],
          [8.685, -0.75], [8.994, -0.002], [9.1, 0.8], [8.994, 1.602], [8.685, 2.35],
          [8.192, 2.992], [7.55, 3.485], [6.802, 3.794], [6.0, 3.9], [5.198, 3.794],
          [4.45, 3.485], [3.808, 2.992], [3.315, 2.35]]
  v_max: 0.3          # v_L_bar, m/s
  omega_max: 2.0      # omega_L_bar, rad/s

formation:
  followers: 1

controller:
  preset: paper

# The paper's loss: every missed frame (paper notes 16, 60).
follower: {loss_debounce: 1}

recovery: align_and_sweep

sensors:
  lidar: {}
  camera: {}
  odometry: {}
