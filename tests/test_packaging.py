"""A wheel of the project works away from the checkout: it carries the robot's URDF and the
shipped worlds inside the package (setup.py), where the code looks for them when the
checkout's folders are not beside it."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_a_wheel_carries_the_urdf_and_the_worlds_and_runs_away_from_the_checkout(tmp_path):
    # What a clean clone builds from, copied (setuptools builds in the source folder), then an
    # isolated build, as pip installs a wheel: its setuptools comes from the package index.
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for name in ("snakeform", "urdf", "worlds"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(src)],
        capture_output=True,
        text=True,
    )
    assert built.returncode == 0, built.stderr
    (wheel,) = tmp_path.glob("snakeform-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "snakeform/urdf/pioneer3at.urdf" in names
    shipped = {p.name for p in (ROOT / "worlds").glob("*.yaml")}
    assert {n.removeprefix("snakeform/worlds/") for n in names if "/worlds/" in n} == shipped

    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    scenario = tmp_path / "s.yaml"
    scenario.write_text(
        "name: away\nworld: warehouse\nmode: kinematic\nduration_s: 0.3\n"
        "leader: {start: {x: 0.0, y: 0.0, yaw_deg: 0}, route: [[5.0, 0.0]]}\n"
    )
    # From a folder of its own, with the unpacked wheel first on the path: no checkout in sight.
    code = (
        "import snakeform, snakeform.physics as p, snakeform.world.load as w, sys;"
        "print(snakeform.__file__, p.URDF_DIR, w.WORLDS_DIR);"
        "from snakeform.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    args = ["run", str(scenario), "--out", str(tmp_path / "away.mcap")]
    ran = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )
    assert ran.returncode == 0, ran.stderr
    where = ran.stdout.splitlines()[0].split()
    assert where == [
        str(site / "snakeform" / "__init__.py"),
        str(site / "snakeform" / "urdf"),
        str(site / "snakeform" / "worlds"),
    ]
    assert "away: 2 robots" in ran.stdout
    assert (tmp_path / "away.mcap").stat().st_size > 0
