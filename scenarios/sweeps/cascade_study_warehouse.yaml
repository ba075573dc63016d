# The cascade study (docs/cascades.md), kinematic, in the warehouse: chain length x camera dropout x
# the five policies (four recovery policies, and trail tracking), 20 seeds per cell: 400 runs.
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_study_warehouse.yaml --workers 2 --out sweeps/cascade_study_warehouse
name: cascade_study_warehouse
base: ../warehouse.yaml
duration_s: 60
seeds: 20
overrides:
  mode: kinematic
  # 150 frames at 30 Hz: bad-camera bursts of 5 s on average, long enough for a loss to outlast
  # the path to the leader's last position, so the recovery policies act (docs/cascades.md).
  sensors.camera.burst_length: 150
  # the chain stands on a line back from the leader's start: west along the southern aisle to
  # the west cross-aisle, then north along x = -17 (39 m: room for 25 followers at rho_d)
  formation.spawn: along_route
  formation.spawn_path: [[-17.0, -8.4], [-17.0, 12.0]]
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
