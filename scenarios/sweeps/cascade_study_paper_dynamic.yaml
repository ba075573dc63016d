# The cascade study's dynamic subset (docs/cascades.md) in the paper's two rooms: the chains of 2
# and 5 at the higher dropout rate, the five policies, 20 seeds per cell: 200 runs.
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_study_paper_dynamic.yaml --workers 2 --out sweeps/cascade_study_paper_dynamic
name: cascade_study_paper_dynamic
base: ../paper_two_rooms.yaml
duration_s: 60
seeds: 20
overrides:
  mode: dynamic
  # 150 frames at 30 Hz: bad-camera bursts of 5 s on average, long enough for a loss to outlast
  # the path to the leader's last position, so the recovery policies act (docs/cascades.md).
  sensors.camera.burst_length: 150
grid:
  formation.followers: [2, 5]
  sensors.camera.dropout_rate: [0.15]
  policy:
    paper: {recovery: paper}
    align_and_sweep: {recovery: align_and_sweep}
    extrapolate: {recovery: extrapolate}
    stop: {recovery: stop}
    # trail tracking (snakeform/agents/trail.py) with the paper's recovery policy
    trail: {recovery: paper, controller.tracking: trail}
