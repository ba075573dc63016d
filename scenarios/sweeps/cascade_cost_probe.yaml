# The cascade study's cost probe (docs/cascades.md, "Cost"): one run per chain length and mode
# in the two rooms, at the study's settings, to time how a run's cost grows with the chain and
# the mode. With the pilot (5 followers, 20 runs) it gives the study's estimated cost.
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_cost_probe.yaml --workers 2 --out sweeps/cascade_cost_probe
name: cascade_cost_probe
base: ../paper_two_rooms.yaml
duration_s: 60
seeds: 1
overrides:
  sensors.camera.burst_length: 150
  sensors.camera.dropout_rate: 0.15
  recovery: paper
grid:
  run:
    kinematic_2: {mode: kinematic, formation.followers: 2}
    kinematic_10: {mode: kinematic, formation.followers: 10}
    kinematic_25: {mode: kinematic, formation.followers: 25}
    dynamic_2: {mode: dynamic, formation.followers: 2}
    dynamic_5: {mode: dynamic, formation.followers: 5}
