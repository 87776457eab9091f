"""The package's floors, import cycles and module sizes, checked on the source with ``ast``.

Nothing of ``founder_gym`` is imported: every ``.py`` file under ``founder_gym/`` is parsed
and its imports (``import x`` and ``from x import y``, module-level and function-local,
relative ones resolved) are compared with the layering of the pipeline:

- ground floor: ``common`` (imports nothing of ``founder_gym`` outside ``common``);
- lower floor: the stages ``envs -> experts -> data -> vlm -> worldmodel -> grounding ->
  behavior``
  (each may import the stages to its left, never one to its right) and the top-level
  modules ``tasks``, ``registry`` and ``reports``;
- ``methods`` (the reward methods; the folder may not exist yet);
- top floor: ``agents``, ``baselines``, ``eval``, ``serve``, ``study``, ``cli`` and ``demo``.

Rules: no lower-floor or ground-floor module imports ``methods``, the top floor or the root
package ``founder_gym`` itself (its ``__init__`` re-exports ``eval``);
``methods`` imports no top floor; ``common`` stays closed; the stage order holds; the
module-level imports form no cycle; no module is longer than ``MAX_LINES`` lines.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = "founder_gym"
PACKAGE_DIR = Path(__file__).resolve().parents[1] / PACKAGE
REPO_DIR = PACKAGE_DIR.parent

STAGES = ("envs", "experts", "data", "vlm", "worldmodel", "grounding", "behavior")
LOWER_TOP_LEVEL = ("tasks", "registry", "reports")
METHODS = "methods"
TOP = ("agents", "baselines", "eval", "serve", "study", "cli", "demo")
LOWER = ("common", *STAGES, *LOWER_TOP_LEVEL)
MAX_LINES = 500


@dataclass(frozen=True)
class Import:
    """One import of a ``founder_gym`` module found in the source."""

    path: str  # the importing file, relative to the repository root
    module: str  # the importing module's dotted name
    line: int
    target: str  # the imported module's dotted name (absolute)
    module_level: bool  # runs at import time (outside functions and ``if TYPE_CHECKING``)

    def __str__(self) -> str:
        return f"{self.path}:{self.line} imports {self.target}"


@dataclass(frozen=True)
class Module:
    name: str
    path: Path
    is_package: bool


def module_name(path: Path) -> tuple[str, bool]:
    """Dotted name of ``path`` (a file under ``PACKAGE_DIR``) and whether it is a package."""
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    if is_package:
        parts = parts[:-1]
    return ".".join(parts), is_package


def discover() -> dict[str, Module]:
    """Every module of the package, by dotted name."""
    modules = {}
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        name, is_package = module_name(path)
        modules[name] = Module(name, path, is_package)
    return modules


def known_names(modules: dict[str, Module]) -> set[str]:
    """Module names plus every folder above them (namespace packages included)."""
    names = set(modules)
    for name in modules:
        parts = name.split(".")
        names.update(".".join(parts[:i]) for i in range(1, len(parts)))
    return names


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute module named by ``from <level dots><name> import ...`` in ``module``."""
    if level == 0:
        return name or ""
    package = module if is_package else module.rpartition(".")[0]
    parts = package.split(".")
    if level - 1 >= len(parts):
        raise ValueError(f"relative import beyond the top-level package in {module}")
    base = ".".join(parts[: len(parts) - (level - 1)])
    return f"{base}.{name}" if name else base


def _ours(name: str) -> bool:
    return name == PACKAGE or name.startswith(PACKAGE + ".")


def collect_imports(
    source: str, module: str, is_package: bool, path: str, known: set[str]
) -> list[Import]:
    """The ``founder_gym`` imports of one module's source."""
    found: dict[tuple[int, str], Import] = {}  # one entry per line and imported module

    def add(node: ast.stmt, target: str, module_level: bool) -> None:
        if _ours(target):
            found.setdefault(
                (node.lineno, target), Import(path, module, node.lineno, target, module_level)
            )

    def visit(node: ast.AST, module_level: bool) -> None:
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(node, alias.name, module_level)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, is_package, node.level, node.module)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                # ``from pkg import sub`` imports the module ``pkg.sub`` when there is one.
                add(node, sub if alias.name != "*" and sub in known else base, module_level)
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            for child in ast.iter_child_nodes(node):
                visit(child, False)
        elif isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.body:
                visit(child, False)
            for child in node.orelse:
                visit(child, module_level)
        else:
            for child in ast.iter_child_nodes(node):
                visit(child, module_level)

    visit(ast.parse(source, filename=path), True)
    return list(found.values())


@pytest.fixture(scope="module")
def modules() -> dict[str, Module]:
    return discover()


@pytest.fixture(scope="module")
def imports(modules: dict[str, Module]) -> list[Import]:
    known = known_names(modules)
    found = []
    for mod in modules.values():
        rel = mod.path.relative_to(REPO_DIR).as_posix()
        text = mod.path.read_text(encoding="utf-8")
        found.extend(collect_imports(text, mod.name, mod.is_package, rel, known))
    return found


