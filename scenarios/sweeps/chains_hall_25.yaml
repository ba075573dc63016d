# issue 13's chain matrix (docs/chains.md): 25 followers in the 400 m hall, both modes, both tracking laws, seeds 1-6, the defaults.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_hall_25.yaml --workers 2 --out sweeps/chains_hall_25
name: chains_hall_25
base: ../hall_25.yaml
seeds: 6
seed_base: 1
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
