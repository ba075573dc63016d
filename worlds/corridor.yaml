# A 2.2 m wide corridor (clear width between the wall faces) that climbs in a staircase of four
# 90-degree corners, alternately left and right, with both ends closed. Centreline:
#   (-25.9, -6) -> (-4, -6) -> (-4, 0) -> (4, 0) -> (4, 6) -> (13.9, 6)
# Walls are 0.1 m thick and centred 1.15 m off the centreline. The legs between corners are
# 6-8 m long, longer than a five-robot snake at 1.5 m spacing, so a robot's predecessor is never
# more than one corner ahead. The first leg's 19.9 m dead end behind the recommended start holds
# a chain of twelve (issue 13). Recommended leader route: docs/worlds.md.
name: corridor
floor: {size: [52, 16]}

walls:
  # leg 1: y = -6, eastbound, then left
  - {from: [-25.95, -7.15], to: [-2.85, -7.15]}
  - {from: [-25.95, -4.85], to: [-5.15, -4.85]}
  # leg 2: x = -4, northbound, then right
  - {from: [-2.85, -7.15], to: [-2.85, -1.15]}
  - {from: [-5.15, -4.85], to: [-5.15, 1.15]}
  # leg 3: y = 0, eastbound, then left
  - {from: [-5.15, 1.15], to: [2.85, 1.15]}
  - {from: [-2.85, -1.15], to: [5.15, -1.15]}
  # leg 4: x = 4, northbound, then right
  - {from: [2.85, 1.15], to: [2.85, 7.15]}
  - {from: [5.15, -1.15], to: [5.15, 4.85]}
  # leg 5: y = 6, eastbound
  - {from: [2.85, 7.15], to: [13.95, 7.15]}
  - {from: [5.15, 4.85], to: [13.95, 4.85]}
  # closed ends
  - {from: [-25.95, -7.15], to: [-25.95, -4.85]}
  - {from: [13.95, 4.85], to: [13.95, 7.15]}
