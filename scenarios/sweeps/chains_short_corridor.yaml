# issue 13's chain matrix (docs/chains.md): 2, 3 and 5 followers in the corridor from its
# shipped start, kinematic, both tracking laws, seeds 1-3, the defaults, spawned along_route.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_short_corridor.yaml --workers 2 --out sweeps/chains_short_corridor
name: chains_short_corridor
base: ../corridor.yaml
seeds: 3
seed_base: 1
overrides:
  mode: kinematic
  formation.spawn: along_route
grid:
  formation.followers: [2, 3, 5]
  controller.tracking: [paper, trail]
