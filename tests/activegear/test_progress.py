"""Progress on stderr (docs/study_format.md): a bar on a terminal, one line per stage otherwise, none quiet."""
import io

from activegear.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_stage_lines_when_not_a_terminal():
    stream = io.StringIO()
    assert list(Progress(stream=stream).iterate(range(3), "seeds")) == [0, 1, 2]
    assert stream.getvalue().count("\n") == 1 and "seeds: 3 done" in stream.getvalue()


def test_bar_on_a_terminal():
    stream = Terminal()
    assert list(Progress(stream=stream).iterate(range(3), "seeds")) == [0, 1, 2]
    assert "seeds:" in stream.getvalue() and "/3 [" in stream.getvalue()  # a tqdm bar, then the stage line
    assert "seeds: 3 done" in stream.getvalue()


def test_quiet_prints_nothing_but_always():
    stream = io.StringIO()
    progress = Progress(quiet=True, stream=stream)
    list(progress.iterate(range(3), "seeds"))
    progress.stage("done")
    assert stream.getvalue() == ""
    progress.always("error: why")
    assert stream.getvalue() == "error: why\n"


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
        assert list(progress.iterate(range(3), "seeds")) == [0, 1, 2]
        assert stream.writes == 1  # dropped after the first failure
        terminal = BrokenTerminal(error)
        assert list(Progress(stream=terminal).iterate(range(3), "seeds")) == [0, 1, 2]
