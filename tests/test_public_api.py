"""The root namespace, the layering of the modules and the wheel's contents."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import secmpc_casadi as sm

ROOT = Path(__file__).resolve().parents[1]
#: checkout folder → the installed package it becomes.
PACKAGES = {
    "secmpc_casadi": "secmpc_casadi",
    "problems": "secmpc_casadi.problems",
    "sims": "secmpc_casadi.sims",
    "benchmarks": "secmpc_casadi.benchmarks",
}
APPS = ("secmpc_casadi.problems", "secmpc_casadi.sims", "secmpc_casadi.benchmarks")


@pytest.mark.parametrize("name", sm.__all__)
def test_every_exported_name_exists(name: str) -> None:
    assert getattr(sm, name) is not None


def test_the_names_a_task_and_a_loop_need_are_at_the_root() -> None:
    for name in ("SecMPC", "SequenceProblem", "TimingProblem", "TimingMPC", "Kinematics"):
        assert name in sm.__all__
    assert sm.SecMPCOptions().cutoff_s == pytest.approx(0.1)
    assert issubclass(sm.InvalidInputError, sm.SecMPCError)


@pytest.mark.parametrize(
    "path", sorted((ROOT / "problems").glob("[!_]*.py")), ids=lambda path: path.stem
)
def test_a_shipped_task_imports_the_library_once(path: Path) -> None:
    """A task needs ``import secmpc_casadi as sm`` only (and its siblings' constants)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("secmpc_casadi"):
            assert node.module.startswith("secmpc_casadi.problems"), f"from {node.module} import"
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("secmpc_casadi"):
                    assert (alias.name, alias.asname) == ("secmpc_casadi", "sm")


def test_importing_the_library_loads_no_app_and_no_simulator() -> None:
    code = (
        "import sys, secmpc_casadi; "
        "print(sorted(m for m in sys.modules if m.startswith(('secmpc_casadi.problems', "
        "'secmpc_casadi.sims', 'secmpc_casadi.benchmarks', 'mujoco'))))"
    )
    output = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert output.strip() == "[]"


def _module_name(path: Path) -> str:
    relative = path.relative_to(ROOT).with_suffix("")
    parts = list(relative.parts)
    parts[0] = PACKAGES[parts[0]]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _import_graph() -> dict[str, set[str]]:
    """Module → modules it imports (function-local imports included)."""
    files = [p for folder in PACKAGES for p in (ROOT / folder).rglob("*.py")]
    modules = {_module_name(path): path for path in files}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        imported: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                # ``from package import name`` imports the package (its __init__) and, when
                # ``name`` is a module, that module.
                imported.add(node.module)
                imported.update(f"{node.module}.{alias.name}" for alias in node.names)
        graph[name] = {target for target in imported if target in modules and target != name}
    return graph


def test_the_core_never_imports_the_apps() -> None:
    graph = _import_graph()
    offenders = {
        module: sorted(t for t in targets if t.startswith(APPS))
        for module, targets in graph.items()
        if not module.startswith(APPS) and module != "secmpc_casadi.cli"
    }
    assert {m: t for m, t in offenders.items() if t} == {}


def test_there_is_no_import_cycle() -> None:
    graph = _import_graph()
    state: dict[str, int] = {}  # 1 visiting, 2 done
    cycles = []

    def visit(module: str, stack: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                cycles.append(stack[stack.index(target) :] + [target])
            elif target not in state:
                visit(target, [*stack, target])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert cycles == []


def test_no_private_name_is_imported_across_modules() -> None:
    files = [p for folder in (*PACKAGES, "examples") for p in (ROOT / folder).rglob("*.py")]
    private = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                ("secmpc_casadi", *PACKAGES)
            ):
                private += [
                    f"{path.name}: {node.module}.{a.name}"
                    for a in node.names
                    if a.name.startswith("_") and a.name != "__version__"
                ]
    assert private == []


def test_a_built_wheel_holds_python_files_only_under_the_package(tmp_path: Path) -> None:
    # Built from a copy of the checkout's tracked files, as from a clean clone (and
    # setuptools' build folder then stays out of the checkout).
    source = tmp_path / "source"
    listed = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.split(b"\0")
    for name in filter(None, (item.decode() for item in listed)):
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(source)],
        check=True,
        capture_output=True,
    )
    (wheel,) = wheels.glob("*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    python_files = [name for name in names if name.endswith(".py")]
    assert python_files and all(name.startswith("secmpc_casadi/") for name in python_files)
    for module in (
        "problems/pushing.py",
        "sims/harness.py",
        "benchmarks/scenarios.py",
        "features/frames.py",
        "collision/model.py",
    ):
        assert f"secmpc_casadi/{module}" in names
