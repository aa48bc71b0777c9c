"""Results in memory: what a study run returns (`StudyResult`), with one `CaseResult` per simulated
case. Plain data — NumPy arrays, dictionaries, the resolved study and the small picklable objects its
report needs (scenarios, parameters) — so a result pickles, compares with `==`, and travels to
another process. Files are made only by `StudyResult.save`, which writes exactly the files
`activegear run` writes (docs/study_format.md §7); no physics here.

Tables with units (docs/results.md): `StudyResult.to_dataframe()` (case × metric, a unit column),
`StudyResult.table` (a sweep's or a sensitivity study's rows, units in `DataFrame.attrs["units"]`),
`CaseResult.to_dataframe()` / `to_xarray()` (time × signal, units as attributes). The units come
from the typed records of models.records; pandas and xarray are optional (`pip install
activegear[tables]`) and imported only by these methods.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from activegear.models import records as units
from activegear.models.simulation import SimulationResult

from .formats import write_json, write_study, write_timeseries
from .report import drawing, insert_changes


TABLES_EXTRA = "pip install 'activegear[tables]'"


def _optional(module: str, what: str):
    """Import pandas or xarray for `what`, or one line naming the extra that installs it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ModuleNotFoundError(f"{what} needs {module}, which activegear itself does not: {TABLES_EXTRA}") from None


