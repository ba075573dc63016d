# The cascade study (docs/cascades.md), kinematic, in the seeded forest: chain length x camera dropout x
# the five policies (four recovery policies, and trail tracking), 20 seeds per cell: 400 runs.
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_study_forest.yaml --workers 2 --out sweeps/cascade_study_forest
name: cascade_study_forest
base: ../forest.yaml
duration_s: 60
seeds: 20
overrides:
  mode: kinematic
  # 150 frames at 30 Hz: bad-camera bursts of 5 s on average, long enough for a loss to outlast
  # the path to the leader's last position, so the recovery policies act (docs/cascades.md).
  sensors.camera.burst_length: 150
  # the chain stands on a line back from the leader's start: west 1.5 m, south along x = -9.5,
  # then north along x = -12, in the clear start area (43 m: room for 25 followers at rho_d)
  formation.spawn: along_route
  formation.spawn_path: [[-9.5, 0.0], [-9.5, -13.0], [-12.0, -13.0], [-12.0, 13.0]]
grid:
  formation.followers: [2, 5, 10, 25]
  sensors.camera.dropout_rate: [0.15]
  policy:
    paper: {recovery: paper}
    align_and_sweep: {recovery: align_and_sweep}
    extrapolate: {recovery: extrapolate}
    stop: {recovery: stop}
    # trail tracking (snakeform/agents/trail.py) with the paper's recovery policy
    trail: {recovery: paper, controller.tracking: trail}
