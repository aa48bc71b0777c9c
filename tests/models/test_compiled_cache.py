"""The persistent cache of compiled code (models/compiled.py, issue 10 item 1): a second process
compiles nothing, a damaged entry is rebuilt and never loaded, two processes compiling into an
empty cache at once both succeed, the key follows the flags, no compiler means interpreted with a
note, and derivatives compiled into the library give the uncompiled Function's gradient."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from activegear.models import compiled as C

pytestmark = pytest.mark.skipif(C.find_compiler() is None, reason="needs a C compiler")

# A small nonlinear block (seconds to compile, not minutes): the mechanism is the RK4 block's.
BLOCK = '''
import casadi as ca
x = ca.SX.sym("x", 2)
p = ca.SX.sym("p", 3)
xf = ca.vertcat(x[0] + 0.01 * (ca.sin(p[0] * x[1]) - p[1] * x[0]), x[1] + 0.01 * (p[2] * ca.cos(x[0]) - x[1] ** 3))
block = ca.Function("test_block", [x, p], [xf, ca.sumsqr(x)], ["x0", "p"], ["xf", "e"], {"cse": True})
'''
SCRIPT = BLOCK + '''
import json, sys
from activegear.models import compiled as C
f = C.compiled(block, derivatives=("reverse",), flags=("-O1",))
print(json.dumps({**C.counters(), "external": f.class_name() == "External",  # is_a("External") is False on CasADi 3.6
                  "value": [float(v) for v in f([0.3, -0.2], [1.5, 0.7, 2.0])[0].full().ravel()]}))
'''
scope: dict = {}
exec(BLOCK, scope)
block: ca.Function = scope["block"]
X0, P0 = [0.3, -0.2], [1.5, 0.7, 2.0]
EXPECTED = np.array(block(X0, P0)[0]).ravel()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache folder for this test, and nothing remembered from an earlier load."""
    folder = tmp_path / "cache"
    monkeypatch.setenv(C.CACHE_ENV, str(folder))
    monkeypatch.setattr(C, "_loaded", {})
    monkeypatch.setattr(C, "_note", [])
    monkeypatch.setattr(C, "_note_taken", [])
    return folder


def run_script():
    """Compile-or-load the block in a new process: its counters and the value it computes."""
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def valid_entries(folder):
    entries = C.cache_entries(str(folder))
    for path in entries:
        assert os.path.basename(path)[:-len(C.SUFFIX)].rsplit("-", 1)[1] == C._digest(path)
    return entries


