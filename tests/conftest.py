"""Test-wide rules.

- Under ``CI=true`` a skipped test is a failure: CI must run the real thing, and a skip
  for a missing dependency would hide a missing install step.
- Tests marked ``regen`` rebuild the sample data (gmsh + scikit-fem, minutes); they are
  collected only with ``MESHCAD_REGEN=1``.
- VTK errors fail the test (as pyvista's test suite does): once VTK is loaded, every test
  runs with a recording ``vtkOutputWindow``; a test that expects VTK errors is marked
  ``vtk_errors`` and reads them from the ``vtk_messages`` fixture.
"""

import os
import sys

import pytest


def pytest_configure(config):
    config.addinivalue_line("markers", "regen: rebuilds sample_data (needs MESHCAD_REGEN=1)")
    config.addinivalue_line(
        "markers", "vtk_errors: the test expects VTK errors (see the vtk_messages fixture)")


class VTKMessages:
    """What VTK's output window received during one test: ``errors``, ``warnings`` (str)."""

    def __init__(self):
        self.errors = []
        self.warnings = []

    def text(self):
        return "\n".join(self.errors)


@pytest.fixture(autouse=True)
def vtk_messages(request):
    """Record VTK's error and warning output during the test; fail the test on any error
    unless it is marked ``vtk_errors``. Inactive (None) while VTK is not loaded, so tests
    without VTK (and Debian's Python, which has none) are untouched."""
    if "vtkmodules.vtkCommonCore" not in sys.modules:
        yield None
        return
    from vtkmodules.util.misc import calldata_type
    from vtkmodules.util.vtkConstants import VTK_STRING
    from vtkmodules.vtkCommonCore import vtkCommand, vtkOutputWindow, vtkStringOutputWindow

    rec = VTKMessages()

    @calldata_type(VTK_STRING)
    def on_error(obj, event, text):
        rec.errors.append(str(text))

    @calldata_type(VTK_STRING)
    def on_warning(obj, event, text):
        rec.warnings.append(str(text))

    window = vtkStringOutputWindow()
    window.AddObserver(vtkCommand.ErrorEvent, on_error)
    window.AddObserver(vtkCommand.WarningEvent, on_warning)
    original = vtkOutputWindow.GetInstance()
    vtkOutputWindow.SetInstance(window)
    try:
        yield rec
    finally:
        vtkOutputWindow.SetInstance(original)
    if rec.errors and request.node.get_closest_marker("vtk_errors") is None:
        pytest.fail("VTK reported errors:\n" + rec.text(), pytrace=False)


def pytest_collection_modifyitems(config, items):
    if os.environ.get("MESHCAD_REGEN") == "1":
        return
    keep = [i for i in items if i.get_closest_marker("regen") is None]
    dropped = [i for i in items if i.get_closest_marker("regen") is not None]
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = keep


def pytest_sessionfinish(session, exitstatus):
    if os.environ.get("CI", "").lower() not in ("true", "1"):
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = len(reporter.stats.get("skipped", [])) if reporter else 0
    if skipped:
        reporter.write_line(f"CI=true: {skipped} skipped test(s) count as failures.", red=True)
        session.exitstatus = 1
