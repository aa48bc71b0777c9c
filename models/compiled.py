"""A persistent cache of compiled CasADi Functions (issue 10, items 1 and 5).

What it is for. CasADi's own JIT compiles a Function anew in every process (the RK4 blocks of the
fixed path took ~45 % of a study's time in gcc; the reverse-mode block that nlpsol differentiates
through, 20 s). `compiled(f)` instead generates f's C source (with the derivative Functions asked
for), and keeps the shared library in the user's cache folder, keyed by a sha256 of that source, the
compiler (path and `--version` first line), the flags, the CasADi version and the platform/CPU; it
is loaded with `casadi.external`, which finds the derivatives by CasADi's naming (`adj1_<name>`,
`fwd<n>_<name>`), so a `mapaccum`'s reverse over the block calls compiled code too.

Cache folder: $ACTIVEGEAR_CACHE_DIR, else `platformdirs.user_cache_dir("activegear")` (XDG on
Linux). An entry is one file `<name>-<key>-<digest>.so`, `digest` the first 16 hex digits of the
sha256 of its bytes; it is compiled in a private temporary folder inside the cache folder and
renamed into place (`os.replace`), so two processes compiling the same block at once both end
with a valid entry, and a truncated, corrupt or foreign file fails the digest check, is deleted
and rebuilt, never loaded. Forward derivatives: CasADi uses `fwdN_<name>` only when `fwd1_<name>`
is in the library too.

The one module of models/ that touches files, and only its own cache folder.

Announcing a compile. `listeners` is a list of callables `listener(event, info)` the app layer
registers (activegear.progress): "compile" just before the compiler runs on a cache miss (info: `name`,
the Function's name, and `source_bytes`, the C source's size), "compiled" after it (`name`,
`source_bytes`, `seconds`, `ok`), and "wait" when another live process is compiling the same entry
and this one waits for it (`name`). A listener that raises is ignored: it never stops a compile.

What it must not do: print or log (the app layer shows `compiled_note()` once), load a file whose
digest does not match, leave temporary files behind on success or failure, or change a Function's
numbers: without a C compiler, or when compiling fails, `compiled` returns the Function as given
(interpreted by CasADi's virtual machine) and records one line for `compiled_note()`.
"""
from __future__ import annotations

import glob
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from functools import lru_cache

import casadi as ca

CACHE_ENV = "ACTIVEGEAR_CACHE_DIR"
SUFFIX = ".so"  # dlopen takes any name; one suffix on every platform keeps `cache info` simple
TEMP_PREFIX = ".compiling-"  # a compile's private folder inside the cache folder
# Bump when the entry layout or the way a key is built changes: old entries are then never hit.
FORMAT = "1"
DERIVATIVES = ("reverse", "forward")  # 1 direction each; "forwardN" for N directions

_counts = {"compiles": 0, "hits": 0, "rebuilt": 0, "failures": 0, "compile_s": 0.0}
# A compile killed outright (SIGKILL, power loss) cannot remove its private folder: the next
# compile into the same cache folder removes those whose process is gone, or older than this.
STALE_S = 24 * 3600.0
_note: list[str] = []
_note_taken: list[bool] = []
_loaded: dict[str, ca.Function] = {}
listeners: list = []  # callables listener(event: str, info: dict), see the module docstring


def _tell(event: str, **info) -> None:
    """Call every listener with (event, info); a listener's error is ignored (it only reports)."""
    for listener in list(listeners):
        try:
            listener(event, info)
        except Exception:  # noqa: BLE001 - reporting never changes what is compiled
            pass


def cache_dir() -> str:
    """The cache folder (not created here): $ACTIVEGEAR_CACHE_DIR, else the user's cache folder."""
    folder = os.environ.get(CACHE_ENV)
    if folder:
        return os.path.abspath(os.path.expanduser(folder))
    try:
        import platformdirs
    except ImportError:  # a dependency of the project; the XDG default if it is missing
        return os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "activegear")
    return platformdirs.user_cache_dir("activegear", appauthor=False)


def find_compiler() -> str | None:
    """Path of the C compiler: $CC if set and found, else gcc, else cc; None when there is none."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        path = shutil.which(name) if name else None
        if path:
            return path
    return None


@lru_cache(maxsize=None)
def _compiler_version(path: str) -> str:
    try:
        out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.splitlines()[0].strip() if out.strip() else "unknown"


@lru_cache(maxsize=None)
def _cpu() -> str:
    """The CPU model (-march=native code is only valid on it), best effort."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("model name", "cpu model", "Processor")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def counters() -> dict:
    """This process's counts: compiler invocations, cache hits, entries found bad and rebuilt, and
    the seconds spent compiling."""
    return dict(_counts)


