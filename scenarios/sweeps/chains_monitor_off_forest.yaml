# issue 13's chain matrix (docs/chains.md): chains_forest.yaml's kinematic runs with the collision
# monitor off (safety: off), seeds 1-3, the loss-handling fixes on.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_monitor_off_forest.yaml --workers 2 --out sweeps/chains_monitor_off_forest
name: chains_monitor_off_forest
base: ../forest.yaml
seeds: 3
seed_base: 1
overrides:
  mode: kinematic
  safety: false
  formation.followers: 10
  formation.spawn: along_route
  formation.spawn_path: [[-14.0, 0.0], [-14.0, -12.0]]
grid:
  controller.tracking: [paper, trail]
