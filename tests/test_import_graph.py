"""No import cycles among the project's modules (issue 9, item 4), counting imports placed inside
functions too (an import inside a function must not hide a cycle), and the layering of the
architecture: models/ never imports the app layer or optimize/, optimize/ never the app layer."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"activegear": ROOT / "activegear", "activegear.models": ROOT / "models",
            "activegear.optimize": ROOT / "optimize"}


def module_files() -> dict:
    """Dotted module name -> file, with models/ and optimize/ under their installed names."""
    out = {}
    for package, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


def imports_of(name: str, path: Path, known: set) -> set:
    """The project modules `name` imports, anywhere in the file (absolute and relative)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            # `from package import submodule` needs the submodule, not the package's own names
            # (every import of a submodule runs the package's __init__ first: not an edge)
            subs = [f"{base}.{a.name}" for a in node.names]
            targets = [t for t in subs if t in known] + ([base] if any(t not in known for t in subs) else [])
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def graph() -> dict:
    files = module_files()
    return {name: imports_of(name, path, set(files)) for name, path in files.items()}


def cycles(edges: dict) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in edges:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles_even_inside_functions():
    # a package imports its own submodules (a registry): that is not a cycle unless they import it back
    edges = graph()
    assert cycles(edges) == []


def test_the_cycle_finder_finds_one():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_layers_point_one_way():
    edges = graph()
    app = {n for n in edges if not n.startswith(("activegear.models", "activegear.optimize")) and n != "activegear"}
    for name, targets in edges.items():
        if name.startswith("activegear.models"):
            assert not targets & app and not any(t.startswith("activegear.optimize") for t in targets), name
        if name.startswith("activegear.optimize"):
            assert not targets & app, name