def metric_leaves(metrics: dict, prefix: str = ""):
    """(dotted path, value) of every number in a metrics.json mapping, in its order: list items by
    index (`modes.0.frequency_hz`); flags (bool), text and null are not numbers and are left out."""
    items = metrics.items() if isinstance(metrics, dict) else enumerate(metrics)
    for key, value in items:
        path = f"{prefix}{key}"
        if isinstance(value, (dict, list, tuple)):
            yield from metric_leaves(value, path + ".")
        elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
            yield path, float(value)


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

    @property
    def units(self) -> dict:
        """{column: unit} of `names` (models.records.column_unit; None for a column it does not know)."""
        return {name: units.column_unit(name) for name in self.names}

    def to_dataframe(self):
        """The time series as a pandas DataFrame indexed by t (s), the units in `.attrs["units"]`
        ({column: unit}, t included); needs pandas (pip install 'activegear[tables]')."""
        pd = _optional("pandas", "to_dataframe")
        frame = pd.DataFrame(self.columns, index=pd.Index(self.t, name="t"))
        frame.attrs["units"] = self.units
        return frame

    def to_xarray(self):
        """The time series as an xarray Dataset over the dimension t, one variable per signal, each
        with `attrs["units"]` (and t's, "s"); a column of unknown unit has no units attribute.
        Needs xarray (pip install 'activegear[tables]')."""
        xr = _optional("xarray", "to_xarray")
        known = self.units

        def attrs(name):
            return {"units": known[name]} if known[name] is not None else {}

        return xr.Dataset({name: ("t", np.asarray(values), attrs(name)) for name, values in self.columns.items()},
                          coords={"t": ("t", np.asarray(self.t), attrs("t"))})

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

    def case_metrics(self) -> dict:
        """{case: its metrics.json mapping}: a sweep's cases by their key (cases/<key>/metrics.json;
        failed cases have none), a compare's by name, a single-case study's one case (its name in
        `cases`, e.g. "main")."""
        if self.kind == "sweep":
            outcomes = {**self.context.get("outcomes", {}), self.context.get("base_key"): self.context.get("base_outcome")}
            return {key: o["metrics"] for key, o in outcomes.items() if key is not None and o and o.get("metrics")}
        found = {name: case.metrics for name, case in self.cases.items() if case.metrics}
        return found or {"": self.metrics}

    def to_dataframe(self):
        """One tidy table, one row per case and metric: columns `case`, `metric` (the dotted path of
        metrics.json, list items by index), `value` (float) and `unit` (models.records.unit_of; None
        where not known). Every number of each case's metrics.json (`case_metrics`); flags and
        text are not numbers and are left out. Needs pandas (pip install 'activegear[tables]')."""
        pd = _optional("pandas", "to_dataframe")
        rows = [(case, path, value, self._unit_of(metrics, path))
                for case, metrics in self.case_metrics().items() for path, value in metric_leaves(metrics)]
        return pd.DataFrame(rows, columns=["case", "metric", "value", "unit"])

    def _unit_of(self, metrics: dict, path: str) -> str | None:
        """unit_of, and inside a sensitivity study's `sensitivity` the units of its metrics and
        parameters (models.records.sensitivity_path_unit)."""
        if path.startswith("sensitivity.") and isinstance(metrics.get("sensitivity"), dict):
            from activegear.optimize.objectives import METRICS  # when used: it imports CasADi

            return units.sensitivity_path_unit(path[len("sensitivity."):], metrics["sensitivity"],
                                               {m: METRICS[m].unit for m in METRICS})
        parts = path.split(".")
        if parts[0] == "study_changes" and len(parts) >= 4 and parts[2].isdigit() and parts[3] in ("reference", "value"):
            entries = (metrics.get("study_changes") or {}).get(parts[1]) or []
            entry = entries[int(parts[2])] if int(parts[2]) < len(entries) else {}
            key = entry.get("key", "")
            # the study key's unit (a Table 1 symbol's, a time's); else the change's own, if it names one
            return units.parameter_unit(key) or entry.get("unit") or None
        return units.unit_of(path)

    @property
    def table(self):
        """A sweep's or a sensitivity study's table as a pandas DataFrame (docs/results.md).

        sweep: one row per case, the columns of sweep.csv (case, key, the swept study keys, status,
        reason, the chosen metrics by dotted path, the derived columns; `stage` after a refine), a
        failed case's metrics empty (NaN). sensitivity: one row per metric and parameter, as
        sensitivity.csv. `.attrs["units"]`: {column: unit} (None: not known); where a column's unit
        differs by row (a sensitivity's `value` is in its parameter's unit), `.attrs["unit_columns"]`
        names the column that holds it ({"value": "parameter_unit", ...}). Needs pandas."""
        pd = _optional("pandas", "result.table")
        if self.kind == "sweep":
            rows = self.context["rows"] + self.context.get("extra_rows", [])
            names = list(dict.fromkeys(k for r in rows for k in r))
            frame = pd.DataFrame([[r.get(n) for n in names] for r in rows], columns=names)
            frame.attrs["units"] = units.sweep_column_units(names, [a["key"] for a in self.context["axes"]])
            return frame
        if self.kind == "sensitivity":
            return _sensitivity_table(pd, self.metrics["sensitivity"])
        raise ValueError(f"result.table is for sweep and sensitivity studies; this is a {self.kind} study "
                         "(use result.to_dataframe())")

    def save(self, out, figures: bool = True, force: bool = False, progress=None) -> Path:
        """Write the output folder into `out` under the same rules as `activegear run --out`
        (activegear.runner.save_result, one implementation for both): written into a temporary
        folder beside `out` that replaces it whole, so no earlier file stays beside the new ones;
        `out` must be new, empty or an earlier run's folder (a run marker inside) unless
        `force=True`; '', '.', the working folder or a folder holding it, and files are refused
        (OutputFolderError, a StudyError: one line, nothing written). Returns `out` (absolute).
        Files: study.yaml, metrics.json, each case's timeseries.csv (and metrics.json in its
        folder), further JSON documents, report.md and figures/ (`figures=False`: report.md without
        them, nothing drawn), and the run marker. `progress`: as activegear.run's (None: the writing
        announced in a terminal or a notebook; False: silent)."""
        from .output_folder import save_result  # when used: keeps `import activegear.results` light

        return save_result(self, out, figures=figures, force=force, progress=progress)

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


def _sensitivity_table(pd, sensitivity: dict):
    """sensitivity.csv's rows with the units of each (models.records.sensitivity_units): a metric's
    (optimize.objectives.METRICS) and a parameter's as columns, since they change from row to row."""
    from activegear.optimize.objectives import METRICS  # when used: it imports CasADi

    known = units.sensitivity_units(sensitivity, {m: METRICS[m].unit for m in METRICS})
    frame = pd.DataFrame(sensitivity["rows"])
    if len(frame):
        frame["metric_unit"] = [known["metrics"].get(m) for m in frame["metric"]]
        frame["parameter_unit"] = [units.parameter_unit(p) for p in frame["parameter"]]
        if "derivative" in frame.columns:
            frame["derivative_unit"] = [units.quotient(m, p) for m, p in zip(frame["metric_unit"], frame["parameter_unit"])]
    frame.attrs["units"] = {c: known["columns"].get(c, units.NOT_A_QUANTITY if c.endswith("_unit") else None)
                            for c in frame.columns}
    frame.attrs["unit_columns"] = {c: u for c, u in known["unit_columns"].items() if c in frame.columns}
    return frame
