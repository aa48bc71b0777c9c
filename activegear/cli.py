"""`activegear run|validate|cache|schema` (docs/study_format.md): a thin wrapper over activegear.runner. Invalid input is
one line per error on stderr and exit 2, never a traceback; a run that fails is exit 1 with its
reason; Ctrl-C and SIGTERM are exit 130, leaving no half-written result."""
from __future__ import annotations

import argparse
import os
import sys

from ._version import __version__

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage errors are invalid input too: exit 2, one line
        _err(f"error: {message}")
        raise SystemExit(EXIT_INVALID)


EPILOG = ("exit codes: 0 success; 1 the study ran but did not succeed, or a run failure (diverging "
          "state, solver failure, results not writable); 2 invalid input (study file, --set, a file it "
          "names, --out); 130 interrupted (Ctrl-C, SIGTERM)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="activegear", description="Ride dynamics of aircraft with active landing gears.",
                     epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"activegear {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="validate and run a study, writing its output folder", epilog=EPILOG)
    run.add_argument("study", help="study file (YAML)")
    run.add_argument("--out", help="output folder (default: runs/<name>). The run writes into a temporary folder "
                                   "beside it and replaces it only when it ends; a failed or interrupted run "
                                   "leaves it as it was. An existing folder that is not empty must be an "
                                   "earlier run's (see --force); a run into a folder another run is writing "
                                   "is refused")
    run.add_argument("--force", action="store_true",
                     help="replace --out even when it is a non-empty folder that is not an earlier run's "
                          "(its files are deleted; never the working directory or a folder holding the study "
                          "file)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a key")
    run.add_argument("--quiet", action="store_true", help="no progress on stderr (errors are still shown)")
    run.add_argument("--no-figures", action="store_true", help="write report.md without figures (nothing drawn: "
                                                                 "faster when only the numbers are wanted)")
    run.add_argument("--jobs", metavar="N", help="worker processes for independent runs (seeds, sweep curves); "
                                                 "default ACTIVEGEAR_JOBS, else the cores available")
    validate = sub.add_parser("validate", help="check studies and the files they name; run nothing", epilog=EPILOG)
    validate.add_argument("study", nargs="+", help="study file(s) (YAML); one 'ok:' line per valid file")
    validate.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a key (in every file)")
    cache = sub.add_parser("cache", help="the cache of compiled code (folder: ACTIVEGEAR_CACHE_DIR, else the "
                                         "user's cache folder)", epilog="exit codes: 0 success; 1 the folder "
                                                                        "cannot be read or emptied")
    cache.add_argument("action", choices=("info", "clear"), help="info: folder, entries, size; clear: delete the entries")
    about = ("print the study format as JSON Schema (draft 2020-12) on stdout, for editors: save it and name it in a "
             "study's first line, # yaml-language-server: $schema=<file> (docs/study_format.md §3.1)")
    sub.add_parser("schema", help=about.split(":")[0], description=about,
                   epilog="exit codes: 0 success; 1 stdout not writable")
    return parser


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit:
        _flush_stdout()  # --help, --version: their text must not end in an error at exit
        raise
    from .interrupts import catch_signals

    received: list = []
    try:
        with catch_signals() as received:  # before the heavy imports: their threads inherit its mask
            try:
                code = _command(args, received)
            finally:
                runner = sys.modules.get("activegear.runner")
                if runner is not None:
                    runner.close_open_folders()  # no temporary folder or lock survives the command
    except KeyboardInterrupt:  # one that landed while the command was already ending
        code = EXIT_INTERRUPTED
    if code == EXIT_INTERRUPTED:
        name = received[-1] if received else "SIGINT"
        _err("interrupted" if name == "SIGINT" else f"interrupted ({name})")
    if not _flush_stdout() and code == EXIT_OK:
        code = EXIT_FAILED
    return code


def _command(args, received: list) -> int:
    try:
        if args.command == "cache":
            from .cache_command import run as cache_command

            return cache_command(args.action, _out, _err)
        if args.command == "schema":
            import json

            from .study_schema import json_schema

            return EXIT_OK if _out(json.dumps(json_schema(), indent=2)) else EXIT_FAILED
        return _validate(args) if args.command == "validate" else _run(args, received)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug, not bad input: one line, the traceback only on request
        if received:  # an interrupt that a library turned into its own error (CasADi, a compiler)
            return EXIT_INTERRUPTED
        if os.environ.get("ACTIVEGEAR_DEBUG"):
            raise
        _err(f"error: internal error ({type(exc).__name__}: {_short(exc)}); rerun with "
             "ACTIVEGEAR_DEBUG=1 for the traceback and please report it")
        return EXIT_FAILED


def _validate(args) -> int:
    from .schema import StudyError, parse_set
    from .loader import load_study

    try:
        parse_set(args.set)  # once, not once per file
    except StudyError as exc:
        return _invalid(exc)
    code = EXIT_OK
    for path in args.study:
        try:
            study = load_study(path, args.set)
        except StudyError as exc:
            code = _invalid(exc)
            continue
        if not _out(f"ok: {path} ({study.data['kind']})"):
            return EXIT_FAILED
    return code


def _run(args, received: list) -> int:
    from . import parallel
    from .progress import Progress

    progress = Progress(quiet=args.quiet)  # from the start: the closing `done in` is the whole command
    # The command's own process runs BLAS on one thread too: its matrices are small (≤ 100 states)
    # and its parallelism is the worker processes (parallel.one_blas_thread says why). Held for the
    # command only and restored after it: a caller of cli.main in its own process (the tests, a
    # notebook) keeps its own threads.
    with parallel.one_blas_thread():
        return _run_study_command(args, received, progress)


def _run_study_command(args, received: list, progress) -> int:
    from activegear.models.errors import DivergenceError, RunFailure

    from .runner import WriteFailure, run_study
    from .schema import StudyError
    from .loader import load_study

    from . import parallel

    try:
        try:
            parallel.set_jobs(None if args.jobs is None else parallel.parse_jobs(args.jobs, "--jobs"))
            parallel.jobs()  # an invalid ACTIVEGEAR_JOBS is bad input too, before anything runs
        except parallel.JobsError as exc:
            raise StudyError([str(exc)]) from None
        study = load_study(args.study, args.set)
        return run_study(study, args.out, progress, force=args.force, figures=not args.no_figures)
    except StudyError as exc:
        return _invalid(exc)
    except RunFailure as exc:
        if received:  # the solver stopped because of the interrupt (CasADi checks for it in CVODES)
            return EXIT_INTERRUPTED
        message = _short(exc)
        if isinstance(exc, DivergenceError) and exc.time_s is not None and "t =" not in message:
            message += f" (at t = {exc.time_s:g} s)"
        note = getattr(exc, "output_note", None)
        _err(f"error: run failed: {message}" + (f"; {note}" if note else ""))
        return EXIT_FAILED
    except WriteFailure as exc:
        _err(f"error: {_short(exc)}")
        return EXIT_FAILED


def _invalid(exc) -> int:
    for line in exc.lines:
        _err(f"error: {line}")
    return EXIT_INVALID


def _short(exc) -> str:
    from .schema import cut

    return cut(" ".join(str(exc).split()), 500)


def _err(line: str) -> None:
    """A line on stderr; a closed or full stderr is not an error of its own."""
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def _out(line: str) -> bool:
    """A line on stdout; False (after one line on stderr, none for a closed pipe) if it failed."""
    try:
        print(line, flush=True)
        return True
    except (OSError, ValueError) as exc:
        _stdout_failed(exc)
        return False


def _flush_stdout() -> bool:
    try:
        sys.stdout.flush()
        return True
    except (OSError, ValueError) as exc:
        _stdout_failed(exc)
        return False


def _stdout_failed(exc) -> None:
    if not isinstance(exc, BrokenPipeError):  # a reader that went away (| head) needs no message
        _err(f"error: cannot write to standard output ({getattr(exc, 'strerror', None) or exc})")
    try:  # no second error when the interpreter flushes stdout at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # also io.UnsupportedOperation: not a file (a test's capture)
        pass


if __name__ == "__main__":
    sys.exit(main())
