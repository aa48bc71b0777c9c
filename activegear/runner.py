"""Run a validated study into its output folder (activegear.output_folder: the rules of `--out`,
shared with StudyResult.save): the kind runs in memory, its result is written into a temporary
folder beside `--out`, which replaces `--out` only when the run ends (exit 0 or 1); a run that raises
or is interrupted leaves no trace and the previous folder as it was. The library entry point behind
`activegear run` (no argument parsing here). Progress (activegear.progress): the command's
Progress as given; from Python, `activegear.run(study)` shows it by default in a terminal or a
notebook (`progress=None`: Progress.auto()), `progress=False` is silent.
"""
from __future__ import annotations

from pathlib import Path

from activegear.models.errors import RunFailure

from .output_folder import (_WRITE_ERRNOS, RUN_MARKER, OutputFolder, OutputFolderError, WriteFailure,  # noqa: F401
                            _inside, check_out, close_open_folders, is_run_folder, save_result)
from .parallel import set_jobs
from .progress import Progress, as_progress  # noqa: F401 (as_progress: the runner's name for it before)
from .results import StudyResult
from .loader import load_study
from .study import Study


def default_out(study: Study) -> Path:
    return Path("runs") / study.name


def run_study(study: Study, out: Path | str | None = None, progress: Progress | None = None,
              force: bool = False, figures: bool = True) -> int:
    """Execute `study` into `out` (default runs/<name>): run it in memory (activegear.run), then
    save the result into a temporary folder that replaces `out`. Returns the exit code of
    docs/study_format.md (0 success, 1 ran but did not succeed, with everything written). Raises
    OutputFolderError (exit 2) for a refused `out`, WriteFailure when the results could not be
    written, and passes run failures (activegear.models.errors.RunFailure) and KeyboardInterrupt on
    — in each of these cases after removing the temporary folder, leaving `out` untouched."""
    progress = progress or Progress(quiet=True)
    target = check_out(default_out(study) if out is None else out)
    with OutputFolder(target, study, force) as folder:  # locked before the run: a second run is refused at once
        progress.show_path_as(folder.tmp, target)
        progress.stage(f"study {study.name} ({study.data['kind']}) -> {target}")
        # where a kind that keeps results as it goes (sweep) writes them, and the earlier run it may reuse
        study.built["resume"] = {"journal": folder.journal, "previous": target if folder.had_run else None}
        try:
            result = run_in_memory(study, progress)
            progress.begin("writing report.md and the figures" if figures else "writing the results (no figures)")
            result.write_files(folder.tmp, figures)
        except RunFailure as exc:
            exc.output_note = folder.kept_note()
            raise
        except OSError as exc:  # a full disk while compiling counts too: nothing could be kept
            if exc.errno in _WRITE_ERRNOS or _inside(getattr(exc, "filename", None), folder.tmp):
                raise WriteFailure(folder.write_failure_message(exc)) from None
            raise
        finally:
            study.built.pop("resume", None)
        drawn = _figure_count(folder.tmp) if figures else 0
        progress.stage(f"wrote {folder.tmp}" + (f" ({drawn} figure{'s' * (drawn != 1)})" if drawn else ""))
        folder.commit(result.exit_code)
    progress.finish()
    return result.exit_code


def _figure_count(folder: Path) -> int:
    """The figures written under `folder`/figures."""
    figures = Path(folder) / "figures"
    return sum(1 for p in figures.rglob("*") if p.is_file()) if figures.is_dir() else 0


def run_in_memory(study: Study, progress: Progress | bool | None = None, jobs: int | None = None) -> StudyResult:
    """Run a validated study and return its result; nothing is written. `progress`: as_progress
    (default: shown in a terminal or a notebook, False: silent). `jobs`: worker processes
    for its independent runs (None: as set before, activegear.parallel). BLAS runs on one thread for
    the run (restored after it): the matrices are small, the parallelism is the worker processes,
    and a threaded BLAS sum rounds in an order that depends on its threads, so the numbers are the
    same bits whoever runs the study (the command, activegear.run, a test)."""
    from .parallel import one_blas_thread

    progress = as_progress(progress)
    if jobs is not None:
        set_jobs(jobs)
    with one_blas_thread(), progress.listening(f"running {study.name} ({study.data['kind']})"):
        result = study.kind.run(study, progress)
    metrics = getattr(result, "metrics", None)
    if study.changes is not None and isinstance(metrics, dict):  # what this run changes (activegear.changes):
        metrics["study_changes"] = study.changes.to_json()        # metrics.json and the top of report.md
    return result


def run_file(path, out=None, set_args=None, quiet=True, force=False) -> int:
    """Load, validate and run a study file (raises StudyError on invalid input, writing nothing)."""
    return run_study(load_study(path, set_args), out, Progress(quiet=quiet), force)


# ----------------------------------------------------------------------------------------------
# Where the results go

