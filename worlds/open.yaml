# An empty 40 x 40 m floor with no walls: formation behaviour without obstacles.
# Recommended leader route: docs/worlds.md.
name: open
floor: {size: [40, 40]}
