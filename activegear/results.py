"""Results in memory: what a study run returns (`StudyResult`), with one `CaseResult` per simulated
case. Plain data — NumPy arrays, dictionaries, the resolved study and the small picklable objects its
report needs (scenarios, parameters) — so a result pickles, compares with `==`, and travels to
another process. Files are made only by `StudyResult.save`, which writes exactly the files
`activegear run` writes (docs/study_format.md §7); no physics here.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from activegear.models.simulation import SimulationResult

from .formats import write_json, write_study, write_timeseries
from .report import drawing, insert_changes


def _same(a, b) -> bool:
    """Deep equality of plain data holding NumPy arrays (NaN equal to NaN)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype.kind == b.dtype.kind and bool(
            np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True
    return a == b


@dataclass(eq=False)
class CaseResult(SimulationResult):
    """One simulated case: its time series (`t`, `columns`: name -> array over t, in SI units as
    docs/study_format.md lists them; `case["bounce_acc"]`), its `metrics` (what metrics.json holds),
    its resolved `settings` (the gear as built, the runway and simulation sections) and the `solver`
    record. `folder`: where `save` writes its timeseries.csv and metrics.json inside the output folder
    ("" for the top level, "cases/<name>" in a compare), or None for a case kept only in memory (the
    candidates an optimisation compares)."""

    metrics: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    folder: str | None = ""

    @classmethod
    def of(cls, result: SimulationResult, metrics: dict | None = None, settings: dict | None = None,
           folder: str | None = "") -> "CaseResult":
        return cls(result.t, result.columns, result.solver, metrics or {}, settings or {}, folder)

    @property
    def names(self) -> list[str]:
        """The column names, `t` first."""
        return ["t", *self.columns]

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"no column {name!r} (columns: {', '.join(self.columns)})") from None

    def to_dataframe(self):
        """The time series as a pandas DataFrame indexed by t (s); needs pandas, which activegear
        itself does not."""
        try:
            import pandas as pd  # optional: only this method needs it
        except ModuleNotFoundError:
            raise ModuleNotFoundError("to_dataframe needs pandas (pip install pandas); the columns are "
                                      "NumPy arrays in case.columns") from None
        return pd.DataFrame(self.columns, index=pd.Index(self.t, name="t"))

    def __eq__(self, other) -> bool:
        if not isinstance(other, CaseResult):
            return NotImplemented
        return all(_same(getattr(self, k), getattr(other, k))
                   for k in ("t", "columns", "solver", "metrics", "settings", "folder"))


@dataclass(eq=False)
class StudyResult:
    """What `activegear.run(study)` returns.

    study: the resolved study (as study.yaml holds it); kind: its kind; exit_code: 0 success, 1 the
    study ran but did not succeed (docs/study_format.md §6); metrics: the top-level metrics.json;
    cases: name -> CaseResult; documents: further JSON files by name (e.g. optimization.json);
    context: the picklable objects the report and figures are drawn from (scenarios, parameters);
    writer: the kind's function (out, result) that writes report.md and figures/ — a module-level
    function, so it pickles by reference.
    """

    study: dict
    kind: str
    exit_code: int
    metrics: dict
    cases: dict
    writer: Callable
    documents: dict = field(default_factory=dict)
    context: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.study["name"]

    @property
    def case(self) -> CaseResult:
        """The one case written at the top of the output folder (simulate, zn_tune, optimize)."""
        top = [c for c in self.cases.values() if c.folder == ""]
        if len(top) != 1:
            raise KeyError(f"this {self.kind} result has {len(self.cases)} cases: pick one of result.cases "
                           f"({', '.join(self.cases)})")
        return top[0]

    def __getitem__(self, name: str) -> np.ndarray:
        """A column of the single case (`result["bounce_acc"]`); with several cases use result.cases."""
        return self.case[name]

    def save(self, out, figures: bool = True, force: bool = False) -> Path:
        """Write the output folder into `out` under the same rules as `activegear run --out`
        (activegear.runner.save_result, one implementation for both): written into a temporary
        folder beside `out` that replaces it whole, so no earlier file stays beside the new ones;
        `out` must be new, empty or an earlier run's folder (a run marker inside) unless
        `force=True`; '', '.', the working folder or a folder holding it, and files are refused
        (OutputFolderError, a StudyError: one line, nothing written). Returns `out` (absolute).
        Files: study.yaml, metrics.json, each case's timeseries.csv (and metrics.json in its
        folder), further JSON documents, report.md and figures/ (`figures=False`: report.md without
        them, nothing drawn), and the run marker."""
        from .output_folder import save_result  # when used: keeps `import activegear.results` light

        return save_result(self, out, figures=figures, force=force)

    def write_files(self, folder: Path, figures: bool = True) -> None:
        """Write the output folder's files into `folder` as it is, with no folder rules: the runner
        calls it on its temporary folder only (use `save`)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_study(folder / "study.yaml", self.study)
        for case in self.cases.values():
            if case.folder is None:
                continue
            write_timeseries(folder / case.folder / "timeseries.csv", case)
            if case.folder:
                write_json(folder / case.folder / "metrics.json", case.metrics)
        write_json(folder / "metrics.json", self.metrics)
        for name, document in self.documents.items():
            write_json(folder / name, document)
        with drawing(figures):
            self.writer(folder, self)
        insert_changes(folder / "report.md", self.metrics.get("study_changes"))

    def __eq__(self, other) -> bool:
        if not isinstance(other, StudyResult):
            return NotImplemented
        return (self.writer is other.writer and self.cases.keys() == other.cases.keys()
                and all(self.cases[k] == other.cases[k] for k in self.cases)
                and all(_same(getattr(self, k), getattr(other, k))
                        for k in ("study", "kind", "exit_code", "metrics", "documents")))
