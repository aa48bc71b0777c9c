"""Progress (activegear.progress, docs/study_format.md "Progress"): a long stage announces itself when
it starts and its end as one line; a bar on a terminal, lines otherwise, nothing quiet; compiles
(models.compiled.listeners) and IPOPT's iterations (optimize.nlp.iteration_listeners) reach the
run's Progress and nothing else; `activegear.run` shows progress in a terminal by default and
`progress=False` is silent; the numbers are the same with progress on and off."""
import copy
import dataclasses
import io
import json
import re
import time
import uuid

import casadi as ca
import numpy as np
import pytest

import activegear
from activegear import progress as P
from activegear.cli import main
from activegear.kinds import KINDS
from activegear.models import compiled as C
from activegear.optimize import nlp
from activegear.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_stage_lines_when_not_a_terminal():
    stream = io.StringIO()
    assert list(Progress(stream=stream).iterate(range(3), "seeds")) == [0, 1, 2]
    lines = stream.getvalue().splitlines()
    # each item announced as it starts (the second with the time the first took), then one closing line
    assert [line.split("] ", 1)[1] for line in lines[:2]] == ["seeds 1 of 3 …", "seeds 2 of 3 (the last took 0.0 s) …"]
    assert len(lines) == 4 and lines[-1].endswith("] seeds: 3 done")


def test_bar_on_a_terminal():
    stream = Terminal()
    assert list(Progress(stream=stream).iterate(range(3), "seeds")) == [0, 1, 2]
    assert "seeds 1 of 3" in stream.getvalue() and "/3 [" in stream.getvalue()  # a tqdm bar, then the stage line
    assert "seeds: 3 done" in stream.getvalue()


def test_starts_are_named_ipopt_starts_with_their_label():
    stream = io.StringIO()
    list(Progress(stream=stream).iterate([("zn_paper", 1), ("random_1", 2)], "starts"))
    assert "] IPOPT start 1 of 2 (zn_paper) …\n" in stream.getvalue()
    assert "] IPOPT start 2 of 2 (random_1) (the last took " in stream.getvalue()


def test_quiet_prints_nothing_but_always():
    stream = io.StringIO()
    progress = Progress(quiet=True, stream=stream)
    list(progress.iterate(range(3), "seeds"))
    progress.counter(2, "curves")()
    progress.stage("done")
    progress.begin("compiling")
    progress.update("iteration 3")
    with progress.listening("a run"):
        assert not C.listeners and not nlp.iteration_listeners  # a quiet run listens to nothing
    assert stream.getvalue() == ""
    progress.always("error: why")
    assert stream.getvalue() == "error: why\n"


def test_begin_is_a_start_line_before_the_end_line():
    stream = io.StringIO()
    progress = Progress(stream=stream)
    progress.begin("building the NLP", "about 90 s")
    progress.stage("NLP built in 0.0 s")
    first, second = stream.getvalue().splitlines()
    assert first.endswith("] building the NLP (about 90 s) …") and second.endswith("] NLP built in 0.0 s")


def test_a_deferred_start_line_only_for_a_stage_still_running():
    stream = io.StringIO()
    progress = Progress(stream=stream)
    progress.begin("short stage", after=0.3)
    progress.stage("short stage done")  # within 0.3 s: its start line is never written
    progress.begin("long stage", after=0.05)
    deadline = time.monotonic() + 5
    while "long stage" not in stream.getvalue() and time.monotonic() < deadline:
        time.sleep(0.01)
    progress.stage("long stage done")
    time.sleep(0.4)  # the short stage's timer would have fired by now
    lines = [line.split("] ", 1)[1] for line in stream.getvalue().splitlines()]
    assert lines == ["short stage done", "long stage …", "long stage done"]


def test_counter_announces_its_start():
    stream = io.StringIO()
    tick = Progress(stream=stream).counter(2, "G sweep")
    assert stream.getvalue().endswith("] G sweep: 2 to do …\n")
    tick()
    tick()
    assert stream.getvalue().splitlines()[-1].endswith("] G sweep: 2 done")


def test_updates_off_a_terminal_are_a_line_every_few_seconds(monkeypatch):
    monkeypatch.setattr(P, "UPDATE_EVERY_S", 3600.0)
    stream = io.StringIO()
    progress = Progress(stream=stream)
    for k in range(5):
        progress.update(f"iteration {k}")
    assert [line.split("] ", 1)[1] for line in stream.getvalue().splitlines()] == ["iteration 0"]


