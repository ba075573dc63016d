# issue 13's check of every shipped scenario (docs/chains.md): scenarios/corridor.yaml as shipped (its
# own followers, start, spawn and length), both modes, both tracking laws, seeds 1-6, the
# defaults (collision monitor on).
#   nice -n 5 snakeform sweep scenarios/sweeps/shipped_corridor.yaml --workers 2 --out sweeps/shipped_corridor
name: shipped_corridor
base: ../corridor.yaml
seeds: 6
seed_base: 1
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
