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


def test_core_uses_numpy_and_scipy_only():
    stdlib_ok = {"__future__", "math", "numbers", "warnings", "dataclasses", "functools", "os",
                 "time", "json", "itertools", "collections", "typing", "concurrent",
                 "multiprocessing", "tempfile", "contextlib"}
    for path in (PKG / "core").rglob("*.py"):
        for mod in _imports(path):
            top = mod.split(".")[0]
            assert top in {"numpy", "scipy", "meshcad_vtk"} | stdlib_ok, f"{path.name}: {mod}"


def test_the_plugin_uses_only_the_vtk_layer():
    path = ROOT / "paraview_plugin" / "meshcad_plugin.py"
    ours = [m for m in _imports(path) if m.startswith("meshcad_vtk")]
    assert ours and all(m.split(".")[1] in {"vtk", "_version"} for m in ours), ours
