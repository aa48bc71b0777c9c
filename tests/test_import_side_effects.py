"""Importing the tool changes nothing of the user's (issue 19, item 5): the matplotlib backend a user
chose stays chosen through `import activegear`, every app module's import and a study run and
saved (figures drawn) from Python; and the law registry of models/ holds models' own laws only,
whatever the app imports. Each check runs in a fresh interpreter: this process has imported
everything already."""
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_python(code: str, tmp_path) -> str:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


@pytest.mark.slow  # a fresh process, ≈ 5 s on 2 cores: the fast tier stays under 5 min
def test_a_study_run_from_python_keeps_the_users_matplotlib_backend(tmp_path):
    out = run_python(f"""
        import matplotlib
        matplotlib.use("svg")
        import activegear
        study = activegear.load({{"name": "backend", "kind": "simulate", "aircraft": {{"preset": "fokker_paper"}},
                                 "gear": {{"type": "passive"}}, "runway": {{"type": "paper_bumps", "speed": 55.5}},
                                 "simulation": {{"duration": 6.0, "output_dt": 0.001, "integrator": "exact"}}}})
        result = activegear.run(study)
        result.save({str(tmp_path / "out")!r})
        import pathlib
        assert list(pathlib.Path({str(tmp_path / "out" / "figures")!r}).glob("*.png"))
        print(matplotlib.get_backend())
        """, tmp_path)
    assert out.lower() == "svg"


def test_importing_the_app_layer_does_not_change_the_models_law_registry(tmp_path):
    out = run_python("""
        from activegear.models.controllers import LAW_MODULES, LAWS
        before = dict(LAWS)
        import pkgutil, importlib, activegear, activegear.kinds
        for package in (activegear, activegear.kinds):
            for module in pkgutil.iter_modules(package.__path__):
                importlib.import_module(f"{package.__name__}.{module.name}")
        from activegear.gear import GEAR_LAWS
        assert LAWS == before and len(LAWS) == len(LAW_MODULES), sorted(LAWS)
        print(sorted(set(GEAR_LAWS) - set(LAWS)))
        """, tmp_path)
    assert out == "['lqr', 'mpc']"
