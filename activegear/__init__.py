"""activegear: ride dynamics and control of aircraft with active landing gears during taxi.

The Python API (no file I/O but reading the study and the files it names):

    import activegear
    study = activegear.load("studies/paper_bump_passive.yaml", overrides={"simulation.duration": 5.0})
    result = activegear.run(study)          # a StudyResult, in memory
    result["bounce_acc"]                    # a column of its case (NumPy array over result.case.t)
    result.metrics["rms"]["bounce_acc"]     # what metrics.json holds
    result.save("runs/example")             # the files `activegear run` writes

The physics lives in `activegear.models`, the optimisation in `activegear.optimize`; this package is
the app layer (study schema, kinds, reports, CLI).
"""
from ._version import __version__

__all__ = ["load", "run", "StudyResult", "CaseResult", "StudyError", "RunFailure", "__version__",
           "linearise", "register_law", "unregister_law", "mpc", "json_schema"]

# The workbench (issue 23): each public name is defined in its own module and imported when first used,
# so `import activegear` stays light for the CLI.
_LAZY = {
    "linearise": ("state_space", "linearise"),        # the plant or a loop as a state space (python-control)
    "register_law": ("user_laws", "register_law"),    # one's own controller in the loop
    "unregister_law": ("user_laws", "unregister_law"),
    "mpc": ("mpc_design", "mpc"),                     # an MPC one designs and steps in one's own loop
    "json_schema": ("study_schema", "json_schema"),    # the study format as JSON Schema
}


def load(source, overrides: dict | None = None, base_dir=None):
    """A validated study from a YAML file's path or a dictionary of the same content, with
    `overrides` ({"runway.seed": 7, ...}: dotted keys, Python values). Raises activegear.StudyError
    listing every problem (the lines `activegear validate` prints). Loading builds the laws: BLAS
    runs on one thread for it, restored after (activegear.loader.load_study says why)."""
    import os

    from .loader import load_study  # here, not at the top: `import activegear` stays light for the CLI
    from .schema import StudyError

    if isinstance(source, bytes) or not isinstance(source, (str, os.PathLike, dict)):
        raise StudyError([f"load: source: expected a study file's path (str or Path) or a dictionary of its "
                          f"content, got {type(source).__name__}"])
    return load_study(source, overrides=overrides, base_dir=base_dir)


def run(study, progress=None, jobs: int | None = None):
    """Run a loaded study in memory and return its StudyResult (nothing is written; `save` writes).
    `jobs`: worker processes for its independent runs (seeds, sweep curves; default
    ACTIVEGEAR_JOBS, else the cores available) — the numbers are the same for any value.
    `progress`: None (default) shows progress where someone can see it — tqdm widgets in Jupyter,
    lines and bars on a terminal's stderr — and otherwise only why a run did not succeed; False is silent; True, or an
    activegear.progress.Progress, always reports (docs/study_format.md §1.2).
    Raises activegear.RunFailure when a run diverges or its solver fails. BLAS runs on one thread
    for the call, restored after (activegear.runner.run_in_memory says why)."""
    from .runner import run_in_memory
    from .schema import StudyError
    from .study import Study

    if not isinstance(study, Study):
        hint = " (pass it through activegear.load first)" if isinstance(study, (str, dict)) or hasattr(study, "__fspath__") else ""
        raise StudyError([f"run: study: expected a study from activegear.load, got {type(study).__name__}{hint}"])
    return run_in_memory(study, progress, jobs)


def __getattr__(name):  # PEP 562: the result and error classes without importing CasADi up front
    if name in ("StudyResult", "CaseResult"):
        from . import results

        return getattr(results, name)
    if name == "StudyError":
        from .schema import StudyError

        return StudyError
    if name in _LAZY:
        from importlib import import_module

        module, attribute = _LAZY[name]
        return getattr(import_module(f"{__name__}.{module}"), attribute)
    if name == "RunFailure":
        from .models.errors import RunFailure

        return RunFailure
    raise AttributeError(f"module 'activegear' has no attribute {name!r}")
