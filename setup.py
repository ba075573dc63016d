"""The wheel's data: the robot's URDF and the shipped worlds, installed inside the package
(``snakeform/urdf``, ``snakeform/worlds``), where ``snakeform.physics`` and
``snakeform.world.load`` look for them when the checkout's folders are not beside it. The rest
of the project's metadata is in pyproject.toml."""

from setuptools import find_packages, setup

DATA = {"snakeform.urdf": "urdf", "snakeform.worlds": "worlds"}

setup(
    packages=find_packages(include=["snakeform*"]) + list(DATA),
    package_dir=DATA,
    package_data={"snakeform.urdf": ["*.urdf"], "snakeform.worlds": ["*.yaml"]},
)
