"""The data flows one way: nothing below imports what stands above it.

synergies < hand_assets < app.sim < app.mcapfile < app.streams < app.recording
< app.evaluation / app.dashboard < app.commands < app.cli, and synergies imports numpy,
scipy and pyyaml only. (app.mcapfile, the recording file, sits below both the
``recording:PATH`` source in app.streams and the recorder in app.recording.)
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# package -> first-party packages it may import (besides itself)
ALLOWED: dict[str, set[str]] = {
    "synergies": set(),
    "hand_assets": {"synergies"},
    "app.sim": {"synergies", "hand_assets"},
    "app.mcapfile": {"synergies"},
    # hand_assets.hand: the hand geometry the camera keypoints are fitted to (pure Python)
    "app.streams": {"synergies", "hand_assets", "app.mcapfile"},
    "app.recording": {"synergies", "hand_assets", "app.sim", "app.mcapfile", "app.streams"},
    "app.evaluation": {"synergies", "hand_assets", "app.sim"},
    "app.dashboard": {
        "synergies",
        "hand_assets",
        "app.sim",
        "app.mcapfile",
        "app.streams",
        "app.recording",
    },
}
FIRST_PARTY = ("synergies", "hand_assets", "app")
SYNERGIES_THIRD_PARTY = {"numpy", "scipy", "yaml"}


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def package_of(module: str) -> str | None:
    for package in sorted(ALLOWED, key=len, reverse=True):
        if module == package or module.startswith(package + "."):
            return package
    return None


def source_files(package: str) -> list[Path]:
    return sorted((ROOT / package.replace(".", "/")).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_what_stands_below(package: str) -> None:
    violations = []
    for path in source_files(package):
        for module in imports_of(path):
            if not module.startswith(FIRST_PARTY):
                continue
            target = package_of(module)
            if target is None or target == package:
                if target is None and module.split(".")[0] == "app" and module != "app":
                    violations.append(f"{path.relative_to(ROOT)} imports {module}")
                continue
            if target not in ALLOWED[package]:
                violations.append(f"{path.relative_to(ROOT)} imports {module}")
    assert not violations, "\n".join(violations)


def test_synergies_imports_numpy_scipy_pyyaml_only() -> None:
    import sys

    stdlib = set(sys.stdlib_module_names)
    for path in source_files("synergies"):
        for module in imports_of(path):
            top = module.split(".")[0]
            assert top in stdlib or top in SYNERGIES_THIRD_PARTY or top == "synergies", (
                f"{path.relative_to(ROOT)} imports {module}"
            )


# -- import cycles -----------------------------------------------------------------------


def module_files() -> dict[str, Path]:
    """Dotted name -> file of every first-party module (a package is its __init__)."""
    modules = {}
    for top in FIRST_PARTY:
        for path in (ROOT / top).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def module_imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """Our modules that ``path`` imports anywhere: top level, in a function, or only for
    type checking (an import circle that only type checkers see is still a circle)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # ``from pkg import sub`` imports the module pkg.sub when there is one
            names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(name for name in names if name in modules)
    return found


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        for target in sorted(graph.get(module, ())):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            group = []
            while True:
                member = stack.pop()
                group.append(member)
                if member == module:
                    break
            if len(group) > 1:
                cycles.append(sorted(group))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return cycles


def test_the_cycle_finder_finds_circles_and_only_circles() -> None:
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": {"c"}, "d": {"a", "c"}}) == []


def test_no_import_cycles_among_our_modules() -> None:
    modules = module_files()
    graph = {name: module_imports(path, modules) - {name} for name, path in modules.items()}
    assert "hand_assets.mjcf" in graph["hand_assets.switch"]  # the finder sees our imports
    cycles = import_cycles(graph)
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)
