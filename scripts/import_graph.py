"""The package's import graph: which package imports which, module import cycles, and the
function-local imports (which hide edges from a plain reading).

    python scripts/import_graph.py [SYNTHCAP_DIR] [--all] [--cycles] [--local] [--png OUT.png]

``--all`` counts function-local imports as edges too (the graph a reader must hold in mind:
a deferred import is still a dependency); ``--png`` draws the package adjacency matrix (row
imports column, cell = number of import statements; red: an edge inside a package cycle).
The layout follows the data flow of DESIGN.md, upstream first. Read-only: parses, never imports.
"""

from __future__ import annotations

import argparse
import ast
import collections
from pathlib import Path

FLOW = ("errors", "text_input", "atomic_write", "text_output", "typed_config", "host", "rotations", "random_streams", "hdf5_input",
        "npz_input", "validity", "job_engine", "assets", "motion", "body", "replay", "cameras", "render", "imu",
        "vision", "data", "synth", "datasets", "baselines", "solve", "models", "training", "predict", "eval", "envs",
        "sweep", "cli", "__main__", "synthcap")


def modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` under ``root`` (a package folder)."""
    out = {}
    for f in root.rglob("*.py"):
        parts = f.relative_to(root.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def import_edges(mods: dict[str, Path], with_local: bool) -> tuple[dict[str, set[str]], list[tuple[str, str, int]]]:
    """Module -> imported project modules (top-level imports; also function-local ones when
    ``with_local``), and every function-local import as ``(module, target, line)``."""
    def resolve(name: str) -> str:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name

    edges: dict[str, set[str]] = collections.defaultdict(set)
    local = []
    top = next(iter(mods)).split(".")[0]
    for mod, f in mods.items():
        tree = ast.parse(f.read_text())
        in_function = {id(n) for fn in ast.walk(tree) if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
                       for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))}
        base = mod.split(".") if f.name == "__init__.py" else mod.split(".")[:-1]
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                name = ".".join(base[:len(base) - node.level + 1] + ([node.module] if node.module else [])) \
                    if node.level else (node.module or "")
                targets = [resolve(f"{name}.{a.name}") for a in node.names] if name.startswith(top) else []
            elif isinstance(node, ast.Import):
                targets = [resolve(a.name) for a in node.names if a.name.startswith(top)]
            else:
                continue
            for target in {t for t in targets if t and t != mod}:
                if id(node) in in_function:
                    local.append((mod, target, node.lineno))
                    if not with_local:
                        continue
                edges[mod].add(target)
    return edges, local


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack, on_stack, out = [], set(), []
    for start in list(edges):
        if start in index:
            continue
        work = [(start, iter(edges.get(start, ())))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == node:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(edges.get(child, ()))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return out


def package_of(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def package_counts(mods: dict[str, Path], with_local: bool) -> collections.Counter:
    """``(importer package, imported package) -> number of import statements``."""
    counts: collections.Counter = collections.Counter()
    edges, _ = import_edges(mods, with_local)
    for a, targets in edges.items():
        for b in targets:
            if package_of(a) != package_of(b):
                counts[package_of(a), package_of(b)] += 1
    return counts


def draw(counts: collections.Counter, out: Path, title: str) -> None:
    """The package adjacency matrix as a PNG (row imports column)."""
    import matplotlib  # deferred: only --png needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [p for p in FLOW if any(p in k for k in counts)] + sorted({p for k in counts for p in k} - set(FLOW))
    pkg_edges = collections.defaultdict(set)
    for a, b in counts:
        pkg_edges[a].add(b)
    in_cycle = {p for comp in cycles(pkg_edges) for p in comp}
    fig, ax = plt.subplots(figsize=(9, 8))
    for (a, b), n in counts.items():
        i, j = names.index(a), names.index(b)
        colour = "tab:red" if a in in_cycle and b in in_cycle else ("tab:orange" if j > i else "tab:blue")
        ax.scatter(j, i, s=30 + 12 * n ** 0.5 * 4, c=colour, alpha=0.8)
        ax.text(j, i, str(n), ha="center", va="center", fontsize=6, color="white")
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.grid(alpha=0.2)
    ax.set_xlabel("imported package (upstream first)")
    ax.set_ylabel("importing package")
    ax.set_title(f"{title}\nblue: imports upstream, orange: imports downstream of the flow order, red: in a package cycle",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", nargs="?", default=str(Path(__file__).resolve().parents[1] / "synthcap"))
    ap.add_argument("--all", action="store_true", help="count function-local imports as edges")
    ap.add_argument("--local", action="store_true", help="list every function-local import")
    ap.add_argument("--png", help="draw the package matrix here")
    ap.add_argument("--title", default="synthcap package imports")
    args = ap.parse_args()
    mods = modules(Path(args.root).resolve())
    edges, local = import_edges(mods, args.all)
    counts = package_counts(mods, args.all)
    for (a, b), n in sorted(counts.items()):
        print(f"{a} -> {b} ({n})")
    pkg_edges = collections.defaultdict(set)
    for a, b in counts:
        pkg_edges[a].add(b)
    print("package cycles:", cycles(pkg_edges) or "none")
    print("module cycles:", cycles(edges) or "none")
    print("function-local imports:", len(local))
    if args.local:
        for mod, target, line in local:
            print(f"  {mod}:{line} -> {target}")
    if args.png:
        draw(counts, Path(args.png), args.title)
        print("wrote", args.png)


if __name__ == "__main__":
    main()
