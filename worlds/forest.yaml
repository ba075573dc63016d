# Seeded random clutter: trees (cylinders) and crates (boxes) scattered over a 20 x 27 m region
# east of a clear start area. The same seed always gives the same forest; change `seed` for
# another one, `density` (obstacles per square metre) for a thinner or thicker one. The
# recommended route in docs/worlds.md is checked for this seed and density only.
name: forest
floor: {size: [30, 30]}

random_obstacles:
  seed: 7
  density: 0.12
  region: [[-6.5, -13.5], [13.5, 13.5]]
  kinds: [cylinder, box]
  size_range: [0.2, 0.7]
  height: 0.8
  min_gap: 1.2
  keep_clear:
    - {center: [-6.5, 0.0], radius: 2.5}     # the way in from the start area
