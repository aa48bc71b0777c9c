"""What a study kind is: the record each kind module exports as `KIND` (activegear.kinds lists them)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


def no_own_runways(data: dict) -> bool:
    """The default of Kind.own_runways: the study runs on its top-level runway."""
    return False


@dataclass(frozen=True)
class Kind:
    """name: the `kind:` value; fields: its extra top-level schema; prepare(data, parameters, checker)
    adds cross-field errors and returns what it built for the run (e.g. gear models), so that
    `validate` checks everything `run` uses; run(study, progress) -> activegear.results.StudyResult
    (in memory, no file I/O: its exit_code is 0 ok or 1 ran but did not succeed, and its `save`
    writes the output folder)."""

    name: str
    fields: dict
    prepare: Callable
    run: Callable
    description: str = ""
    # True when the study brings its own runways (compare's scenarios): the loader then does not
    # build or check the top-level runway, which no case runs on.
    own_runways: Callable = no_own_runways  # module-level functions only: a Study pickles
