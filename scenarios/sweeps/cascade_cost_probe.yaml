# The cascade study's cost probe in the two rooms (docs/cascades.md, "Cost"): one run per chain
# length and mode at the study's settings, to time how a run's cost grows with the chain and the
# mode; the pilot has the kinematic 5-chain. (Chains of 10 and 25 do not spawn in the two rooms:
# scenarios/sweeps/cascade_cost_probe_forest.yaml times them in the forest.)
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
    dynamic_2: {mode: dynamic, formation.followers: 2}
    dynamic_5: {mode: dynamic, formation.followers: 5}
