"""The flow runs one way (issue 16): no import cycle between packages or modules, counting
function-local imports (a deferred import is still a dependency); every function-local import
says why it is deferred; only the CLI imports ``synthcap.cli``; no stage reads the simulator."""

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("import_graph", REPO / "scripts" / "import_graph.py")
graph = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(graph)
MODULES = graph.modules(REPO / "synthcap")
EDGES, LOCAL = graph.import_edges(MODULES, with_local=True)


def test_no_package_or_module_import_cycle():
    packages = {}
    for (a, b) in graph.package_counts(MODULES, with_local=True):
        packages.setdefault(a, set()).add(b)
    assert graph.cycles(packages) == []
    assert graph.cycles(EDGES) == []


def test_packages_import_only_upstream_of_them_in_the_data_flow():
    order = {p: i for i, p in enumerate(graph.FLOW)}
    backward = [(a, b) for (a, b) in graph.package_counts(MODULES, with_local=True) if order[b] > order[a]]
    assert backward == [], "a package imports one downstream of it (or add the new package to FLOW)"


def test_only_the_command_line_imports_the_cli_and_no_stage_imports_the_simulator():
    cli_users = {m for m, targets in EDGES.items() if "synthcap.cli" in targets}
    assert cli_users == {"synthcap.__main__"}
    simulator_users = {graph.package_of(m) for m, targets in EDGES.items()
                       if any(t.startswith("synthcap.synth") for t in targets)} - {"synth"}
    assert simulator_users <= {"envs", "sweep", "cli"}, simulator_users  # the ones that make takes


def test_every_function_local_import_says_why():
    silent = [f"{MODULES[mod].relative_to(REPO)}:{line}" for mod, _, line in LOCAL
              if not _explained(MODULES[mod].read_text().splitlines(), line - 1)]
    assert silent == [], f"function-local imports without a '# deferred: ...' / '# breaks the cycle ...' comment: {silent}"


def _explained(lines: list[str], index: int) -> bool:
    """The import at ``lines[index]`` carries a comment, or the block of imports it is in
    (contiguous import / continuation lines above it) starts under a comment line."""
    if "#" in lines[index]:
        return True
    k = index - 1
    while k >= 0 and (lines[k].lstrip().startswith(("from ", "import ", ")")) or lines[k].rstrip().endswith(",")):
        if "#" in lines[k]:
            return True
        k -= 1
    return k >= 0 and lines[k].lstrip().startswith("#")
