# issue 13's check of every shipped scenario (docs/chains.md): scenarios/open_square.yaml as shipped (its
# own followers, start, spawn and length), both modes, both tracking laws, seeds 1-6, the
# defaults (collision monitor on).
#   nice -n 5 snakeform sweep scenarios/sweeps/shipped_open_square.yaml --workers 2 --out sweeps/shipped_open_square
name: shipped_open_square
base: ../open_square.yaml
seeds: 6
seed_base: 1
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
