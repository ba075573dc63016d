# The cascade study's pilot (docs/cascades.md, "Cost"): one cell row of the two-room study, 5
# followers at dropout 0.15, the five policies, 10 seeds, kinematic: 50 runs that time what a
# run costs, to estimate the whole study's cost. It ran with seeds: 4, then was raised to 20 and
# stopped when the runs (seed by seed) had completed seeds 0 to 9: set `seeds: 20` to finish it.
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_pilot.yaml --workers 2 --out sweeps/cascade_pilot
name: cascade_pilot
base: ../paper_two_rooms.yaml
duration_s: 60
seeds: 10
overrides:
  mode: kinematic
  sensors.camera.burst_length: 150
  formation.followers: 5
  sensors.camera.dropout_rate: 0.15
grid:
  policy:
    paper: {recovery: paper}
    align_and_sweep: {recovery: align_and_sweep}
    extrapolate: {recovery: extrapolate}
    stop: {recovery: stop}
    # trail tracking (snakeform/agents/trail.py) with the paper's recovery policy
    trail: {recovery: paper, controller.tracking: trail}
