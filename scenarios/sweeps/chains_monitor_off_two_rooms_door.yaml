# issue 13's chain matrix (docs/chains.md): chains_two_rooms_door.yaml's kinematic runs with the collision
# monitor off (safety: off), seeds 1-3, the loss-handling fixes on.
#   nice -n 5 snakeform sweep scenarios/sweeps/chains_monitor_off_two_rooms_door.yaml --workers 2 --out sweeps/chains_monitor_off_two_rooms_door
name: chains_monitor_off_two_rooms_door
base: ../two_rooms_door.yaml
seeds: 3
seed_base: 1
overrides:
  mode: kinematic
  safety: false
  formation.followers: 10
  formation.spawn: along_route
  formation.spawn_path: [[-8.8, 0.0], [-8.8, -3.8], [-2.8, -3.8]]
grid:
  controller.tracking: [paper, trail]
