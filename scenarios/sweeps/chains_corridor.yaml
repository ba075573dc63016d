# issue 13's chain matrix (docs/chains.md): ten followers in the corridor from its shipped start (its dead end holds twelve), both modes, both tracking laws, seeds 1-6, the defaults, spawned along_route.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_corridor.yaml --workers 2 --out sweeps/chains_corridor
name: chains_corridor
base: ../corridor.yaml
seeds: 6
seed_base: 1
overrides:
  formation.followers: 10
  formation.spawn: along_route
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
