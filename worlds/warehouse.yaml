# A warehouse for chains of ten (issue 13): 40 x 30 m, walls on the floor's edges. Six racks,
# 18 m long (x in [-9, 9]), 1.2 m deep and 2 m high, stand along x at y = +/-2.1, +/-6.3 and
# +/-10.5, leaving five 3 m aisles (centrelines y = 0, +/-4.2, +/-8.4) and two 3.9 m lanes
# along the north and south walls. Both ends are 11 m cross-aisles (|x| > 9), where a route can
# turn with radius R >= sqrt(N) rho_d (4.74 m for N = 10 at 1.5 m), the radius on which the
# paper's law holds a chain of N (the tail's ring R^2 - N rho_d^2 stays open). Pallets stand
# along the north and south walls and four building columns in the cross-aisles.
# Recommended leader route: docs/worlds.md.
name: warehouse
floor: {size: [40, 30]}

walls:
  - {from: [-20, -15], to: [20, -15]}
  - {from: [20, -15], to: [20, 15]}
  - {from: [20, 15], to: [-20, 15]}
  - {from: [-20, 15], to: [-20, -15]}

boxes:
  # racks
  - {center: [0.0, -10.5], size: [18.0, 1.2, 2.0]}
  - {center: [0.0, -6.3], size: [18.0, 1.2, 2.0]}
  - {center: [0.0, -2.1], size: [18.0, 1.2, 2.0]}
  - {center: [0.0, 2.1], size: [18.0, 1.2, 2.0]}
  - {center: [0.0, 6.3], size: [18.0, 1.2, 2.0]}
  - {center: [0.0, 10.5], size: [18.0, 1.2, 2.0]}
  # pallets along the south and north walls
  - {center: [-15.0, -14.2], size: [1.2, 1.0, 1.0]}
  - {center: [0.0, -14.2], size: [1.2, 1.0, 1.0]}
  - {center: [15.0, -14.2], size: [1.2, 1.0, 1.0], yaw_deg: 10}
  - {center: [-8.0, 14.2], size: [1.2, 1.0, 1.0], yaw_deg: -10}
  - {center: [8.0, 14.2], size: [1.2, 1.0, 1.0]}

cylinders:
  # building columns in the cross-aisles
  - {center: [-15.0, 12.5], radius: 0.3, height: 3.0}
  - {center: [15.0, 12.5], radius: 0.3, height: 3.0}
  - {center: [-15.0, -12.5], radius: 0.3, height: 3.0}
  - {center: [15.0, -12.5], radius: 0.3, height: 3.0}
