"""The optimisation kinds as a user meets them (issue 11's speed figures), in one run, printed as
JSON: each shipped optimisation study run twice in this process into the same cache of compiled
code (`first`: blocks compiled or loaded from the cache as found; `warm`: everything built and
loaded), with the NLP's build time, each start's IPOPT iterations and wall time, and the time per
iteration. Nothing is asserted: tests never time anything.

Run from the repository root:  python -m benchmarks.bench_optimize [--out FILE.json] [--studies a,b]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import activegear

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ("optimize_gains_bump", "optimize_design", "optimize_gains_random")


def one(stem: str) -> dict:
    study = activegear.load(ROOT / "studies" / f"{stem}.yaml")
    began = time.perf_counter()
    result = activegear.run(study)
    wall = time.perf_counter() - began
    o = result.documents["optimization.json"]
    starts = [{"start": s["start"], "status": s["status"], "iterations": s["iterations"], "wall_s": s["wall_s"],
               "s_per_iteration": s["wall_s"] / max(s["iterations"], 1), "accepted": s.get("accepted")}
              for s in o["solver"]["starts"]]
    return {"wall_s": wall, "exit_code": result.exit_code, "nlp_build_s": o["solver"]["build_s"], "starts": starts,
            "objective": o["objective"], "nlp_relative_gap": o["nlp_relative_gap"]}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path)
    parser.add_argument("--studies", default=",".join(STUDIES))
    args = parser.parse_args(argv)
    out = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                       "cores": os.cpu_count()}, "studies": {}}
    for stem in args.studies.split(","):
        out["studies"][stem] = {"first": one(stem), "warm": one(stem)}
    text = json.dumps(out, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
