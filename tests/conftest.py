"""Test-wide rules.

- Under ``CI=true`` a skipped test is a failure: CI must run the real thing, and a skip
  for a missing dependency would hide a missing install step.
- Tests marked ``regen`` rebuild the sample data (gmsh + scikit-fem, minutes); they are
  collected only with ``MESHCAD_REGEN=1``.
"""

import os

import pytest



def pytest_configure(config):
    config.addinivalue_line("markers", "regen: rebuilds sample_data (needs MESHCAD_REGEN=1)")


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
