# issue 13's chain matrix (docs/chains.md): chains_corridor.yaml's kinematic runs with the collision
# monitor off (safety: off), seeds 1-3, the loss-handling fixes on.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_monitor_off_corridor.yaml --workers 2 --out sweeps/chains_monitor_off_corridor
name: chains_monitor_off_corridor
base: ../corridor.yaml
seeds: 3
seed_base: 1
overrides:
  mode: kinematic
  safety: false
  formation.followers: 10
  formation.spawn: along_route
grid:
  controller.tracking: [paper, trail]
