# issue 13's check of every shipped scenario (docs/chains.md): scenarios/paper_two_rooms.yaml as shipped (its
# own followers, start, spawn and length), both modes, both tracking laws, seeds 1-6, the
# defaults (collision monitor on).
#   nice -n 5 snakeform sweep scenarios/sweeps/shipped_paper_two_rooms.yaml --workers 2 --out sweeps/shipped_paper_two_rooms
name: shipped_paper_two_rooms
base: ../paper_two_rooms.yaml
seeds: 6
seed_base: 1
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
