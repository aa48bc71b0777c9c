"""Runs that diverge are run failures, not finished results (issue 8, item 18), and the one-off
build of the integrator is a stage of its own with its time (item 14)."""
from __future__ import annotations

import re

import pytest

BUMP = "runway: {type: bumps, bumps: [{position: 1, length: 5, height: 0.02}]}\n"
EXPLODING = "kind: simulate\nname: exploding\ngear: {type: pid, actuator: {G: 1e12, coupling: paper}}\n" + BUMP


@pytest.mark.parametrize("integrator", ["cvodes", "fixed"])
def test_an_exploding_loop_exits_1_naming_the_time_and_writes_no_result(cli, tmp_path, integrator):
    study = tmp_path / "study.yaml"
    study.write_text(EXPLODING + f"simulation: {{duration: 0.1, integrator: {integrator}, jit: false}}\n")
    out = tmp_path / "out"
    code, _, err = cli("run", study, "--out", out, "--quiet")
    assert code == 1
    line = next(line for line in err.splitlines() if "diverged" in line)
    assert re.search(r"error: run failed: the run diverged at t = 0\.0\d+ s: \w+ reached ", line), line
    assert not (out / "metrics.json").exists() and not (out / "timeseries.csv").exists()


@pytest.mark.slow
def test_a_saturating_high_gain_loop_is_not_mistaken_for_a_divergence(cli, tmp_path):
    """PID gains 1e6 with valve sign −1 (the audit's case) under the consistent coupling: the valve
    limit holds the force, the record stays physical, and the bounds do not fire."""
    study = tmp_path / "study.yaml"
    study.write_text("kind: simulate\ngear: {type: pid, gains: {nose: {kp: 1e6, ki: 1e6, kd: 1e6}, "
                     "main: {kp: 1e6, ki: 1e6, kd: 1e6}}, actuator: {valve_sign: -1}}\n" + BUMP
                     + "simulation: {duration: 0.2, integrator: fixed, jit: false}\n")
    code, _, err = cli("run", study, "--out", tmp_path / "out", "--quiet")
    assert "diverged" not in err and code in (0, 1)  # 1 only for a stability verdict or lift-off, never a divergence
    assert (tmp_path / "out" / "metrics.json").exists()


def stages(err: str) -> list[str]:
    return [re.sub(r"^\[\s*[\d.]+ s\] ", "", line) for line in err.splitlines()]


@pytest.mark.slow
def test_the_build_is_a_stage_before_the_simulation(cli, tmp_path):
    study = tmp_path / "study.yaml"
    # a grid no other test builds, so that this process builds it here
    study.write_text("kind: simulate\n" + BUMP + "simulation: {duration: 0.043, integrator: fixed, jit: false}\n")
    code, _, err = cli("run", study, "--out", tmp_path / "out")
    assert code == 0
    lines = stages(err)
    built = next(i for i, line in enumerate(lines) if "the fixed-path RK4 block (passive_consistent, 8 steps of "
                                                       "0.125 ms per output interval) in " in line)
    simulated = next(i for i, line in enumerate(lines) if line.startswith("simulated 0.043 s with fixed in "))
    assert built < simulated and "with the build)" in lines[simulated]
    code, _, err = cli("run", study, "--out", tmp_path / "again")  # built already in this process: no stage
    assert code == 0 and not any("RK4 block" in line for line in stages(err))


@pytest.mark.slow
def test_the_jit_compilation_is_shown_with_its_time(cli, tmp_path):
    study = tmp_path / "study.yaml"
    study.write_text("kind: simulate\n" + BUMP + "simulation: {duration: 0.047, integrator: fixed, jit: true}\n")
    code, _, err = cli("run", study, "--out", tmp_path / "out")
    assert code == 0
    from activegear.models.simulation import compiler_available

    verb = "compiled" if compiler_available() else "built (not compiled"
    assert any(re.match(verb.replace("(", r"\(") + r".* the fixed-path RK4 block \(passive_consistent, .*\) in "
                        r"\d+\.\d s$", line) for line in stages(err)), err