def compiled_note() -> str | None:
    """One line for the app layer to show when a Function that should have been compiled runs
    interpreted (no C compiler, or compiling failed); None when everything asked for compiled."""
    return _note[0] if _note else None


def fresh_note() -> str | None:
    """`compiled_note()` the first time it is asked for after it was recorded, else None: the app
    layer shows the line once per process."""
    if _note and not _note_taken:
        _note_taken.append(True)
        return _note[0]
    return None


def _derivative_functions(function: ca.Function, derivatives) -> list[ca.Function]:
    out = []
    for d in derivatives:
        if d == "reverse":
            out.append(function.reverse(1))
        elif d.startswith("forward") and (d == "forward" or d[7:].isdigit()):
            out.append(function.forward(int(d[7:] or 1)))
        else:
            raise ValueError(f"unknown derivative {d!r}: one of {DERIVATIVES} or 'forwardN'")
    return out


def source(function: ca.Function, derivatives=()) -> str:
    """The C source of `function` and its derivatives, as `compiled` builds it."""
    cg = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False})
    cg.add(function)
    for d in _derivative_functions(function, derivatives):
        cg.add(d)
    return cg.dump()


def cache_key(code: str, compiler: str, flags) -> str:
    """sha256 of everything the library depends on."""
    parts = [FORMAT, code, compiler, _compiler_version(compiler), " ".join(flags), ca.__version__,
             sys.platform, platform.system(), platform.machine(), _cpu()]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()


