# The paper's experiment (Section IV): the leader drives from a room full of obstacles the
# robots do not know, through a door, into a second, empty room.
#
#   x in [-10, 2]: the cluttered room (12 x 12 m); x in [2, 10]: the empty room (8 x 12 m).
#   The dividing wall at x = 2 has a 1.4 m door, y in [-0.7, 0.7].
#   Recommended leader route and the followers' start lane: docs/worlds.md.
name: two_rooms
floor: {size: [20, 12], friction: 0.8}

walls:
  # boundary, centred on the floor's edges
  - {from: [-10, -6], to: [10, -6]}
  - {from: [10, -6], to: [10, 6]}
  - {from: [10, 6], to: [-10, 6]}
  - {from: [-10, 6], to: [-10, -6]}
  # dividing wall and its door
  - {from: [2, -6], to: [2, -0.7]}
  - {from: [2, 0.7], to: [2, 6]}

boxes:
  - {center: [-3.6, -5.2], size: [1.6, 0.7, 0.8]}                  # bench on the south wall
  - {center: [-1.4, -4.6], size: [0.8, 0.8, 0.8], yaw_deg: 30}
  - {center: [-4.0, 5.3], size: [2.0, 0.6, 1.0]}                   # shelf on the north wall
  - {center: [-6.75, 4.2], size: [0.7, 0.7, 0.8], yaw_deg: 15}     # crate in the first U
  - {center: [1.2, -3.0], size: [0.6, 0.9, 0.8], yaw_deg: -20}

cylinders:
  - {center: [-9.0, -5.3], radius: 0.3, height: 0.8}               # plant, south-west corner
  - {center: [-6.2, 5.1], radius: 0.3, height: 0.8}
  - {center: [0.5, -1.2], radius: 0.2, height: 1.0}                # column beside the door path
  - {center: [1.2, -5.0], radius: 0.3, height: 0.8}
  - {center: [-1.5, 5.2], radius: 0.3, height: 0.8}

polygons:
  # L-shaped desks (non-convex), 0.75 m high
  - points: [[-7.4, 1.0], [-6.1, 1.0], [-6.1, 1.7], [-6.7, 1.7], [-6.7, 3.2], [-7.4, 3.2]]
    height: 0.75
  - points: [[-1.0, 1.3], [1.4, 1.3], [1.4, 2.0], [-0.3, 2.0], [-0.3, 3.5], [-1.0, 3.5]]
    height: 0.75
  - points: [[-3.2, -1.1], [-2.5, -1.1], [-2.5, -2.4], [-0.6, -2.4], [-0.6, -3.1], [-3.2, -3.1]]
    height: 0.75
  - points: [[0.2, 3.9], [1.5, 3.9], [1.5, 5.6], [0.8, 5.6], [0.8, 4.6], [0.2, 4.6]]
    height: 0.75

light_zones:
  # dim lighting in the south-west of the cluttered room, over the first U of the route
  - polygon: [[-9.9, -5.9], [-4.0, -5.9], [-4.0, -2.0], [-9.9, -2.0]]
    detection_factor: 0.7
