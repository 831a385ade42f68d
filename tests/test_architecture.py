"""The package's shape: no import cycle, nothing imports upward, no global
mutable state, a public API that works as the README writes it."""
import ast
from pathlib import Path

import jaxsph as js

PKG = Path(js.__file__).parent


def _module(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports():
    """module -> the jaxsph modules it imports (anywhere in the file, function
    bodies included), resolved to modules (not packages' names)."""
    mods = {_module(p): p for p in PKG.rglob("*.py")}
    graph = {}
    for name, path in mods.items():
        pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = pkg
                for _ in range(node.level - 1):
                    base = base.rsplit(".", 1)[0]
                target = (base + "." + node.module if node.module else base) if node.level else (node.module or "")
                for a in node.names:
                    cand = target + "." + a.name
                    out.add(cand if cand in mods else target)
            elif isinstance(node, ast.Import):
                out.update(a.name for a in node.names)
        graph[name] = {m for m in out if m in mods and m != name}
    return graph


def test_the_import_graph_has_no_cycle():
    graph = _imports()
    state = {}

    def visit(m, stack):
        state[m] = "open"
        for n in graph[m]:
            if n.startswith(m + "."):  # a package importing its own submodules
                continue
            if state.get(n) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack + [m, n]))
            if n not in state:
                visit(n, stack + [m])
        state[m] = "done"

    for m in graph:
        if m not in state:
            visit(m, [])


def test_nothing_imports_upward():
    """The layers: scene and physics below the solver, the solver below what
    stands on it (calibration, sweeps, study, cost), the CLI on top."""
    graph = _imports()
    layer = {"jaxsph.cli": 4, "jaxsph.study": 3, "jaxsph.cost": 3, "jaxsph.advise": 3, "jaxsph.viscosity_map": 3, "jaxsph.viscosity_law": 3, "jaxsph.calibration": 2, "jaxsph.gradients": 2,
             "jaxsph.identify": 2, "jaxsph.sweeps": 2,
             "jaxsph.reflection": 2,
             "jaxsph.plotting": 2, "jaxsph.io": 0,
             "jaxsph.optimise": 2, "jaxsph.gas": 1, "jaxsph.gas.solver": 1, "jaxsph.gas.steepening": 1, "jaxsph.gas.driven": 1, "jaxsph.gas.calibrate": 2, "jaxsph.gas.wave_calibrate": 2, "jaxsph.gas.plot": 2, "jaxsph.gas.cost": 3, "jaxsph.gas.map": 3, "jaxsph.gas.wave_map": 3, "jaxsph.gas.wave_cost": 3, "jaxsph": 4, "jaxsph.__main__": 5}
    for m in graph:
        if m.startswith("jaxsph.solver"):
            layer[m] = 1
        for pkg in ("jaxsph.cli", "jaxsph.advise"):  # a package's modules stand where the package does
            if m.startswith(pkg + "."):
                layer[m] = layer[pkg]
    for m, deps in graph.items():
        if m == "jaxsph":
            continue
        for d in deps:
            assert layer.get(d, 0) <= layer.get(m, 0), f"{m} (layer {layer.get(m, 0)}) imports {d} (layer {layer[d]})"


def test_no_module_level_mutable_state():
    """No module binds a dict, list or set at its top level (the compile
    caches are functools.lru_cache, keyed on immutable values)."""
    for path in PKG.rglob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, (ast.Assign, ast.AnnAssign)):
                v = node.value
                if isinstance(v, (ast.Dict, ast.List, ast.Set, ast.DictComp, ast.ListComp, ast.SetComp)):
                    names = [t.id for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
                             if isinstance(t, ast.Name)]
                    assert names == ["__all__"], f"{path.name}: module-level mutable {names}"


def test_public_names_are_callable_as_the_readme_writes_them():
    for name in js.__all__:
        assert hasattr(js, name), name
    for f in ("calibrate", "sweep", "simulate", "value_and_grad", "run_study", "accuracy_cost", "make_run"):
        assert callable(getattr(js, f)), f


def test_every_name_the_readme_and_docs_give_is_exported():
    """``js.NAME`` and the effect classes written ``Name()`` in README and docs exist (the gas's in ``js.gas``)."""
    import re

    root = PKG.parent
    texts = [(root / "README.md").read_text()] + [p.read_text() for p in (root / "docs").glob("*.md")]
    names = set()
    for t in texts:
        names |= set(re.findall(r"\bjs\.([A-Za-z_]\w*)", t))
        names |= set(re.findall(r"`([A-Z][a-z]\w+)\(", t))  # class names (not J0(kr), a Bessel function)
    missing = sorted(n for n in names if not hasattr(js, n) and not hasattr(js.gas, n))
    assert not missing, missing
