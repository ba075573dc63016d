# issue 13's chain matrix (docs/chains.md): 25 followers in the 400 m hall under law (9) in
# dynamic mode, seeds 1-6, the defaults.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_hall_25_dynamic_paper.yaml --workers 2 --out sweeps/chains_hall_25_dynamic_paper
name: chains_hall_25_dynamic_paper
base: ../hall_25.yaml
seeds: 6
seed_base: 1
overrides:
  mode: dynamic
  controller.tracking: paper
grid:
  formation.followers: [25]
