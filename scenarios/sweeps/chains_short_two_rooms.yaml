# issue 13's chain matrix (docs/chains.md): 2 and 3 followers in the two rooms from the paper's
# start, kinematic, both tracking laws, seeds 1-3, the defaults, spawned along_route (five do
# not fit on the line there: chains_short_two_rooms_door.yaml).
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_short_two_rooms.yaml --workers 2 --out sweeps/chains_short_two_rooms
name: chains_short_two_rooms
base: ../paper_two_rooms.yaml
seeds: 3
seed_base: 1
overrides:
  mode: kinematic
  formation.spawn: along_route
grid:
  formation.followers: [2, 3]
  controller.tracking: [paper, trail]
