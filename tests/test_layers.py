"""The house: every module of src/packhunt imports only from its own layer or the ones below it, nothing imports
the CLI but ``__main__``, no module reads another's private names, there is no import cycle, no module is over
500 lines and no function over 60 (its docstring aside). Imports inside functions count too."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "packhunt"
MAX_FUNCTION_LINES = 60
MAX_MODULE_LINES = 500

# The layers, bottom up, written once: each is the folders of src/packhunt it holds ("" is the top-level modules). A
# module may import from its own layer and the ones below; the README's house table lists the same folders.
LAYERS = (
    ("",),  # facts and helpers: params, param_fields, choices, geometry, io, fields, assignments, version
    ("sim",),  # every equation family
    ("core", "viz"),  # the world: the functional env and its wrappers of the core, scripted policies, episodes; pictures
    ("wrappers", "train"),  # other libraries' interfaces over the core (PettingZoo, JaxMARL, Gymnasium vector, SB3); the learner
    ("app",),  # the application layer: trained policies, result cells
    ("frontends",),  # report, sweep, export: they never import one another; then cli over them
)
FRONT_ENDS = "frontends"
CLI = "packhunt.frontends.cli"
ENTRY_POINTS = {"__init__", "__main__"}  # the package's face: they may re-export from any layer


def _folder(module: str) -> str:
    """The folder of ``packhunt.a.b`` (its first component if that is a package, else "" for a top-level module)."""
    parts = module.split(".")
    if len(parts) == 1:
        return "__init__"
    if parts[1] in ENTRY_POINTS:
        return parts[1]
    return parts[1] if (SRC / parts[1]).is_dir() else ""


def _unit(module: str) -> str:
    """What the front-end rule compares: the front-end itself, else its folder. A front-end is a module of
    ``frontends/`` or a package there (``frontends/report/``), whose modules are one front-end."""
    folder = _folder(module)
    return ".".join(module.split(".")[:3]) if folder == FRONT_ENDS else folder


def _layer(folder: str) -> int:
    for i, names in enumerate(LAYERS):
        if folder in names:
            return i
    raise AssertionError(f"src/packhunt/{folder} is in no layer of tests/test_layers.py: add it to LAYERS")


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
    folder = _folder(module) if module != "packhunt" else "__init__"
    for target, names, line in _imports(module, tree):
        where = f"{path.name}:{line} imports {target}"
        assert not target.startswith(CLI) or module in ("packhunt.__main__", CLI), f"{where}: only __main__ imports cli"
        for name in names:
            assert not name.startswith("_") or name == "__version__", f"{where}.{name}: another module's private name"
        if folder in ENTRY_POINTS:
            continue
        for t in _targets(target, names):
            other = _folder(t)
            assert other not in ENTRY_POINTS, f"{where}: import the module itself, not the package's __init__"
            assert _layer(other) <= _layer(folder), f"{where}: {other or 'the top level'} is in a higher layer than " \
                                                    f"{folder or 'the top level'}"
            if folder == FRONT_ENDS == other and module != CLI:
                assert _unit(t) == _unit(module), f"{where}: a front-end imports another front-end"


def _targets(target: str, names: list[str]) -> list[str]:
    """The modules an import reads: ``from packhunt.a import x`` reads packhunt.a.x if x is a module, else packhunt.a."""
    base = SRC.joinpath(*target.split(".")[1:])
    if base.is_dir():
        out = [f"{target}.{n}" for n in names if (base / f"{n}.py").exists() or (base / n / "__init__.py").exists()]
        return out or [target]
    return [target]


SCRIPT_FOLDERS = ("benchmarks", "examples")


@pytest.mark.parametrize("path", [p for f in SCRIPT_FOLDERS for p in sorted((ROOT / f).glob("*.py"))],
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_scripts_import_the_application_layer_or_below(path):
    tree = ast.parse(path.read_text(), str(path))
    for target, names, line in _imports("script", tree):
        for t in _targets(target, names) if target != "packhunt" else []:
            assert _layer(_folder(t)) <= _layer("app"), f"{path.name}:{line} imports {t}: a front-end"


def test_the_readme_table_is_the_layers():
    text = (ROOT / "README.md").read_text()
    table = text[text.index("## Layout: the house"):].split("\n\n")[2]
    rows = [line for line in table.splitlines()[2:] if line.startswith("|")]
    folders = [tuple(re.findall(r"`(\w+)/`", row.split("|")[2])) for row in rows]
    assert folders == [tuple(f for f in layer if f) for layer in LAYERS]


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


def _module_lines(path: Path) -> int:
    return len(path.read_text().splitlines())


@pytest.mark.parametrize("module,path,tree", MODULES, ids=[m for m, _, _ in MODULES])
def test_modules_are_short(module, path, tree):
    lines = _module_lines(path)
    assert lines <= MAX_MODULE_LINES, f"{module} ({path.name}): {lines} lines, over {MAX_MODULE_LINES}: split it by " \
                                      "responsibility"


def test_the_module_bound_sees_a_long_module(tmp_path):
    long, ok = tmp_path / "long.py", tmp_path / "ok.py"
    long.write_text("x = 1\n" * (MAX_MODULE_LINES + 1))
    ok.write_text("x = 1\n" * MAX_MODULE_LINES)
    with pytest.raises(AssertionError, match="over 500"):
        test_modules_are_short("long", long, None)
    assert _module_lines(ok) == MAX_MODULE_LINES


def test_the_checker_sees_what_it_must():
    # The checks above pass on the tree as it is; here they are shown to fail on code that breaks each rule.
    bad = ast.parse("from packhunt.frontends.cli import main\nfrom packhunt.frontends.report import _private\n"
                    "def f():\n    import packhunt.frontends.sweep\n" + "    x = 1\n" * 61)
    env = "packhunt.core.env"
    imports = _imports(env, bad)
    assert [t for t, _, _ in imports] == ["packhunt.frontends.cli", "packhunt.frontends.report",
                                          "packhunt.frontends.sweep"]  # inner imports too
    with pytest.raises(AssertionError, match="only __main__ imports cli"):
        test_imports_follow_the_layers(env, Path("env.py"), bad)
    with pytest.raises(AssertionError, match="private name"):
        test_imports_follow_the_layers(env, Path("env.py"), ast.parse("from packhunt.frontends.report import _private\n"))
    with pytest.raises(AssertionError, match="higher layer"):
        test_imports_follow_the_layers(env, Path("env.py"), ast.parse("import packhunt.frontends.sweep\n"))
    with pytest.raises(AssertionError, match="higher layer"):  # a name taken from a package is its module's
        test_imports_follow_the_layers(env, Path("env.py"), ast.parse("from packhunt.app import trained\n"))
    with pytest.raises(AssertionError, match="another front-end"):
        test_imports_follow_the_layers("packhunt.frontends.sweep", Path("sweep.py"),
                                       ast.parse("from packhunt.frontends import report\n"))
    # a package of front-end modules is one front-end: its modules import one another, not another front-end
    cells = "packhunt.frontends.report.cells"
    test_imports_follow_the_layers(cells, Path("cells.py"),
                                   ast.parse("from packhunt.frontends.report.config import ReportConfig\n"))
    with pytest.raises(AssertionError, match="another front-end"):
        test_imports_follow_the_layers(cells, Path("cells.py"), ast.parse("from packhunt.frontends import sweep\n"))
    with pytest.raises(AssertionError, match="another front-end"):
        test_imports_follow_the_layers("packhunt.frontends.export", Path("export.py"),
                                       ast.parse("from packhunt.frontends.report.cells import table3\n"))
    script = ast.parse("from packhunt.frontends.report import build_report\n")
    assert [_layer(_folder(t)) for target, names, _ in _imports("script", script) for t in _targets(target, names)] \
        == [_layer("frontends")]  # what test_scripts_import_the_application_layer_or_below refuses
    with pytest.raises(AssertionError, match="over 60 lines"):
        test_functions_are_short(env, Path("env.py"), bad)
    # A docstring does not count: the def line, a 2-line docstring and 59 lines are 62 lines, 60 without it.
    ok = ast.parse('def g():\n    """doc\n    string"""\n' + "    x = 1\n" * 59)
    assert [n for _, _, n in _function_lengths(ok)] == [60]
