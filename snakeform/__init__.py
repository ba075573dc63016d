"""snakeform: decentralized leader-follower formations of Pioneer 3-AT robots in PyBullet."""

__version__ = "0.1.0"
