# An empty floor: steady-state tracking around a 16 x 16 m square.
name: open_square
world: ../worlds/open.yaml
seed: 1
duration_s: 120
mode: kinematic
leader:
  start: {x: -8.0, y: -8.0, yaw_deg: 0}
  route: [[8.0, -8.0], [8.0, 8.0], [-8.0, 8.0], [-8.0, -8.0]]
formation:
  followers: 2
controller:
  preset: paper
