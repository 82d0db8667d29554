"""The package's layers: imports point one way, and only ui/ touches matplotlib, meshcat, tqdm.

Parsed from the source (ast), not imported: a test of the code as written."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pkm_pin

PKG = Path(pkm_pin.__file__).resolve().parent
#: Lower rank = lower layer; a module may import its own layer or lower ones only.
LAYERS = {"exceptions": 0, "registry": 0, "io": 0, "checks": 0, "progress": 0, "_version": 0,
          "description": 1,
          "dynamics": 2, "models": 3, "robot": 4, "reference": 5, "control": 6, "sim": 7,
          "studies": 8, "ui": 9, "__init__": 10}
UI_ONLY = ("matplotlib", "meshcat", "tqdm", "umsgpack", "IPython")
#: Thin lazy calls into ui/: a result object's ``.plot()`` (python-control style), and the bar
#: of ``progress=True`` / ``"auto"`` (pkm_pin.progress.progress_bar), imported only when drawn.
LAZY_UI_ALLOWED = {"plot", "progress_bar"}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(["pkm_pin", *parts]) if parts != ["__init__"] else "pkm_pin"


def _imports(path: Path):
    """(imported module, is_top_level, enclosing function name) of a file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    me = _module_name(path)
    package = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
    out = []

    def visit(node, func):
        for child in ast.iter_child_nodes(node):
            f = child.name if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef) else func
            if isinstance(child, ast.Import):
                out.extend((a.name, func is None, func) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - child.level + 1]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module
                names = [mod] if child.module or not child.level else []
                if not child.module:  # from . import x
                    names = [f"{mod}.{a.name}" for a in child.names]
                out.extend((n, func is None, func) for n in names)
            visit(child, f)

    visit(tree, None)
    return out


def _files():
    return sorted(PKG.rglob("*.py"))


def _layer(mod: str) -> int:
    parts = mod.split(".")
    return LAYERS["__init__"] if len(parts) == 1 else LAYERS[parts[1]]


def test_every_module_has_a_layer():
    for f in _files():
        mod = _module_name(f)
        assert mod == "pkm_pin" or mod.split(".")[1] in LAYERS, f"{mod}: add it to a layer"


def test_module_level_imports_point_down_and_have_no_cycle():
    graph: dict[str, set[str]] = {}
    for f in _files():
        me = _module_name(f)
        for mod, top, _ in _imports(f):
            if not mod.startswith("pkm_pin") or not top:
                continue
            graph.setdefault(me, set()).add(mod)
            if me != "pkm_pin":
                assert _layer(mod) <= _layer(me), f"{me} imports the higher layer {mod}"
    # Cycles among modules (a package counts as its __init__).
    state: dict[str, int] = {}

    def dfs(node, stack):
        state[node] = 1
        for nxt in graph.get(node, ()):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*stack, node, nxt]))
            if state.get(nxt) is None:
                dfs(nxt, [*stack, node])
        state[node] = 2

    for node in list(graph):
        if state.get(node) is None:
            dfs(node, [])


def test_only_ui_imports_plotting_replay_and_progress_bars():
    for f in _files():
        me = _module_name(f)
        in_ui = me.startswith("pkm_pin.ui")
        for mod, _, func in _imports(f):
            if mod.split(".")[0] in UI_ONLY:
                assert in_ui, f"{me} imports {mod} outside ui/"
            if mod.startswith("pkm_pin.ui") and not in_ui:
                assert func in LAZY_UI_ALLOWED, f"{me} imports {mod} in {func}()"


def test_no_library_call_switches_the_matplotlib_backend():
    """No ``matplotlib.use(...)`` and no pyplot (its global figure registry and backend): figures
    are ``matplotlib.figure.Figure`` objects."""
    for f in _files():
        tree = ast.parse(f.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                assert not (node.func.attr == "use" and isinstance(node.func.value, ast.Name)
                            and node.func.value.id == "matplotlib"), f"{f}:{node.lineno}"
        assert not any(m.startswith("matplotlib.pyplot") for m, _, _ in _imports(f)), f


def test_core_import_loads_no_ui_package():
    """Importing the facade and every core layer loads none of the ui packages (runtime check
    of what the source says)."""
    code = ("import sys, pkm_pin, pkm_pin.studies.scenarios, pkm_pin.studies.model_error, "
            "pkm_pin.reference.gcode; "
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            f"{UI_ONLY!r} or m.startswith('pkm_pin.ui')]; print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
