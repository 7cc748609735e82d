"""A non-editable install carries the MJCF assets and loads the robot outside the source tree."""

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_installed_package_loads_its_assets(tmp_path):
    target = tmp_path / "site"
    build = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "-q",
                            "--target", str(target), str(REPO)], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr[-2000:]
    code = ("import swarm_clean, swarm_clean.sim.mjcf as e; "
            "env = swarm_clean.make_env(n_robots=1, seed=0); env.reset(); "
            "print(swarm_clean.__file__); print(e.assets_dir())")
    env = dict(os.environ, PYTHONPATH=str(target))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    module_file, assets = result.stdout.split()
    assert module_file.startswith(str(target)) and assets.startswith(str(target))
    assert (Path(assets) / "epuck.xml").is_file()
