"""The import rules of the architecture (README "Layout"), checked on the source: imports
point one way, and each third-party stack has one importer."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PKG = ROOT / "meshcad_vtk"
# Shared base modules every layer may use.
BASE = {"errors", "_files", "_version"}
# Layer -> the layers of ours it may import.
ALLOWED = {
    "core": {"core"},
    "io": {"core", "io"},
    "cad": {"core", "cad"},
    "vtk": {"core", "io", "cad", "vtk"},
}
# Inside core/, in pipeline order: each part -> the parts of core it may import. The base
# (_checks, options) is shared; edges and model sit on top.
CORE_BASE = {"_checks", "options"}
CORE_ALLOWED = {
    "topology": {"topology"},
    "insertion": {"topology", "insertion"},
    "spline": {"spline"},
    "fitting": {"topology", "spline", "fitting"},
    "edges": {"topology", "spline", "fitting", "edges"},
}
# Third-party stack -> the only layer that imports it.
OWNER = {"meshio": "io", "OCP": "cad", "vtkmodules": "vtk", "paraview": "paraview_plugin"}


def _imports(path):
    """(module names imported, resolved to meshcad_vtk-relative dotted names or absolute)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(ROOT).with_suffix("").parts  # e.g. ("meshcad_vtk", "core", "fit")
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(rel[:-1])
                if path.name == "__init__.py":
                    base = list(rel[:-1])
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
                if not node.module:
                    out += [mod + "." + a.name for a in node.names]
                    continue
                out.append(mod)
            else:
                out.append(node.module)
    return out


def _layer(path):
    parts = path.relative_to(PKG).parts
    return parts[0] if len(parts) > 1 else path.stem


SOURCES = sorted(PKG.rglob("*.py"))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_one_way(path):
    layer = _layer(path)
    for mod in _imports(path):
        top = mod.split(".")[0]
        if top in OWNER:
            assert OWNER[top] == layer, f"{path.name} imports {mod}: only {OWNER[top]}/ may"
        if top == "vtk":
            pytest.fail(f"{path.name} imports the vtk meta-module; use vtkmodules.*")
        if top != "meshcad_vtk":
            continue
        target = mod.split(".")[1] if "." in mod else ""
        if target in BASE or layer not in ALLOWED:
            continue  # pipeline, cli, pvsetup and the base use them all
        assert target in ALLOWED[layer], f"{path.relative_to(ROOT)} ({layer}) imports {mod}"


def _core_part(path):
    parts = path.relative_to(PKG / "core").parts
    return parts[0] if len(parts) > 1 else path.stem


CORE_SOURCES = sorted((PKG / "core").rglob("*.py"))


@pytest.mark.parametrize("path", CORE_SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_core_parts_in_pipeline_order(path):
    part = _core_part(path)
    for mod in _imports(path):
        names = mod.split(".")
        if names[:2] != ["meshcad_vtk", "core"] or len(names) < 3:
            continue
        target = names[2]
        if target in CORE_BASE or part not in CORE_ALLOWED:
            continue  # the base and model/__init__ use them all
        if part in CORE_BASE:
            pytest.fail(f"{path.relative_to(ROOT)}: the core base imports {mod}")
        assert target in CORE_ALLOWED[part], f"{path.relative_to(ROOT)} ({part}) imports {mod}"


def _private_names(path):
    """(module, name) of every private name imported from one of our modules."""
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(ROOT).with_suffix("").parts
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom) or node.module == "__future__":
            continue
        if node.level:
            base = list(rel[:-1])[: len(rel) - 1 - (node.level - 1)]
            mod = ".".join(base + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        if not mod.startswith("meshcad_vtk"):
            continue
        folder = ROOT.joinpath(*mod.split("."))
        for a in node.names:
            # A private *module* of a package is its own business; a private function,
            # class or constant belongs to the module that defines it.
            is_module = (folder / f"{a.name}.py").exists() or (folder / a.name).is_dir()
            dunder = a.name.startswith("__") and a.name.endswith("__")
            if a.name.startswith("_") and not is_module and not dunder:
                out.append((mod, a.name))
    return out


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_imports_a_private_name(path):
    assert _private_names(path) == []


def test_the_private_name_check_sees_one():
    # The check itself: a module that imports a private name is caught.
    bad = PKG / "core" / "_private_check_probe.py"
    bad.write_text("from .topology.boundary import _cycles\n")
    try:
        assert _private_names(bad) == [("meshcad_vtk.core.topology.boundary", "_cycles")]
    finally:
        bad.unlink()


def test_core_uses_numpy_and_scipy_only():
    stdlib_ok = {"__future__", "math", "numbers", "warnings", "dataclasses", "functools", "os",
                 "time", "json", "itertools", "collections", "typing", "concurrent",
                 "multiprocessing", "tempfile", "contextlib", "heapq"}
    for path in (PKG / "core").rglob("*.py"):
        for mod in _imports(path):
            top = mod.split(".")[0]
            assert top in {"numpy", "scipy", "meshcad_vtk"} | stdlib_ok, f"{path.name}: {mod}"


def test_the_plugin_uses_only_the_vtk_layer():
    path = ROOT / "paraview_plugin" / "meshcad_plugin.py"
    ours = [m for m in _imports(path) if m.startswith("meshcad_vtk")]
    assert ours and all(m.split(".")[1] in {"vtk", "_version"} for m in ours), ours
