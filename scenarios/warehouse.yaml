# Ten followers through the warehouse (worlds/warehouse.yaml), issue 13: the leader starts in
# the southern aisle (y = -8.4) heading east, with the chain spawned along the route behind it
# (formation.spawn: along_route, back to x = -13 in the west cross-aisle). It drives the aisle,
# turns north around the racks' east ends on a 6.3 m radius (R >= sqrt(10) rho_d = 4.74 m, so
# the paper's law holds the chain), runs west down the aisle y = 4.2, turns south around the
# west ends on the same radius and drives the southern aisle again into the east cross-aisle:
# 101 m, about 338 s, then the chain stands for 30 s.
name: warehouse
world: ../worlds/warehouse.yaml
seed: 1
duration_s: 370
mode: kinematic
timing: {control_period_s: 0.03, physics_substeps: 8}

leader:
  start: {x: 2.0, y: -8.4, yaw_deg: 0}
  route: [[9.0, -8.4], [12.0, -8.4], [13.631, -8.185], [15.15, -7.556], [16.455, -6.555],
          [17.456, -5.25], [18.085, -3.731], [18.3, -2.1], [18.085, -0.469], [17.456, 1.05],
          [16.455, 2.355], [15.15, 3.356], [13.631, 3.985], [12.0, 4.2], [9.0, 4.2],
          [-9.0, 4.2], [-12.0, 4.2], [-13.631, 3.985], [-15.15, 3.356], [-16.455, 2.355],
          [-17.456, 1.05], [-18.085, -0.469], [-18.3, -2.1], [-18.085, -3.731],
          [-17.456, -5.25], [-16.455, -6.555], [-15.15, -7.556], [-13.631, -8.185],
          [-12.0, -8.4], [-9.0, -8.4], [16.0, -8.4]]

formation:
  followers: 10
  spawn: along_route

controller:
  preset: paper

recovery: align_and_sweep
