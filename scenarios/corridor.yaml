# A 2.2 m wide staircase corridor with four 90-degree corners: followers cut every corner, so
# obstacle avoidance and leader-loss recovery engage at each one.
name: corridor
world: ../worlds/corridor.yaml
seed: 1
duration_s: 110
mode: dynamic
leader:
  start: {x: -6.0, y: -6.0, yaw_deg: 0}
  route: [[-4.0, -6.0], [-4.0, 0.0], [4.0, 0.0], [4.0, 6.0], [12.5, 6.0]]
formation:
  followers: 3
controller:
  preset: paper
