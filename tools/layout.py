"""The package's architecture as numbers: modules, import edges, upward imports, cycles, sizes.

Layers, lowest first: ``core`` < ``rl`` < ``representation`` < ``repro``. A module may import
its own layer and those below it, never one above (``tests/test_layout.py`` enforces this, and
that there are no import cycles). ``python tools/layout.py [src/thesis_rl]`` prints the report;
run it on an older checkout to compare.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

LAYERS = ("core", "rl", "representation", "repro", "repro.chapters")
"""the layers, lowest first: a module imports from its own layer or those below; the chapters'
modules (``repro.chapters``) sit above the rest of ``repro``, which they call and which must not
call them"""


def modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` under the package ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _resolve(name: str, level: int, current: str, is_pkg: bool) -> str:
    if level == 0:
        return name
    base = current.split(".") if is_pkg else current.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def edges(root: Path) -> set[tuple[str, str]]:
    """(importer, imported) pairs between the package's modules, lazy imports included."""
    mods = modules(root)
    out = set()
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(node.module or "", node.level, name, path.name == "__init__.py")
                targets = [f"{base}.{a.name}" for a in node.names] + [base]
            for t in targets:
                while t and t not in mods:  # `from pkg import mod` names a module, else the package
                    t = t.rpartition(".")[0]
                if t and t != name and t != root.name:
                    out.add((name, t))
                    break
    return out


def layer(module: str) -> int | None:
    """The index in :data:`LAYERS` of the deepest layer ``module`` lies in; None outside them."""
    inner = module.split(".", 1)[1] if "." in module else ""
    found = [i for i, name in enumerate(LAYERS) if inner == name or inner.startswith(name + ".")]
    return max(found) if found else None


def upward(es: set[tuple[str, str]]) -> list[tuple[str, str]]:
    """Imports from a lower layer into a higher one (none is allowed)."""
    return sorted(
        (a, b)
        for a, b in es
        if layer(a) is not None and layer(b) is not None and layer(b) > layer(a)
    )


def cycles(es: set[tuple[str, str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    graph: dict[str, list[str]] = {}
    for a, b in es:
        graph.setdefault(a, []).append(b)
        graph.setdefault(b, [])
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def report(root: Path) -> dict:
    mods = {n: p for n, p in modules(root).items() if not p.name == "__init__.py"}
    es = edges(root)
    sizes = {n: len(p.read_text(encoding="utf-8").splitlines()) for n, p in mods.items()}
    largest = max(sizes, key=sizes.get)
    return {
        "modules": len(mods),
        "import_edges": len(es),
        "upward_imports": upward(es),
        "cycles": cycles(es),
        "largest_module": (largest, sizes[largest]),
        "sizes": sizes,
    }


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0] if argv else Path(__file__).resolve().parents[1] / "src" / "thesis_rl")
    r = report(root)
    print(f"{root}: {r['modules']} modules, {r['import_edges']} import edges between them")
    print(f"upward imports: {r['upward_imports'] or 'none'}; cycles: {r['cycles'] or 'none'}")
    print(f"largest module: {r['largest_module'][0]} ({r['largest_module'][1]} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
