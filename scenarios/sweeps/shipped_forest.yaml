# issue 13's check of every shipped scenario (docs/chains.md): scenarios/forest.yaml as shipped (its
# own followers, start, spawn and length), both modes, both tracking laws, seeds 1-6, the
# defaults (collision monitor on).
#   nice -n 5 snakeform sweep scenarios/sweeps/shipped_forest.yaml --workers 2 --out sweeps/shipped_forest
name: shipped_forest
base: ../forest.yaml
seeds: 6
seed_base: 1
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
