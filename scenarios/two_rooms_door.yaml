# The paper's scenario for chains longer than its start has room for (docs/chains.md): the
# leader starts on the route's last leg through the clutter, 5.1 m before the door, heading
# east, drives the paper's route through the door and three quarters of its 3.1 m circle in the
# empty room, and stops at the circle's north-west, 2.5 m from where its chain comes in. (The
# paper's second lap brought it back across the door's way out while the chain's tail was still
# coming through, and the whole formation stood still from 80 s on.) A chain of 10 spawns west
# along y = 0 and bends south along the west wall, and by about 85 s it stands behind its leader.
name: two_rooms_door
world: ../worlds/two_rooms.yaml
seed: 1
duration_s: 100
mode: dynamic
timing: {control_period_s: 0.03, physics_substeps: 8}

leader:
  start: {x: -2.5, y: 0.0, yaw_deg: 0}
  route: [[2.6, 0.0], [4.45, -1.885], [5.198, -2.194], [6.0, -2.3], [6.802, -2.194],
          [7.55, -1.885], [8.192, -1.392], [8.685, -0.75], [8.994, -0.002], [9.1, 0.8],
          [8.994, 1.602], [8.685, 2.35], [8.192, 2.992], [7.55, 3.485], [6.802, 3.794],
          [6.0, 3.9], [5.198, 3.794], [4.45, 3.485], [3.808, 2.992], [3.315, 2.35]]
  v_max: 0.3          # v_L_bar, m/s
  omega_max: 2.0      # omega_L_bar, rad/s

formation:
  followers: 10

controller:
  preset: paper

recovery: align_and_sweep

sensors:
  lidar: {}
  camera: {}
  odometry: {}
