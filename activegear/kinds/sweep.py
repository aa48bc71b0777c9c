"""`sweep`: placeholder (issue 13) — being written; not usable yet."""
from __future__ import annotations

from .kind import Kind

FIELDS: dict = {}


def prepare(data: dict, parameters, checker) -> dict:
    checker.error("kind", "the sweep kind is not available yet")
    return {}


def run(study, progress):
    raise NotImplementedError("sweep")


KIND = Kind("sweep", FIELDS, prepare, run, "placeholder")
