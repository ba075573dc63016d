# The cascade study's cost probe in the forest (docs/cascades.md, "Cost"): one run per chain
# length and mode at the study's settings (dropout 0.15, the paper's policy), to time how a run's
# cost grows with the chain and the mode. With the pilot it gives the study's estimated cost.
#   nice -n 10 snakeform sweep scenarios/sweeps/cascade_cost_probe_forest.yaml --workers 2 --out sweeps/cascade_cost_probe_forest
name: cascade_cost_probe_forest
base: ../forest.yaml
duration_s: 60
seeds: 1
overrides:
  recovery: paper
  sensors.camera.dropout_rate: 0.15
  # 150 frames at 30 Hz: bad-camera bursts of 5 s on average, long enough for a loss to outlast
  # the path to the leader's last position, so the recovery policies act (docs/cascades.md).
  sensors.camera.burst_length: 150
  # the chain stands on a line back from the leader's start: west 1.5 m, south along x = -9.5,
  # then north along x = -12, in the clear start area (43 m: room for 25 followers at rho_d)
  formation.spawn: along_route
  formation.spawn_path: [[-9.5, 0.0], [-9.5, -13.0], [-12.0, -13.0], [-12.0, 13.0]]
grid:
  run:
    kinematic_2: {mode: kinematic, formation.followers: 2}
    kinematic_5: {mode: kinematic, formation.followers: 5}
    kinematic_10: {mode: kinematic, formation.followers: 10}
    kinematic_25: {mode: kinematic, formation.followers: 25}
    dynamic_2: {mode: dynamic, formation.followers: 2}
    dynamic_5: {mode: dynamic, formation.followers: 5}
