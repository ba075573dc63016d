# The cascade study (docs/cascades.md) in the paper's two rooms, kinematic: the room at the start
# holds at most 8 followers (a 10-chain does not spawn), so only the chains of 2 and 5; no camera
# dropout, so that every camera failure is the dim corner's light (the study's light leg) x the
# five policies, 20 seeds per cell: 200 runs. Its dynamic counterpart, with dropout bursts, is
# cascade_study_paper_dynamic.yaml.
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_study_paper.yaml --workers 2 --out sweeps/cascade_study_paper
name: cascade_study_paper
base: ../paper_two_rooms.yaml
duration_s: 60
seeds: 20
overrides:
  mode: kinematic
  # 30 frames at 30 Hz: bad-light bursts of 1 s on average in the dim corner (the default, 5
  # frames, makes blips), so light failures become real losses (docs/cascades.md)
  sensors.camera.light_burst_length: 30
grid:
  formation.followers: [2, 5]
  sensors.camera.dropout_rate: [0.0]
  policy:
    paper: {recovery: paper}
    align_and_sweep: {recovery: align_and_sweep}
    extrapolate: {recovery: extrapolate}
    stop: {recovery: stop}
    # trail tracking (snakeform/agents/trail.py) with the paper's recovery policy
    trail: {recovery: paper, controller.tracking: trail}
