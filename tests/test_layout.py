"""The runtime's layout rules, checked from the source with ``ast``.

- no module in src/ over about 400 lines;
- no import cycle among the runtime's modules (imports at any depth, lazy ones too);
- library code never imports a command line (``werofi_cg.cli``, a package's ``__main__``
  or the ``python -m`` entry shims);
- the runtime never imports SymPy (statically, and in a process that simulates);
- the docstring example of ``werofi_cg/__init__.py`` runs.
"""

from __future__ import annotations

import ast
import doctest
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PKG = SRC / "werofi_cg"
MAX_LINES = 400
#: ``python -m werofi_cg.X`` entry points: three lines that hand over to werofi_cg.cli.X.
SHIMS = {
    "werofi_cg.simulate",
    "werofi_cg.synth",
    "werofi_cg.demo",
    "werofi_cg.build",
    "werofi_cg.effect",
    "werofi_cg.dataset",
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _is_command_line(name: str) -> bool:
    return name.startswith("werofi_cg.cli") or name.endswith(".__main__") or name in SHIMS


def _imports(name: str, path: Path) -> set[str]:
    """Runtime modules that ``name`` imports, resolved to modules that exist."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: use absolute imports"
            base = node.module or ""
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        for t in targets:
            if t in MODULES and t != name:
                found.add(t)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_is_small(name):
    n = len(MODULES[name].read_text().splitlines())
    assert n <= MAX_LINES, f"{MODULES[name]} has {n} lines; split it by what it holds"


def test_no_import_cycle():
    # Package __init__ files are containers: an edge into a package is not a dependency on
    # its submodules, so cycles are looked for among the modules as written.
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(GRAPH[n]):
            if state.get(m) == 1:
                cycle = stack[stack.index(m) :] + [m]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(GRAPH):
        if n not in state:
            visit(n)


def test_library_never_imports_a_command_line():
    bad = [
        f"{n} imports {m}" for n, deps in GRAPH.items() if not _is_command_line(n) for m in deps if _is_command_line(m)
    ]
    assert not bad, "; ".join(bad)


def test_runtime_has_no_sympy_import():
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            mods = []
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                mods = [node.module]
            assert not any(m == "sympy" or m.startswith("sympy.") for m in mods), f"{name} imports SymPy"
            assert not any(m == "codegen" or m.startswith("codegen.") for m in mods), f"{name} imports codegen"


def test_simulating_loads_no_sympy_and_keeps_simulate_a_function():
    code = (
        "import sys, werofi_cg\n"
        "from werofi_cg.measurements.dataset import load_dataset\n"
        "swim = werofi_cg.simulate(duration=1.0)\n"
        "assert callable(werofi_cg.simulate) and not isinstance(werofi_cg.simulate, type(sys))\n"
        "assert 'sympy' not in sys.modules, 'sympy imported'\n"
        "assert not any(m.startswith('werofi_cg.cli') for m in sys.modules), 'a CLI module was imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


def test_package_docstring_example_runs():
    import werofi_cg

    result = doctest.testmod(werofi_cg, verbose=False)
    assert result.attempted >= 3 and result.failed == 0


@pytest.mark.parametrize(
    "command",
    ["simulate", "synth", "identify", "diagnose", "demo", "build", "effect", "sweep", "fmu", "dataset", "compare"],
)
def test_every_command_answers_help(command):
    done = subprocess.run(
        [sys.executable, "-m", f"werofi_cg.{command}", "--help"], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0 and f"python -m werofi_cg.{command}" in done.stdout, done.stderr


def test_wheel_lists_every_package():
    import tomllib

    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(conf["packages"])
    on_disk = {_module_name(p) for p in PKG.rglob("__init__.py")}
    on_disk |= {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "codegen").rglob("__init__.py")}
    assert on_disk | {"werofi_cg._generated", "codegen.fishes"} == listed
    assert conf["package-dir"]["werofi_cg._generated"] == "generated"
    assert conf["package-dir"]["codegen.fishes"] == "fishes"  # the fish files, data only


def test_long_functions_say_why():
    long = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno - node.lineno >= 60:
                if "Over 60 lines:" not in (ast.get_docstring(node) or ""):
                    long.append(f"{name}.{node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert not long, "functions over 60 lines without a reason in their docstring: " + ", ".join(long)