def floor(name: str) -> str:
    """The floor of a module: ``envs``, ``common``, ``tasks``, ``eval``... or ``founder_gym``."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _report(violations: list[str], rule: str) -> str:
    return f"{rule}: {len(violations)} violation(s)\n  " + "\n  ".join(violations)


# --- self-checks: the walker really sees imports --------------------------------------


def test_walker_sees_the_package(modules, imports):
    for folder in ("common", *STAGES, "agents", "baselines", "eval", "cli"):
        assert f"{PACKAGE}.{folder}" in modules, f"no package {PACKAGE}.{folder} found"
    assert len(modules) > 50
    trainer = [i for i in imports if i.module == f"{PACKAGE}.worldmodel.trainer"]
    assert any(i.target.startswith(f"{PACKAGE}.data") for i in trainer), (
        "the walker misses founder_gym/worldmodel/trainer.py importing founder_gym.data"
    )
    # function-local imports are seen too: the demo imports the agents lazily
    assert any(
        i.module == f"{PACKAGE}.demo" and floor(i.target) == "agents" and not i.module_level
        for i in imports
    ), "the walker misses the function-local imports of founder_gym/demo.py"


def test_walker_resolves_imports():
    known = {
        "founder_gym",
        "founder_gym.data",
        "founder_gym.data.dataset",
        "founder_gym.data.sampler",
        "founder_gym.eval",
        "founder_gym.eval.evaluate",
    }
    source = (
        "from __future__ import annotations\n"
        "import os\n"
        "from typing import TYPE_CHECKING\n"
        "from . import sampler\n"
        "from .dataset import OfflineDataset\n"
        "from ..eval import evaluate\n"
        "import founder_gym.data.sampler as s\n"
        "if TYPE_CHECKING:\n"
        "    from founder_gym.eval.evaluate import Policy\n"
        "class A:\n"
        "    def f(self):\n"
        "        from founder_gym.data import OfflineDataset\n"
    )
    found = collect_imports(source, "founder_gym.data.collect", False, "x.py", known)
    got = [(i.line, i.target, i.module_level) for i in found]
    assert got == [
        (4, "founder_gym.data.sampler", True),
        (5, "founder_gym.data.dataset", True),
        (6, "founder_gym.eval.evaluate", True),
        (7, "founder_gym.data.sampler", True),
        (9, "founder_gym.eval.evaluate", False),
        (12, "founder_gym.data", False),
    ]
    init = collect_imports("from .sampler import x\n", "founder_gym.data", True, "y.py", known)
    assert [i.target for i in init] == ["founder_gym.data.sampler"]


# --- rules -----------------------------------------------------------------------------


def test_lower_floors_import_no_methods_nor_top_floor(imports):
    """Rule 1: common, the stages, tasks, registry and reports import no methods/top floor."""
    forbidden = (*TOP, METHODS)
    violations = [
        f"{i} ({floor(i.module)} may not import {floor(i.target)})"
        for i in imports
        if floor(i.module) in LOWER and floor(i.target) in forbidden
    ]
    # the root package re-exports top-floor names (``founder_gym.evaluate``)
    violations += [
        f"{i} ({floor(i.module)} may import {PACKAGE}'s modules, not the root package)"
        for i in imports
        if floor(i.module) in LOWER and i.target == PACKAGE
    ]
    assert not violations, _report(violations, "lower floor imports methods or top floor")


def test_methods_import_no_top_floor(imports):
    """Rule 1, one floor up: the reward methods import none of the top floor."""
    violations = [
        f"{i} (methods may not import {floor(i.target)})"
        for i in imports
        if floor(i.module) == METHODS and floor(i.target) in TOP
    ]
    assert not violations, _report(violations, "methods import the top floor")


def test_common_imports_only_common(imports):
    """Rule 2: founder_gym.common imports nothing of founder_gym outside founder_gym.common."""
    violations = [
        f"{i} (common may import only common)"
        for i in imports
        if floor(i.module) == "common" and floor(i.target) != "common"
    ]
    assert not violations, _report(violations, "common imports outside common")


def test_stage_order(imports):
    """Rule 3: envs -> experts -> data -> vlm -> worldmodel -> grounding -> behavior; never
    rightwards."""
    order = {stage: k for k, stage in enumerate(STAGES)}
    violations = [
        f"{i} ({floor(i.module)} may not import the later stage {floor(i.target)})"
        for i in imports
        if floor(i.module) in order
        and floor(i.target) in order
        and order[floor(i.target)] > order[floor(i.module)]
    ]
    assert not violations, _report(violations, "stage order broken")


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with a cycle (Tarjan, iterative), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1 or node in edges.get(node, ()):
                    components.append(sorted(component))
    return sorted(components)


def test_no_import_cycles(modules, imports):
    """Rule 4: the module-level imports between the package's modules form no cycle."""
    edges: dict[str, set[str]] = {name: set() for name in modules}
    lines: dict[tuple[str, str], list[Import]] = {}
    for i in imports:
        if i.module_level and i.target in modules:
            edges[i.module].add(i.target)
            lines.setdefault((i.module, i.target), []).append(i)
    violations = []
    for component in _cycles(edges):
        members = set(component)
        inside = [
            str(i)
            for (src, dst), found in sorted(lines.items())
            if src in members and dst in members
            for i in found
        ]
        violations.append("cycle " + " <-> ".join(component) + ":\n    " + "\n    ".join(inside))
    assert not violations, _report(violations, "module-level import cycles")


def test_cycle_finder():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"d"}, "e": {"a"}}
    assert _cycles(edges) == [["a", "b", "c"], ["d"]]


def test_modules_are_short(modules):
    """Rule 5: no module under founder_gym/ is longer than MAX_LINES lines."""
    violations = []
    for mod in modules.values():
        n = len(mod.path.read_text(encoding="utf-8").splitlines())
        if n > MAX_LINES:
            violations.append(f"{mod.path.relative_to(REPO_DIR).as_posix()}: {n} lines")
    assert not violations, _report(violations, f"modules over {MAX_LINES} lines")