def test_updates_on_a_terminal_are_one_live_line():
    stream = Terminal()
    progress = Progress(stream=stream)
    progress.update("iteration 0")
    progress.update("iteration 1")
    progress.stage("solved")
    text = stream.getvalue()
    # each update overwrites the line; the stage line starts on the cleared line, not after the live one
    assert text.count("\n") == 1 and text.startswith("\r\x1b[K[")
    assert re.search(r"\] iteration 0\r\x1b\[K\[\s*[\d.]+ s\] iteration 1\r\x1b\[K\[\s*[\d.]+ s\] solved\n$", text), text


def test_finish_is_the_total_time():
    stream = io.StringIO()
    progress = Progress(stream=stream)
    progress.start -= 12.34  # as if the command had started 12.34 s ago
    progress.finish()
    line = stream.getvalue()
    assert line.endswith("] done in 12.3 s\n") and line.startswith("[  12.3")
    quiet = io.StringIO()
    Progress(quiet=True, stream=quiet).finish()
    assert quiet.getvalue() == ""


def test_timed_stage():
    stream = io.StringIO()
    progress = Progress(stream=stream)
    with progress.timed("compiled the RK4 block"):
        pass
    assert "] compiled the RK4 block in 0.0" in stream.getvalue() and stream.getvalue().endswith(" s\n")


def test_temporary_folder_is_shown_as_the_output_folder():
    stream = io.StringIO()
    progress = Progress(stream=stream)
    progress.show_path_as("/runs/.x.activegear-tmp-abcd1234", "/runs/x")
    progress.stage("wrote /runs/.x.activegear-tmp-abcd1234")
    progress.always("error: in /runs/.x.activegear-tmp-abcd1234/cases")
    assert stream.getvalue().splitlines()[0].endswith("] wrote /runs/x")
    assert stream.getvalue().splitlines()[1] == "error: in /runs/x/cases"


class Broken(io.StringIO):
    def __init__(self, error):
        super().__init__()
        self.error, self.writes = error, 0

    def write(self, text):
        self.writes += 1
        raise self.error


class BrokenTerminal(Broken):
    def isatty(self):
        return True


def test_a_broken_stream_never_stops_the_run():
    for error in (BrokenPipeError(32, "Broken pipe"), OSError(28, "No space left on device"), ValueError("closed")):
        stream = Broken(error)
        progress = Progress(stream=stream)
        progress.stage("one")
        progress.always("two")
        progress.begin("three")
        progress.update("four")
        assert list(progress.iterate(range(3), "seeds")) == [0, 1, 2]
        assert stream.writes == 1  # dropped after the first failure
        terminal = BrokenTerminal(error)
        progress = Progress(stream=terminal)
        assert list(progress.iterate(range(3), "seeds")) == [0, 1, 2]
        progress.update("five")


# --- the reports from below the app layer -----------------------------------------------------------

def _tiny_function():
    """A Function no other test compiles (a new name: a cache miss in this process and on disk)."""
    x = ca.SX.sym("x", 2)
    return ca.Function(f"tiny_{uuid.uuid4().hex[:8]}", [x], [ca.sin(x) * x[0]])


needs_compiler = pytest.mark.skipif(C.find_compiler() is None, reason="no C compiler")


@needs_compiler
def test_a_compile_is_announced_when_it_starts(tmp_path, monkeypatch):
    monkeypatch.setenv(C.CACHE_ENV, str(tmp_path))
    events = []
    stream = io.StringIO()
    progress = Progress(stream=stream)
    with progress.listening():
        C.listeners.append(lambda event, info: events.append((event, info["name"], stream.getvalue())))
        try:
            f = _tiny_function()
            C.compiled(f)
        finally:
            C.listeners.pop()
    assert not C.listeners and not nlp.iteration_listeners  # removed when the run ends
    (start, name, _), (end, _, seen_at_end) = events
    assert (start, end) == ("compile", "compiled") and name == f.name()
    # the start line was written before the compiler ended
    assert re.search(rf"\] compiling {f.name()} \(C source .* MB; not in the cache of compiled code: ", seen_at_end)
    assert seen_at_end.endswith(" …\n")


