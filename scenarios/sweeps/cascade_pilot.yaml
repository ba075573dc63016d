# The cascade study's pilot (docs/cascades.md, "Cost"): one cell row of the two-room study, 5
# followers at dropout 0.15, the five policies, 20 seeds, kinematic: 100 runs that time what a
# run costs, to estimate the whole study's cost (a first invocation ran seeds 0 to 3).
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_pilot.yaml --workers 2 --out sweeps/cascade_pilot
name: cascade_pilot
base: ../paper_two_rooms.yaml
duration_s: 60
seeds: 20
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