def _digest(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


def _valid_entry(folder: str, stem: str) -> str | None:
    """Path of a valid entry of `stem` (name-key), deleting any that fails its digest."""
    for path in sorted(glob.glob(os.path.join(glob.escape(folder), glob.escape(stem) + "-*" + SUFFIX))):
        expected = os.path.basename(path)[len(stem) + 1:-len(SUFFIX)]
        try:
            ok = _digest(path) == expected
        except OSError:
            continue
        if ok:
            return path
        _counts["rebuilt"] += 1
        try:
            os.remove(path)
        except OSError:
            pass
    return None


def _compile(code: str, compiler: str, flags, folder: str, stem: str) -> str:
    """Compile `code` into a new entry of `stem`; returns its path. Raises on failure."""
    os.makedirs(folder, exist_ok=True)
    remove_stale_compiles(folder)
    # A private folder per compile, the file names fixed within it: the compiler's output does not
    # depend on which process made it (one entry when two compile at once), and nothing is shared.
    # Its name carries the process id, so that a later compile can tell a dead one's leftovers.
    work = tempfile.mkdtemp(prefix=f"{TEMP_PREFIX}{os.getpid()}-", dir=folder)
    c_file, so_file = os.path.join(work, f"{stem}.c"), os.path.join(work, f"{stem}{SUFFIX}")
    try:
        with open(c_file, "w", encoding="utf-8") as f:
            f.write(code)
        name = stem.rsplit("-", 1)[0]
        _tell("compile", name=name, source_bytes=len(code))
        start = time.perf_counter()
        _counts["compiles"] += 1
        done = subprocess.run([compiler, *flags, "-shared", "-fPIC", c_file, "-o", so_file, "-lm"],
                              capture_output=True, text=True)
        seconds = time.perf_counter() - start
        _counts["compile_s"] += seconds
        _tell("compiled", name=name, source_bytes=len(code), seconds=seconds, ok=done.returncode == 0)
        if done.returncode != 0:
            lines = (done.stderr or done.stdout).strip().splitlines()
            raise RuntimeError(lines[-1] if lines else f"{os.path.basename(compiler)} exited with {done.returncode}")
        final = os.path.join(folder, f"{stem}-{_digest(so_file)}{SUFFIX}")
        os.replace(so_file, final)  # atomic: a reader sees no entry or a whole one
        return final
    finally:
        shutil.rmtree(work, ignore_errors=True)


def compiled(function: ca.Function, *, derivatives=(), flags=("-O2",)) -> ca.Function:
    """`function` (an SX or MX Function that CasADi can code-generate) as compiled code from the
    cache, compiled on a miss; same name, inputs, outputs and sparsity. `derivatives`: derivative
    Functions compiled into the same library, found by CasADi when it differentiates the result:
    "reverse" (adj1_<name>: gradients, nlpsol's grad_f), "forward" / "forwardN" (fwdN_<name>). A
    derivative not included cannot be taken of the result. `flags`: compiler flags (part of the
    key). Without a C compiler, or when compiling fails, returns `function` unchanged and records
    the note of `compiled_note()`."""
    derivatives, flags = tuple(derivatives), tuple(flags)
    compiler = find_compiler()
    if compiler is None:
        _remember("no C compiler found: compiled blocks run interpreted (slower; set CC or install gcc)")
        return function
    code = source(function, derivatives)
    key = cache_key(code, compiler, flags)
    if key in _loaded:
        _counts["hits"] += 1
        return _loaded[key]
    folder = cache_dir()
    stem = f"{function.name()}-{key[:32]}"
    try:
        path = _valid_entry(folder, stem) or _peer_entry(folder, stem)
        if path is not None:
            _counts["hits"] += 1
        else:
            path = _compile(code, compiler, flags, folder, stem)
        loaded = ca.external(function.name(), path)
    except (OSError, RuntimeError) as exc:
        _counts["failures"] += 1
        _remember(f"compiling {function.name()} failed ({_short(exc)}): running interpreted (slower)")
        return function
    _loaded[key] = loaded
    return loaded


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, another user's
        return True
    return True


PEER_WAIT_S = 120.0
"""How long `compiled` waits for another live process that is compiling the same entry (a block
compiled ahead on the other core) before compiling it itself: the longest compile seen here is 10 s."""


def _compiling_peers(folder: str, stem: str) -> bool:
    """Whether another live process is compiling `stem` now (its private folder holds `stem`.c)."""
    for path in glob.glob(os.path.join(glob.escape(folder), TEMP_PREFIX + "*")):
        pid = os.path.basename(path)[len(TEMP_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and _process_alive(int(pid)) \
                and os.path.exists(os.path.join(path, f"{stem}.c")):
            return True
    return False


def _peer_entry(folder: str, stem: str, timeout: float = PEER_WAIT_S) -> str | None:
    """The entry of `stem` once a live peer that is compiling it has written it (polled every 50 ms),
    so that the same code is not compiled twice at once; None when no peer is compiling it, when the
    peer ends without an entry, or after `timeout` s."""
    deadline = time.monotonic() + timeout
    told = False
    while _compiling_peers(folder, stem) and time.monotonic() < deadline:
        if not told:
            _tell("wait", name=stem.rsplit("-", 1)[0])
            told = True
        time.sleep(0.05)
        path = _valid_entry(folder, stem)
        if path is not None:
            return path
    return _valid_entry(folder, stem)


def remove_stale_compiles(folder: str) -> int:
    """Remove the private folders of compiles that were killed: their process (the id in the
    name) is gone, or they are older than STALE_S (a name without an id: older layout). Returns how
    many were removed; a folder another live process is compiling in is never touched."""
    removed = 0
    now = time.time()
    for path in glob.glob(os.path.join(glob.escape(folder), TEMP_PREFIX + "*")):
        rest = os.path.basename(path)[len(TEMP_PREFIX):]
        pid = rest.split("-", 1)[0]
        try:
            old = now - os.path.getmtime(path) > STALE_S
        except OSError:
            continue
        dead = pid.isdigit() and int(pid) != os.getpid() and not _process_alive(int(pid))
        if dead or old:
            shutil.rmtree(path, ignore_errors=True)
            removed += not os.path.exists(path)
    return removed


def _short(exc: Exception) -> str:
    text = " ".join(str(exc).split())
    return text[:160] + ("…" if len(text) > 160 else "")


def _remember(line: str) -> None:
    if not _note:
        _note.append(line)


def cache_entries(folder: str | None = None) -> list[str]:
    """Paths of the entries (compiled libraries) in the cache folder."""
    folder = cache_dir() if folder is None else folder
    return sorted(glob.glob(os.path.join(glob.escape(folder), "*" + SUFFIX)))


def clear_cache(folder: str | None = None) -> int:
    """Delete every entry (and the folders of interrupted compiles); returns the number of entries
    deleted. The folder itself stays."""
    folder = cache_dir() if folder is None else folder
    removed = 0
    for path in cache_entries(folder):
        try:
            os.remove(path)
            removed += 1
        except FileNotFoundError:
            pass
    for path in glob.glob(os.path.join(glob.escape(folder), TEMP_PREFIX + "*")):
        shutil.rmtree(path, ignore_errors=True)
    _loaded.clear()
    return removed
