"""One import namespace: `models/` and `optimize/` install as `activegear.models` and
`activegear.optimize`, never as top-level packages that would collide with another project's."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_regular_install_has_one_namespace(tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--target", str(target), str(ROOT)], check=True, capture_output=True, cwd=tmp_path)
    assert (target / "activegear" / "models" / "simulation.py").is_file()
    assert (target / "activegear" / "optimize" / "pid.py").is_file()
    assert not (target / "models").exists() and not (target / "optimize").exists()
    probe = ("import sys; sys.path.insert(0, sys.argv[1]); import activegear.models.simulation as s, "
             "activegear.optimize.pid; assert s.__file__.startswith(sys.argv[1]), s.__file__\n"
             "try:\n    import models\nexcept ModuleNotFoundError:\n    print('ok')\n")
    # a folder with no repository on sys.path: only the installed copy can be imported
    done = subprocess.run([sys.executable, "-c", probe, str(target)], capture_output=True, text=True,
                          cwd=tmp_path, env={"PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