def test_a_second_process_finds_the_block_in_the_cache(cache):
    first = run_script()
    assert first["compiles"] == 1 and first["hits"] == 0 and first["external"]
    second = run_script()
    assert second["compiles"] == 0 and second["hits"] == 1 and second["external"]
    np.testing.assert_allclose(second["value"], EXPECTED, rtol=1e-14)
    assert len(valid_entries(cache)) == 1
    assert not [n for n in os.listdir(cache) if not n.endswith(C.SUFFIX)]  # no temporary files left


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_a_damaged_entry_is_rebuilt_never_loaded(cache, damage):
    run_script()
    (path,) = C.cache_entries(str(cache))
    data = open(path, "rb").read()
    with open(path, "wb") as f:  # never loaded in this process: damaging it is safe here
        f.write(data[:len(data) // 2] if damage == "truncated" else os.urandom(len(data)))
    again = run_script()
    assert again["rebuilt"] == 1 and again["compiles"] == 1 and again["external"]
    np.testing.assert_allclose(again["value"], EXPECTED, rtol=1e-14)
    assert len(valid_entries(cache)) == 1
    assert run_script()["compiles"] == 0  # and the rebuilt entry is found


def test_two_processes_compiling_into_an_empty_cache_both_succeed(cache):
    procs = [subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outputs = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, outputs):
        assert p.returncode == 0, err
        result = json.loads(out.strip().splitlines()[-1])
        assert result["external"]
        np.testing.assert_allclose(result["value"], EXPECTED, rtol=1e-14)
    assert len(valid_entries(cache)) == 1  # the same compiler output: one entry, replaced atomically
    assert not [n for n in os.listdir(cache) if not n.endswith(C.SUFFIX)]
    assert run_script()["compiles"] == 0


def test_the_key_follows_the_flags_the_source_and_the_compiler(cache):
    code = C.source(block)
    compiler = C.find_compiler()
    key = C.cache_key(code, compiler, ["-O1"])
    assert C.cache_key(code, compiler, ["-O1"]) == key
    assert C.cache_key(code, compiler, ["-O2"]) != key
    assert C.cache_key(C.source(block, ("reverse",)), compiler, ["-O1"]) != key
    assert C.cache_key(code + " ", compiler, ["-O1"]) != key
    C.compiled(block, flags=("-O1",))
    C.compiled(block, flags=("-O0",))
    assert len(valid_entries(cache)) == 2 and C.counters()["compiles"] >= 2


def test_without_a_compiler_the_block_runs_interpreted_with_a_note(cache, monkeypatch):
    monkeypatch.setattr(C, "find_compiler", lambda: None)
    f = C.compiled(block, derivatives=("reverse",))
    assert f is block and not f.class_name() == "External"
    np.testing.assert_array_equal(np.array(f(X0, P0)[0]).ravel(), EXPECTED)
    note = C.compiled_note()
    assert note and "no C compiler" in note and "\n" not in note
    assert C.fresh_note() == note and C.fresh_note() is None  # shown once
    assert not cache.exists()


def test_a_failing_compile_runs_interpreted_and_leaves_nothing(cache):
    f = C.compiled(block, flags=("-fno-such-flag-for-activegear",))
    assert f is block
    assert "failed" in C.compiled_note()
    assert os.listdir(cache) == []


@pytest.mark.parametrize("derivative", ["reverse", "forward"])
def test_the_gradient_through_a_mapaccum_of_the_cached_block_is_the_uncompiled_one(cache, derivative):
    """Only the derivative compiled into the library is there: CasADi's AD through the map finds it
    (adj1_<name> or fwd1_<name>) and gives the uncompiled Function's gradient."""
    compiled = C.compiled(block, derivatives=(derivative,), flags=("-O1",))
    assert compiled.class_name() == "External"
    assert compiled.name_in() == block.name_in() and compiled.name_out() == block.name_out()
    for i in range(block.n_in()):
        assert compiled.sparsity_in(i) == block.sparsity_in(i)
    p = ca.MX.sym("p", 3)

    def gradient(f):
        xs, e = f.mapaccum("m", 200, [0], [0])(ca.DM(X0), ca.repmat(p, 1, 200))
        objective = ca.sumsqr(xs) + ca.sum2(e)
        return ca.Function("g", [p], [objective, ca.gradient(objective, p)])

    value, grad = (np.array(v) for v in gradient(compiled)(P0))
    value0, grad0 = (np.array(v) for v in gradient(block)(P0))
    np.testing.assert_allclose(value, value0, rtol=1e-12)
    np.testing.assert_allclose(grad, grad0, rtol=1e-10, atol=1e-10 * np.abs(grad0).max())


def test_the_fixed_path_from_the_cache_gives_the_interpreted_numbers(fokker):
    """The RK4 block through the cache (compiled or loaded) computes what CasADi's virtual machine
    computes from the same Function, to rounding."""
    from activegear.models.simulation import TimeGrid, passive_system, simulate

    def signal(t):
        t = np.asarray(t, float)
        return np.column_stack([0.01 * np.sin(40 * t), 0.02 * (1 - np.cos(30 * t)), 0.005 * t])

    grid = TimeGrid(0.04, 0.001)
    interpreted = simulate(passive_system(), signal, fokker.vector(), grid, "fixed", jit=False)
    compiled = simulate(passive_system(), signal, fokker.vector(), grid, "fixed", jit=True)
    assert compiled.solver["jit"] and not interpreted.solver["jit"]
    for name, column in interpreted.columns.items():
        scale = max(np.max(np.abs(column)), 1e-300)
        assert np.max(np.abs(compiled[name] - column)) <= 1e-12 * scale, name
