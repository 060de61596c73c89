"""The Python package's imports only point down (docs/architecture.md, "Layers").

Every package-internal import (at module level or inside a function) of a top-level component
(a module such as ``energy`` or a subpackage such as ``eval``) must name a component of a strictly
lower layer. A new top-level module must be given a layer here."""
import ast
import pathlib
import sys

import energyaction

PACKAGE = pathlib.Path(energyaction.__file__).resolve().parent
if not (PACKAGE / "eval").is_dir():   # an odd install: check the source tree instead
    PACKAGE = pathlib.Path(__file__).resolve().parents[2] / "python" / "energyaction"

#: Lowest first. Within a layer, components do not import each other.
LAYERS = (
    ("_core", "_validate", "errors", "defaults", "config", "assets", "__version__"),
    ("denoise", "nn", "action", "kinematics", "render", "data"),
    ("compose", "energy", "sim", "checkpoint", "backends", "export"),
    ("tasks", "methods", "viz", "demo_analytic"),
    ("envs", "collect"),
    ("policies",),
    ("modelset",),
    ("train",),
    ("eval",),
    ("experiment",),
    ("viewer",),
    ("demo",),
    ("cli",),
)
LAYER = {c: i for i, layer in enumerate(LAYERS) for c in layer}
#: The package's __init__ registers the Gymnasium ids (it may import ``envs``).
INIT_MAY_IMPORT = {"_core", "errors", "envs"}


def _component(path: pathlib.Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return parts[0] if parts[0] != "__init__" else "__init__"


def package_imports():
    """(importing component, imported component, file, line, 'module'|'function') of every import
    between two top-level components of the package."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("").parts
        pkg = list(rel[:-1]) if rel[-1] != "__init__" else list(rel[:-1])
        comp = _component(path)
        tree = ast.parse(path.read_text(), str(path))
        in_function = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                in_function.update(id(n) for n in ast.walk(node) if n is not node)
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.ImportFrom) and node.level > 0:
                base = pkg[:len(pkg) - (node.level - 1)]
                mod = base + (node.module.split(".") if node.module else [])
                targets = [mod + [a.name] for a in node.names] if not node.module else [mod]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("energyaction."):
                targets = [node.module.split(".")[1:]]
            elif isinstance(node, ast.Import):
                targets = [a.name.split(".")[1:] for a in node.names if a.name.startswith("energyaction.")]
            for t in targets:
                target = t[0] if t else "__init__"
                if target != comp:
                    out.append((comp, target, str(path.relative_to(PACKAGE)), node.lineno,
                                "function" if id(node) in in_function else "module"))
    return out


def test_every_component_has_a_layer():
    comps = {_component(p) for p in PACKAGE.rglob("*.py")} - {"__init__"}
    missing = sorted(c for c in comps if c not in LAYER)
    assert not missing, f"give these top-level modules a layer in tests/python/test_layers.py: {missing}"


def test_imports_point_down():
    edges = package_imports()
    assert len(edges) > 100, "the import scan found too few imports: is the package path right?"
    bad = []
    for src, dst, file, line, where in edges:
        if src == "__init__":
            if dst not in INIT_MAY_IMPORT:
                bad.append(f"{file}:{line} package __init__ imports {dst}")
            continue
        if dst not in LAYER or LAYER[dst] >= LAYER[src]:
            bad.append(f"{file}:{line} ({where} level) {src} (layer {LAYER.get(src)}) imports {dst} "
                       f"(layer {LAYER.get(dst)})")
    assert not bad, "imports that do not point down:\n" + "\n".join(bad)


def test_the_scan_sees_an_upward_import(tmp_path, monkeypatch):
    """The checker itself: a module of a low layer importing a high one is reported."""
    fake = tmp_path / "energyaction"
    (fake / "eval").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "eval" / "__init__.py").write_text("")
    (fake / "energy.py").write_text("def f():\n    from .eval import rollout\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    edges = package_imports()
    assert ("energy", "eval", "energy.py", 2, "function") in edges
