# Seeded random clutter (worlds/forest.yaml: seed 7, density 0.12 per square metre).
name: forest
world: ../worlds/forest.yaml
seed: 1
duration_s: 80
mode: dynamic
leader:
  start: {x: -8.0, y: 0.0, yaw_deg: 0}
  route: [[3.3, 1.5], [7.1, 0.3], [10.0, 0.2], [11.6, 0.6], [14.2, 0.1]]
formation:
  followers: 3
controller:
  preset: paper
