# issue 13's chain matrix (docs/chains.md): ten followers in the warehouse, both modes, both tracking laws, seeds 1-6, the defaults (collision monitor on, the loss-handling fixes on), spawned along_route.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_warehouse.yaml --workers 2 --out sweeps/chains_warehouse
name: chains_warehouse
base: ../warehouse.yaml
seeds: 6
seed_base: 1
overrides:
  formation.followers: 10
  formation.spawn: along_route
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
