"""The package's layers hold (import-linter's contract in pyproject.toml), and no import circle."""

import shutil
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parent.parent
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"


def lint_imports(project: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache"], cwd=project, capture_output=True, text=True,
        env={"PYTHONPATH": str(project), "PATH": "/usr/bin:/bin"}, timeout=120,
    )  # fmt: skip


@pytest.fixture(scope="module")
def copy_of_the_package(tmp_path_factory):
    """The package's sources and contract in a folder of the test's own."""
    folder = tmp_path_factory.mktemp("project")
    shutil.copytree(ROOT / "coop_pin", folder / "coop_pin", ignore=shutil.ignore_patterns("*.so"))
    shutil.copy(ROOT / "pyproject.toml", folder / "pyproject.toml")
    return folder


def test_the_layers_hold(copy_of_the_package):
    done = lint_imports(copy_of_the_package)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "1 kept, 0 broken" in done.stdout


def test_an_upward_import_breaks_the_contract(copy_of_the_package, tmp_path):
    project = tmp_path / "bad"
    shutil.copytree(copy_of_the_package, project)
    bad = project / "coop_pin" / "control" / "_upward.py"
    bad.write_text(
        '"""Deliberately wrong: control reaches into the plant."""\n\nfrom ..plant import plant\n'
    )
    done = lint_imports(project)
    assert done.returncode != 0
    assert (
        "BROKEN" in done.stdout
        and "coop_pin.control._upward -> coop_pin.plant.plant" in done.stdout
    )


def _cycles(graph: grimp.ImportGraph, modules: set[str]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        for other in graph.find_modules_directly_imported_by(module) & modules:
            if other not in index:
                visit(other)
                low[module] = min(low[module], low[other])
            elif other in stack:
                low[module] = min(low[module], index[other])
        if low[module] == index[module]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == module:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for module in sorted(modules):
        if module not in index:
            visit(module)
    return found


def test_no_module_imports_itself_through_others():
    sys.path.insert(0, str(ROOT))
    graph = grimp.build_graph("coop_pin", cache_dir=None)
    # the package's __init__ files re-export their modules: they are not part of a chain
    packages = {
        m for m in graph.modules if (ROOT.joinpath(*m.split(".")) / "__init__.py").is_file()
    }
    modules = set(graph.modules) - packages
    assert _cycles(graph, modules) == []