@needs_compiler
def test_a_failing_listener_does_not_stop_a_compile(tmp_path, monkeypatch):
    monkeypatch.setenv(C.CACHE_ENV, str(tmp_path))
    f = _tiny_function()
    before = C.counters()

    def broken(event, info):
        raise RuntimeError("a listener's bug")

    C.listeners.append(broken)
    try:
        g = C.compiled(f)
    finally:
        C.listeners.remove(broken)
    assert C.counters()["compiles"] == before["compiles"] + 1 and C.counters()["failures"] == before["failures"]
    assert len(C.cache_entries(str(tmp_path))) == 1
    x = np.array([0.3, -1.2])
    # compiled C against CasADi's virtual machine: a few operations on O(1) values, a few ulps
    assert np.allclose(np.array(g(x)).ravel(), np.array(f(x)).ravel(), rtol=1e-14, atol=1e-15)


def _rosenbrock():
    x = ca.MX.sym("x", 2)
    return {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, "g": x[0] + x[1]}


def test_the_iteration_callback_reports_and_changes_nothing():
    """optimize.nlp's iteration callback on IPOPT as optimize.nlp sets it up (L-BFGS): the same
    iterates to the bit, as many iterations, and one report per iteration (0 the start point)."""
    options = {"ipopt": {**nlp.DEFAULT_IPOPT}, "print_time": False}
    plain = ca.nlpsol("plain", "ipopt", _rosenbrock(), options)
    callback = nlp._IterationCallback("test_iterations", 2, 1)
    watched = ca.nlpsol("watched", "ipopt", _rosenbrock(),
                        {**options, "iteration_callback": callback, "iteration_callback_ignore_errors": True})
    seen = []
    nlp.iteration_listeners.append(seen.append)
    nlp.iteration_listeners.append(lambda info: 1 / 0)  # a listener's error is ignored
    try:
        a = plain(x0=[-1.0, 1.0], ubg=1.5)
        b = watched(x0=[-1.0, 1.0], ubg=1.5)
    finally:
        del nlp.iteration_listeners[-2:]
    assert np.array_equal(np.array(a["x"]), np.array(b["x"]))  # bitwise: the same computation, only read
    n = watched.stats()["iter_count"]
    assert n == plain.stats()["iter_count"] and watched.stats()["success"]
    assert [s["iteration"] for s in seen] == list(range(n + 1))
    assert seen[0]["objective"] == pytest.approx(4.0, rel=1e-15)  # f(−1, 1) = 4, exactly representable
    assert seen[-1]["objective"] == float(b["f"])


def test_iterations_reach_the_progress_as_ipopt_start_k_of_n():
    stream = io.StringIO()
    progress = Progress(stream=stream)
    with progress.listening():
        for _ in progress.iterate([("zn_paper", 0), ("random_1", 0)], "starts"):
            for listener in nlp.iteration_listeners:
                listener({"iteration": 14, "objective": 0.125})
    assert "] IPOPT start 1 of 2 (zn_paper): iteration 14, objective 0.125\n" in stream.getvalue()
    assert not nlp.iteration_listeners


# --- the command line --------------------------------------------------------------------------------

TINY = ("kind: simulate\nsimulation: {duration: 0.5}\n"
        "runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\n")


@dataclasses.dataclass
class _SlowWriter:
    """A stand-in result whose figures take `seconds` to write (a stage made slow)."""

    seconds: float
    exit_code: int = 0

    def write_files(self, out, figures=True):
        (out / "study.yaml").write_text("kind: simulate\n")
        time.sleep(self.seconds)
        (out / "figures").mkdir()
        (out / "figures" / "one.png").write_bytes(b"")


def _offsets(err: str) -> list[tuple[float, str]]:
    return [(float(m.group(1)), m.group(2)) for m in re.finditer(r"^\[\s*([\d.]+) s\] (.*)$", err, re.M)]


def assert_every_long_stage_announced(err: str, longer_than: float = 1.0) -> None:
    """The oracle of "a line at the start of every stage longer than 1 s": wherever more than
    `longer_than` s pass between two lines, the first is a start line (ends in …) or a live update."""
    lines = _offsets(err)
    for (t0, first), (t1, second) in zip(lines, lines[1:]):
        if t1 - t0 > longer_than:
            assert first.endswith(" …") or ": iteration " in first, f"{t1 - t0:.1f} s unannounced after {first!r}"


