"""The package's layers hold (import-linter's contracts in pyproject.toml), and no import circle:
the core never imports the application (`coop_pin.app`) nor matplotlib, meshcat or dask."""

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
    assert "3 kept, 0 broken" in done.stdout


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


@pytest.mark.parametrize(
    ("where", "line", "broken"),
    [
        ("control", "from ..app import run", "coop_pin.control._upward -> coop_pin.app.run"),
        ("plant", "import matplotlib.pyplot", "coop_pin.plant._upward -> matplotlib"),
        ("app/plots", "from .. import cli", "coop_pin.app.plots._upward -> coop_pin.app.cli"),
    ],
)
def test_the_core_importing_the_application_breaks_the_contract(
    copy_of_the_package, tmp_path, where, line, broken
):
    project = tmp_path / "bad"
    shutil.copytree(copy_of_the_package, project)
    (project / "coop_pin" / where / "_upward.py").write_text(
        f'"""Deliberately wrong."""\n\n{line}\n'
    )
    done = lint_imports(project)
    assert done.returncode != 0
    assert "BROKEN" in done.stdout and broken in done.stdout, done.stdout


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


def _modules_after(code: str) -> set[str]:
    """The top-level packages a fresh interpreter has imported after running `code`."""
    import json
    import subprocess
    import sys

    listing = "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    probe = f"{code}\nimport json, sys\n{listing}"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


HEAVY = {"yourdfpy", "trimesh", "matplotlib", "dask", "distributed", "meshcat", "mujoco"}


def test_the_command_line_starts_without_the_models():
    """`coop-pin --help` imports argparse and the package's light modules only."""
    loaded = _modules_after("from coop_pin.app.cli import main\nmain(['--help'])")
    models = HEAVY | {"numpy", "pinocchio", "scipy"}
    assert not loaded & models, loaded & models


def test_the_controller_imports_without_viewer_plots_sweeps_urdf_parsing_or_scipy():
    """The compiled law needs no LAPACK: scipy comes with the first numpy-form solve."""
    loaded = _modules_after(
        "from coop_pin import DecentralizedController, make_controllers\n"
        "from coop_pin.control.factory import ControllerConfig"
    )
    assert "pinocchio" in loaded and not loaded & (HEAVY | {"scipy"}), loaded & (HEAVY | {"scipy"})


@pytest.mark.parametrize("scene", ["paper", "panda_pair"])
def test_a_run_imports_no_yourdfpy_trimesh_or_scipy(tmp_path, scene):
    """The run path reads the URDFs with the stdlib (urdf_description; yourdfpy is for `check`),
    picks base parameters with its own pivoted QR and plans with numpy (scipy: 0.13 s)."""
    out = tmp_path / "run"
    loaded = _modules_after(
        "from coop_pin.app.cli import main\n"
        f"assert main(['run', {scene!r}, '--duration', '0.1', '--no-plots', '--out', {str(out)!r}])"
        " == 0"
    )
    assert (out / "metadata.json").is_file()
    heavy = HEAVY | {"scipy"}
    assert "pinocchio" in loaded and not loaded & heavy, loaded & heavy


def test_every_public_name_resolves_and_the_lazy_table_matches_the_type_imports():
    import ast
    from pathlib import Path

    import coop_pin

    tree = ast.parse(Path(coop_pin.__file__).read_text())
    typed = {
        alias.asname or alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.If)
        for stmt in node.body
        if isinstance(stmt, ast.ImportFrom)
        for alias in stmt.names
    }
    assert typed == set(coop_pin._LAZY)
    for name in coop_pin.__all__:
        assert getattr(coop_pin, name) is not None
