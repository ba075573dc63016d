# issue 13's chain matrix (docs/chains.md): ten followers in the forest, both modes, both tracking laws, seeds 1-6, the defaults, spawned along_route on a path west then south through the clear start area.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_forest.yaml --workers 2 --out sweeps/chains_forest
name: chains_forest
base: ../forest.yaml
seeds: 6
seed_base: 1
overrides:
  formation.followers: 10
  formation.spawn: along_route
  formation.spawn_path: [[-14.0, 0.0], [-14.0, -12.0]]
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
