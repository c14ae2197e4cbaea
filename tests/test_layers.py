"""The house: every module of src/packhunt imports only from its own layer or the ones below it, nothing imports
the CLI but ``__main__``, no module reads another's private names, there is no import cycle, and no function is
over 60 lines (its docstring aside). Imports inside functions count too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "packhunt"
MAX_FUNCTION_LINES = 60

# The layer order, written once: a module may import from its own layer and the ones above it in this list.
LAYERS = (
    ("params", "geometry", "io", "fields", "version"),  # facts and helpers
    ("sim", "actions", "observe", "reward", "swarm"),  # one equation family per module
    ("env", "policies", "evaluate", "viz"),  # the functional env, scripted policies, vmapped episodes, pictures of arrays
    ("pettingzoo", "vector", "sb3", "train"),  # wrappers (PettingZoo, the batched Gymnasium env, its SB3 adapter) and the learner
    ("policy", "results"),  # the application layer: trained policies, result cells
    ("report", "sweep", "export"),  # front-ends: they never import one another
    ("cli",),  # the command line over every front-end; only __main__ imports it
)
FRONT_ENDS = set(LAYERS[-2])
ENTRY_POINTS = {"__init__", "__main__"}  # the package's face: they may re-export from any layer


def _unit(module: str) -> str:
    """The layer unit of ``packhunt.a.b``: its first component (a package such as sim/ is one unit)."""
    return module.split(".")[1] if module.count(".") else "__init__"


def _layer(unit: str) -> int:
    for i, names in enumerate(LAYERS):
        if unit in names:
            return i
    raise AssertionError(f"packhunt.{unit} is in no layer of tests/test_layers.py: add it to LAYERS")


def _is_module(name: str) -> bool:
    return (SRC / f"{name}.py").exists() or (SRC / name / "__init__.py").exists()


def _modules():
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path, ast.parse(path.read_text(), str(path))


def _imports(module: str, tree) -> list[tuple[str, list[str], int]]:
    """``(imported packhunt module, names taken from it, line)`` of every import, at any depth."""
    package = module if module.count(".") == 0 or module.endswith("__init__") else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names if a.name.split(".")[0] == "packhunt"]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            if base.split(".")[0] == "packhunt":
                out.append((base, [a.name for a in node.names], node.lineno))
    return out


MODULES = list(_modules())


@pytest.mark.parametrize("module,path,tree", MODULES, ids=[m for m, _, _ in MODULES])
def test_imports_follow_the_layers(module, path, tree):
    unit = _unit(module) if module != "packhunt" else "__init__"
    for target, names, line in _imports(module, tree):
        where = f"{path.name}:{line} imports {target}"
        assert not target.startswith("packhunt.cli") or module == "packhunt.__main__", f"{where}: only __main__ imports cli"
        for name in names:
            assert not name.startswith("_") or name == "__version__", f"{where}.{name}: another module's private name"
        if unit in ENTRY_POINTS:
            continue
        if target == "packhunt":  # `from packhunt import x`: x is a module, or a name of the package's __init__
            targets = [f"packhunt.{n}" if _is_module(n) else "packhunt" for n in names]
        else:
            targets = [target]
        for t in targets:
            other = _unit(t)
            assert other not in ENTRY_POINTS, f"{where}: import the module itself, not the package's __init__"
            assert _layer(other) <= _layer(unit), f"{where}: packhunt.{other} is in a higher layer than {unit}"
            if unit in FRONT_ENDS and other in FRONT_ENDS:
                assert other == unit, f"{where}: a front-end imports another front-end"


def _graph() -> dict[str, set[str]]:
    graph = {}
    names = {m for m, _, _ in MODULES}
    for module, _, tree in MODULES:
        edges = set()
        for target, imported, _ in _imports(module, tree):
            # `from packhunt import x` names the module packhunt.x; `from packhunt.a import f` the module packhunt.a
            candidates = [f"{target}.{n}" for n in imported] if target == "packhunt" else [target]
            for t in candidates + [f"{target}.{n}" for n in imported]:
                if t in names and t != module:
                    edges.add(t)
        graph[module] = edges
    return graph


def test_no_import_cycles():
    graph = _graph()
    state: dict[str, int] = {}

    def visit(node, trail):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(trail[trail.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = 2

    for module in sorted(graph):
        if module not in state and module not in ("packhunt", "packhunt.__main__"):
            visit(module, [module])


def _function_lengths(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = node.end_lineno - node.lineno + 1
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) \
                    and isinstance(body[0].value.value, str):
                lines -= body[0].end_lineno - body[0].lineno + 1
            yield node.name, node.lineno, lines


@pytest.mark.parametrize("module,path,tree", MODULES, ids=[m for m, _, _ in MODULES])
def test_functions_are_short(module, path, tree):
    long = [f"{name} (line {line}: {n} lines)" for name, line, n in _function_lengths(tree) if n > MAX_FUNCTION_LINES]
    assert not long, f"{path.name}: over {MAX_FUNCTION_LINES} lines: {', '.join(long)}"


def test_the_checker_sees_what_it_must():
    # The checks above pass on the tree as it is; here they are shown to fail on code that breaks each rule.
    bad = ast.parse("from packhunt.cli import main\nfrom packhunt.report import _private\n"
                    "def f():\n    import packhunt.sweep\n" + "    x = 1\n" * 61)
    imports = _imports("packhunt.env", bad)
    assert [t for t, _, _ in imports] == ["packhunt.cli", "packhunt.report", "packhunt.sweep"]  # inner imports too
    with pytest.raises(AssertionError, match="only __main__ imports cli"):
        test_imports_follow_the_layers("packhunt.env", Path("env.py"), bad)
    with pytest.raises(AssertionError, match="private name"):
        test_imports_follow_the_layers("packhunt.env", Path("env.py"),
                                       ast.parse("from packhunt.report import _private\n"))
    with pytest.raises(AssertionError, match="higher layer"):
        test_imports_follow_the_layers("packhunt.env", Path("env.py"), ast.parse("import packhunt.sweep\n"))
    with pytest.raises(AssertionError, match="another front-end"):
        test_imports_follow_the_layers("packhunt.sweep", Path("sweep.py"), ast.parse("from packhunt import report\n"))
    with pytest.raises(AssertionError, match="over 60 lines"):
        test_functions_are_short("packhunt.env", Path("env.py"), bad)
    # A docstring does not count: the def line, a 2-line docstring and 59 lines are 62 lines, 60 without it.
    ok = ast.parse('def g():\n    """doc\n    string"""\n' + "    x = 1\n" * 59)
    assert [n for _, _, n in _function_lengths(ok)] == [60]
