# issue 13's chain matrix (docs/chains.md): 5 followers in the two rooms from 5.1 m before the
# door, kinematic, both tracking laws, seeds 1-3, the defaults, spawned along_route on a path
# west, south, then east.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_short_two_rooms_door.yaml --workers 2 --out sweeps/chains_short_two_rooms_door
name: chains_short_two_rooms_door
base: ../two_rooms_door.yaml
seeds: 3
seed_base: 1
overrides:
  mode: kinematic
  formation.followers: 5
  formation.spawn: along_route
  formation.spawn_path: [[-8.8, 0.0], [-8.8, -3.8], [-2.8, -3.8]]
grid:
  controller.tracking: [paper, trail]