@needs_compiler
def test_the_command_announces_a_compile_and_the_figures_before_they_end(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(C.CACHE_ENV, str(tmp_path / "cache"))
    f = _tiny_function()

    def run(study, progress):
        C.compiled(f)
        return _SlowWriter(1.2)

    monkeypatch.setitem(KINDS, "simulate", dataclasses.replace(KINDS["simulate"], run=run))
    (tmp_path / "tiny.yaml").write_text(TINY)
    capsys.readouterr()
    assert main(["run", str(tmp_path / "tiny.yaml"), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    texts = [text for _, text in _offsets(err)]
    compile_line = next(i for i, t in enumerate(texts) if t.startswith(f"compiling {f.name()} (C source "))
    writing = texts.index("writing report.md and the figures …")
    assert compile_line < writing < texts.index(f"wrote {tmp_path / 'out'} (1 figure)")
    assert_every_long_stage_announced(err)
    assert not C.listeners and not nlp.iteration_listeners
    # --quiet keeps its meaning: nothing on stderr
    capsys.readouterr()
    assert main(["run", str(tmp_path / "tiny.yaml"), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


# --- from Python -------------------------------------------------------------------------------------

PASSIVE = {"name": "progress_test", "kind": "simulate", "gear": {"type": "passive"},
           "runway": {"type": "bumps", "bumps": [{"position": 5, "length": 2, "height": 0.01}]},
           "simulation": {"duration": 0.3}}


def test_progress_must_be_a_progress_or_a_bool():
    study = activegear.load(PASSIVE)
    with pytest.raises(activegear.StudyError) as error:
        activegear.run(study, progress="yes")
    assert error.value.lines == ["run: progress: expected True, False, None (shown in a terminal or a notebook) "
                                 "or an activegear.progress.Progress, got str"]


def test_silent_drops_even_the_lines_of_always():
    stream = io.StringIO()
    progress = Progress(quiet=True, stream=stream, always=False)
    progress.always("error: no start gave an accepted optimum")
    progress.stage("one")
    assert stream.getvalue() == ""


def test_auto_is_shown_in_a_terminal_and_quiet_elsewhere(monkeypatch):
    monkeypatch.setattr("sys.stderr", Terminal())
    assert not Progress.auto().quiet and not Progress.auto().notebook
    monkeypatch.setattr("sys.stderr", io.StringIO())
    assert Progress.auto().quiet and Progress.auto().shows_always  # a script's log, a test: as --quiet
    assert not P.in_notebook()


def _without_times(value):
    """`value` (metrics, JSON documents) without its wall-clock times, arrays as lists."""
    if isinstance(value, dict):
        return {k: _without_times(v) for k, v in value.items() if k not in ("wall_s", "build_s")}
    if isinstance(value, (list, tuple)):
        return [_without_times(v) for v in value]
    if isinstance(value, np.ndarray):
        return _without_times(value.tolist())
    return value.item() if isinstance(value, np.generic) else value


@pytest.mark.slow
def test_run_from_python_shows_progress_in_a_terminal_and_is_silent_with_false(monkeypatch, capsys):
    study = activegear.load(PASSIVE)
    capsys.readouterr()
    quiet = activegear.run(study, progress=False)
    assert capsys.readouterr() == ("", "")
    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    shown = activegear.run(study)  # the default in a terminal
    monkeypatch.undo()
    assert "] simulated 0.3 s with exact" in terminal.getvalue()
    assert _without_times(quiet.metrics) == _without_times(shown.metrics)
    assert all(np.array_equal(quiet[c], shown[c]) for c in quiet.case.names)  # the same computation, bitwise



def test_save_announces_its_writing_before_it_ends_and_is_silent_with_false(tmp_path, monkeypatch, capsys):
    """StudyResult.save says `writing <folder>: report.md and the figures …` when it starts (drawing is
    the long part) and `wrote <folder>` when it ends, in a terminal by default; progress=False is silent;
    the files are the same either way."""
    result = activegear.run(activegear.load(PASSIVE), progress=False)
    capsys.readouterr()
    result.save(tmp_path / "quiet", progress=False)
    assert capsys.readouterr() == ("", "")
    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    result.save(tmp_path / "shown")
    monkeypatch.undo()
    lines = terminal.getvalue().replace("\r", "\n").splitlines()
    start = next(i for i, line in enumerate(lines) if f"writing {tmp_path / 'shown'}: report.md and the figures" in line)
    end = next(i for i, line in enumerate(lines) if f"] wrote {tmp_path / 'shown'}" in line)
    assert start < end
    assert "activegear-tmp" not in terminal.getvalue()  # the temporary folder is shown as the folder it becomes
    assert (tmp_path / "quiet" / "metrics.json").read_bytes() == (tmp_path / "shown" / "metrics.json").read_bytes()

OPTIMIZE = {
    "name": "progress_optimize", "kind": "optimize_gains", "gear": {"type": "pid", "gains": "zn_paper"},
    "runway": {"type": "paper_bumps", "bumps": [{"gear": "right", "height": 0.03, "start": 0.1, "duration": 0.3}]},
    "simulation": {"duration": 0.6, "output_dt": 0.001},
    "optimize": {"objective": {"a_w_z": 1.0}, "starts": ["zn_paper"], "random_starts": 1, "max_iter": 5},
}


@pytest.mark.slow
def test_the_command_announces_the_nlp_and_each_ipopt_start_and_the_numbers_do_not_change(tmp_path, capsys,
                                                                                          monkeypatch):
    import yaml

    monkeypatch.setattr(P, "UPDATE_EVERY_S", 0.0)  # every iteration a line (off a terminal)
    path = tmp_path / "optimize.yaml"
    path.write_text(yaml.safe_dump(OPTIMIZE))
    capsys.readouterr()
    code = main(["run", str(path), "--out", str(tmp_path / "shown")])
    err = capsys.readouterr().err
    texts = [text for _, text in _offsets(err)]
    assert_every_long_stage_announced(err)
    building = next(i for i, t in enumerate(texts) if t.startswith("building the NLP (6 decisions, 2 start(s))"))
    built = next(i for i, t in enumerate(texts) if t.startswith("NLP built in "))
    compiled_lines = [i for i, t in enumerate(texts) if t.startswith("compiling the fixed-path RK4 block ")]
    assert building < built and all(building < i < built for i in compiled_lines)
    first = texts.index("IPOPT start 1 of 2 (zn_paper) …")
    ended = next(i for i, t in enumerate(texts) if t.startswith("start zn_paper: "))
    iterations = [t for t in texts[first:ended] if t.startswith("IPOPT start 1 of 2 (zn_paper): iteration ")]
    assert built < first < ended and len(iterations) >= 2
    assert iterations[0].startswith("IPOPT start 1 of 2 (zn_paper): iteration 0, objective ")
    assert next(i for i, t in enumerate(texts) if t.startswith("IPOPT start 2 of 2 (random_1) (the last took ")) > ended
    assert texts.index("writing report.md and the figures …") < next(i for i, t in enumerate(texts)
                                                                        if t.startswith("wrote "))
    # the same numbers with progress off (--quiet: no listener at all)
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(tmp_path / "quiet"), "--quiet"]) == code
    assert capsys.readouterr().err.count("\n") <= 1  # at most the line saying why the run did not succeed
    for name in ("metrics.json", "optimization.json"):
        shown, quiet = (json.loads((tmp_path / folder / name).read_text()) for folder in ("shown", "quiet"))
        assert _without_times(shown) == _without_times(quiet), name  # bitwise: progress only reads


@pytest.mark.slow
def test_the_numbers_are_those_of_ipopt_without_the_callback(monkeypatch, capsys):
    """optimize.nlp's solvers with the iteration callback against the same solvers built without it
    (nlpsol's options stripped of it): every start's iterates and optimum the same to the bit."""
    study = activegear.load(copy.deepcopy(OPTIMIZE))
    shown = activegear.run(study, progress=Progress(stream=io.StringIO()))
    real = ca.nlpsol

    def without_callback(name, plugin, oracle, options):
        options = {k: v for k, v in options.items() if not k.startswith("iteration_callback")}
        return real(name, plugin, oracle, options)

    monkeypatch.setattr(nlp.ca, "nlpsol", without_callback)
    capsys.readouterr()
    plain = activegear.run(activegear.load(copy.deepcopy(OPTIMIZE)), progress=False)
    assert capsys.readouterr() == ("", "") and plain.exit_code == shown.exit_code  # silent, even for exit 1
    a, b = (r.documents["optimization.json"]["solver"]["starts"] for r in (shown, plain))
    assert _without_times(a) == _without_times(b)
    assert [s["iterations"] for s in a] == [s["iterations"] for s in b] and all(s["iterations"] > 0 for s in a)


def test_the_process_compiling_ahead_reports_nothing(tmp_path):
    """activegear.compile_ahead's forked process drops the run's compile listeners (a notebook's
    widgets belong to the run's process); the run's own listener stays."""
    from activegear.compile_ahead import compiling_ahead

    seen = tmp_path / "listeners"
    with Progress(stream=io.StringIO()).listening():
        with compiling_ahead([lambda: seen.write_text(str(len(C.listeners)))]) as process:
            if process is None:
                pytest.skip("no fork here: nothing is compiled ahead")
            deadline = time.monotonic() + 30
            while not (seen.exists() and seen.read_text()) and time.monotonic() < deadline:
                time.sleep(0.02)
        assert len(C.listeners) == 1
    assert seen.read_text() == "0"
