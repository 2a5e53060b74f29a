"""codegen/ stays a tree of small modules: no import cycle, no long function, v_rel from the kinematics."""

import ast
from pathlib import Path

import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "codegen"
#: Modules split into named steps; each function in them stays under this many lines.
SHORT_MODULES = ("derive", "context", "loads", "hydro", "effects", "effects.base", "__main__")
MAX_LINES = 60


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the codegen modules it imports (anywhere in the file, TYPE_CHECKING blocks included)."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*anchor, base] if base else anchor)
                targets.add(base)
                targets |= {f"{base}.{a.name}" for a in node.names}  # "from pkg import submodule"
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1 on the stack, 2 done

    def visit(node: str, stack: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt, [*stack, nxt])):
                return cycle
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start, [start])):
            return cycle
    return None


def test_codegen_has_no_import_cycle():
    graph = import_graph()
    assert "codegen.derive" in graph and "codegen.effects.base" in graph  # the graph is not vacuous
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_effects_and_hydro_do_not_import_derive():
    graph = import_graph()
    for name in ("codegen.effects", "codegen.effects.base", "codegen.hydro", "codegen.context"):
        assert "codegen.derive" not in graph[name], name
    assert "codegen.context" in graph["codegen.effects.base"]


def test_split_modules_have_short_documented_functions():
    for dotted in SHORT_MODULES:
        path = PACKAGE.joinpath(*dotted.split("."))
        path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef):
                length = node.end_lineno - node.lineno + 1
                assert length <= MAX_LINES, f"{dotted}.{node.name} has {length} lines"
                if not node.name.startswith("_") and node.col_offset == 0:
                    assert ast.get_docstring(node), f"{dotted}.{node.name} has no docstring"


def test_kinematics_give_the_velocity_relative_to_the_water():
    from codegen.fish import WEROFI
    from codegen.kinematics import chain_kinematics

    kin = chain_kinematics(WEROFI)
    named = dict(kin.scalars.definitions)
    for lk in kin.links:
        assert lk.v_rel is not None and lk.v_rel.shape == (2, 1)
        value = lk.v_rel.applyfunc(lambda s: named[s])  # the named symbols' definitions, one level
        expected = lk.to_link(lk.w - kin.water)
        assert sp.simplify(value - expected) == sp.zeros(2, 1)
        # With the water still, v_rel is the CM velocity in the link frame.
        still = value.subs({s: 0 for s in kin.water})
        assert sp.simplify(still - lk.to_link(lk.w)) == sp.zeros(2, 1)
