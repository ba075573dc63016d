# The cascade study (docs/cascades.md) in the paper's two rooms, kinematic: the room at the start
# holds at most 8 followers (a 10-chain does not spawn), so only the chains of 2 and 5; x camera
# dropout (0: the dim corner's light failures alone; 0.15: with dropout bursts) x the five
# policies, 20 seeds per cell: 400 runs. Its dynamic subset is the dropout
# 0.15 rows with `mode: dynamic` (cascade_study_paper_dynamic.yaml).
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_study_paper.yaml --workers 2 --out sweeps/cascade_study_paper
name: cascade_study_paper
base: ../paper_two_rooms.yaml
duration_s: 60
seeds: 20
overrides:
  mode: kinematic
  # 150 frames at 30 Hz: bad-camera bursts of 5 s on average, long enough for a loss to outlast
  # the path to the leader's last position, so the recovery policies act (docs/cascades.md).
  sensors.camera.burst_length: 150
grid:
  formation.followers: [2, 5]
  sensors.camera.dropout_rate: [0.0, 0.15]
  policy:
    paper: {recovery: paper}
    align_and_sweep: {recovery: align_and_sweep}
    extrapolate: {recovery: extrapolate}
    stop: {recovery: stop}
    # trail tracking (snakeform/agents/trail.py) with the paper's recovery policy
    trail: {recovery: paper, controller.tracking: trail}
