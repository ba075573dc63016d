# issue 13's chain matrix (docs/chains.md): 25 followers in the 400 m hall, seeds 1-6, the
# defaults: trail tracking in both modes, law (9) in kinematic mode (its dynamic runs are
# chains_hall_25_dynamic_paper.yaml).
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_hall_25.yaml --workers 2 --out sweeps/chains_hall_25
name: chains_hall_25
base: ../hall_25.yaml
seeds: 6
seed_base: 1
grid:
  run:
    kinematic_paper: {mode: kinematic, controller.tracking: paper}
    kinematic_trail: {mode: kinematic, controller.tracking: trail}
    dynamic_trail: {mode: dynamic, controller.tracking: trail}
