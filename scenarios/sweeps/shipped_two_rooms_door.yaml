# issue 13's check of every shipped scenario (docs/chains.md): scenarios/two_rooms_door.yaml as shipped (its
# own followers, start, spawn and length), both modes, both tracking laws, seeds 1-6, the
# defaults (collision monitor on).
#   nice -n 5 snakeform sweep scenarios/sweeps/shipped_two_rooms_door.yaml --workers 2 --out sweeps/shipped_two_rooms_door
name: shipped_two_rooms_door
base: ../two_rooms_door.yaml
seeds: 6
seed_base: 1
grid:
  mode: [kinematic, dynamic]
  controller.tracking: [paper, trail]
