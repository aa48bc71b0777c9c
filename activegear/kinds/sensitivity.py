"""`sensitivity`: placeholder (issue 13) — being written; not usable yet."""
from __future__ import annotations

from .kind import Kind

FIELDS: dict = {}


def prepare(data: dict, parameters, checker) -> dict:
    checker.error("kind", "the sensitivity kind is not available yet")
    return {}


def run(study, progress):
    raise NotImplementedError("sensitivity")


KIND = Kind("sensitivity", FIELDS, prepare, run, "placeholder")
