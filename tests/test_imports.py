"""The package's import structure (docs/architecture.md): every import of every module,
function-local ones included, follows the layer table below, and no two modules
import each other, directly or around a cycle. Imports under `if TYPE_CHECKING:` are
for type checkers only and are not counted."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fgrn_warp"

# What each part of the package may import from the package (prefixes of module
# names; a part may always import itself). Command-line modules (`cli`, `*.cli`,
# `cli_arguments`, `__main__`) compose everything and may import anything; no other
# module may import them.
BASE = (
    "fgrn_warp.errors",
    "fgrn_warp.fields",
    "fgrn_warp.files",
    "fgrn_warp.folders",
    "fgrn_warp.devices",
    "fgrn_warp.provenance",
    "fgrn_warp.fitness",
    "fgrn_warp.logs",
)
RECORD_EVALUATION = (
    "fgrn_warp.evaluation",
    "fgrn_warp.evaluators",
    "fgrn_warp.fgrn",
    "fgrn_warp.sim",
    "fgrn_warp.config",
    "fgrn_warp.robust",
    "fgrn_warp.evo.run_folder",
    "fgrn_warp.engines",
)
ALLOWED = {
    "fgrn_warp.errors": (),
    "fgrn_warp.fields": ("fgrn_warp.errors",),
    "fgrn_warp.files": ("fgrn_warp.errors",),
    "fgrn_warp.folders": ("fgrn_warp.errors",),
    "fgrn_warp.devices": ("fgrn_warp.errors",),
    "fgrn_warp.provenance": (),
    "fgrn_warp.fitness": ("fgrn_warp.errors",),
    "fgrn_warp.logs": (),
    "fgrn_warp.evaluation": BASE,
    "fgrn_warp.fgrn": BASE,
    "fgrn_warp.robot": BASE,
    "fgrn_warp.sim": (*BASE, "fgrn_warp.fgrn", "fgrn_warp.robot", "fgrn_warp.evaluation"),
    # The robust section and its K perturbed simulations (the evaluator is fgrn_warp.sim.robust's).
    "fgrn_warp.robust": (*BASE, "fgrn_warp.sim.config"),
    "fgrn_warp.config": (
        *BASE,
        "fgrn_warp.robust",
        "fgrn_warp.evaluation",
        "fgrn_warp.fgrn",
        "fgrn_warp.robot.morphology",
        "fgrn_warp.sim.config",
        "fgrn_warp.sim.trial",
    ),
    # What a record holding a genome says it was measured on (its simulation settings).
    "fgrn_warp.engines": (*BASE, "fgrn_warp.config", "fgrn_warp.sim.config"),
    # The GA: genomes in, velocities out, through the evaluation protocol only.
    "fgrn_warp.evo": (*BASE, "fgrn_warp.evaluation", "fgrn_warp.fgrn", "fgrn_warp.config"),
    "fgrn_warp.workers": (*BASE, "fgrn_warp.evaluation", "fgrn_warp.fgrn", "fgrn_warp.sim"),
    "fgrn_warp.evaluators": (*BASE, "fgrn_warp.evaluation", "fgrn_warp.workers", "fgrn_warp.sim"),
    "fgrn_warp.experiments.record": BASE,
    "fgrn_warp.catalogue": BASE,  # its cli lists the packaged files
    "fgrn_warp.experiments": (
        *BASE,
        "fgrn_warp.evaluation",
        "fgrn_warp.evaluators",
        "fgrn_warp.fgrn",
        "fgrn_warp.robot.morphology",
        "fgrn_warp.config",
        "fgrn_warp.engines",
        "fgrn_warp.evo",
    ),
    "fgrn_warp.report": (
        *BASE,
        "fgrn_warp.config",
        "fgrn_warp.evo.run_folder",
        "fgrn_warp.evo.listeners",
        "fgrn_warp.experiments.record",
    ),
    "fgrn_warp.replay": (
        *BASE,
        "fgrn_warp.evaluation",
        "fgrn_warp.evaluators",
        "fgrn_warp.fgrn",
        "fgrn_warp.robot",
        "fgrn_warp.sim",
        "fgrn_warp.config",
        "fgrn_warp.engines",
        "fgrn_warp.evo.run_folder",
        "fgrn_warp.evo.listeners",
    ),
    # Champion files and re-evaluations: the evaluator on the records of run folders.
    "fgrn_warp.champions": (*BASE, *RECORD_EVALUATION),
    "fgrn_warp.reevaluation": (*BASE, *RECORD_EVALUATION),
    # The Python front door (fgrn_warp.__init__ finds its names here): loads, evaluates, evolves.
    "fgrn_warp.api": (
        *BASE,
        "fgrn_warp.config",
        "fgrn_warp.evaluation",
        "fgrn_warp.evaluators",
        "fgrn_warp.evo",
        "fgrn_warp.fgrn",
        "fgrn_warp.robot.morphology",
        "fgrn_warp.sim",
    ),
}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_cli(name: str) -> bool:
    last = name.rsplit(".", 1)[-1]
    return last in ("cli", "cli_arguments", "__main__")


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def resolve(name: str) -> str | None:
    """The package module `name` refers to (a module, or the package holding a name)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _type_checking_only(node: ast.AST) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports_of(path: Path) -> set[str]:
    """Every package module `path` imports, anywhere in the file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    skipped = {
        id(n)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and _type_checking_only(node)
        for stmt in node.body
        for n in ast.walk(stmt)
    }
    found = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # `from fgrn_warp.evo import run_folder` imports the module fgrn_warp.evo.run_folder.
            names = [f"{node.module}.{alias.name}" for alias in node.names]
        else:
            continue
        for name in names:
            if name.split(".")[0] == "fgrn_warp":
                target = resolve(name)
                if target is not None:
                    found.add(target)
    return found


GRAPH = {name: imports_of(path) - {name} for name, path in MODULES.items()}


def rule_for(name: str) -> tuple[str, tuple[str, ...]] | None:
    prefixes = [p for p in ALLOWED if name == p or name.startswith(p + ".")]
    if not prefixes:
        return None
    part = max(prefixes, key=len)
    return part, ALLOWED[part]


def within(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_every_module_has_a_place_in_the_table():
    homeless = [name for name in MODULES if not is_cli(name) and name != "fgrn_warp" and rule_for(name) is None]
    assert not homeless, f"modules outside the layer table of tests/test_imports.py: {homeless}"


def forbidden_edges(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for source, targets in sorted(graph.items()):
        if is_cli(source) or source == "fgrn_warp":
            continue
        part, allowed = rule_for(source)
        for target in sorted(targets):
            if is_cli(target):
                bad.append(f"{source} -> {target} (a command-line module)")
            elif target != "fgrn_warp" and not within(target, (part, *allowed)):
                bad.append(f"{source} -> {target}")
    return bad


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_breaks_the_layers():
    bad = forbidden_edges(GRAPH)
    assert not bad, "forbidden imports (docs/architecture.md):\n" + "\n".join(bad)


def test_no_import_cycle():
    found = cycles(GRAPH)
    assert not found, f"import cycles: {found}"


@pytest.mark.parametrize(
    "graph, expected",
    [
        ({"fgrn_warp.sim.episode": {"fgrn_warp.evo.evolution"}}, ["fgrn_warp.sim.episode -> fgrn_warp.evo.evolution"]),
        ({"fgrn_warp.evo.ga": {"fgrn_warp.sim.physics"}}, ["fgrn_warp.evo.ga -> fgrn_warp.sim.physics"]),
        (
            {"fgrn_warp.report.records": {"fgrn_warp.experiments.failure"}},
            ["fgrn_warp.report.records -> fgrn_warp.experiments.failure"],
        ),
        ({"fgrn_warp.evo.cli": {"fgrn_warp.sim.physics"}}, []),
        (
            {"fgrn_warp.sim.episode": {"fgrn_warp.evo.cli"}},
            ["fgrn_warp.sim.episode -> fgrn_warp.evo.cli (a command-line module)"],
        ),
    ],
)
def test_the_checks_catch_what_they_should(graph, expected):
    assert forbidden_edges(graph) == expected


def test_the_cycle_check_sees_a_cycle_through_three_modules():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c"]]
