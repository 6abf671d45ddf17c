"""One options object: every option's default, range and help are stated once
(meshcad_vtk.core.options) and every front end is built from them."""

import argparse

import pytest

from meshcad_vtk.cli import build_parser
from meshcad_vtk.core.options import OPTIONS, FitOptions
from meshcad_vtk.errors import InputError


def test_defaults_are_the_descriptions():
    opts = FitOptions()
    for name, opt in OPTIONS.items():
        assert getattr(opts, name) == opt.default, name
    assert list(OPTIONS) == list(opts.as_dict())


BAD = {
    "face_array": [3], "feature_angle": [0.0, 180.0, "30", True], "curvature_split": ["yes", 2],
    "insertion": ["cubic", ""], "level": [1, 65, 2.5, "center"], "normals": ["pca"],
    "degree": [0, 6, 3.0, True], "tolerance": [0.0, -1.0, float("nan"), "1"],
    "control_points": [1, 257, 4.5], "smoothing": [-1e-3, float("inf")],
    "samples": [0, 65, 1.5], "jobs": [0, -1, 2.0],
}


@pytest.mark.parametrize("name", list(OPTIONS))
def test_every_bad_value_is_refused_naming_its_option(name):
    assert name in BAD, "add the option's bad values here"
    for value in BAD[name]:
        with pytest.raises(InputError, match=name):
            FitOptions(**{name: value})


def test_combinations():
    with pytest.raises(InputError, match="not both"):
        FitOptions(tolerance=0.1, control_points=8)
    with pytest.raises(InputError, match="degree \\+ 1 = 6"):
        FitOptions(degree=5, control_points=5)
    assert FitOptions(degree=5, control_points=6).control_points == 6
    with pytest.raises(InputError, match="unknown option.*controlpoints"):
        FitOptions.of(controlpoints=8)
    base = FitOptions(tolerance=0.5)
    assert FitOptions.of(base, degree=2) == FitOptions(tolerance=0.5, degree=2)
    assert base.replace(tolerance=None).tolerance is None
    with pytest.raises(InputError):
        base.replace(degree=9)


def test_workers_never_exceed_the_tasks_or_the_cores(monkeypatch):
    import os

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert FitOptions(jobs=64).workers(10) == 2
    assert FitOptions(jobs=64).workers(1) == 1
    assert FitOptions(jobs=1).workers(10) == 1
    assert FitOptions().workers(10) == 2  # automatic: at most one per core


def test_workers_pay_when_their_start_is_less_than_the_time_they_save(monkeypatch):
    from meshcad_vtk.core import model

    monkeypatch.setattr(model, "WORKER_START", 1.0)
    # w workers: WORKER_START + T / w < T  <=>  T > WORKER_START * w / (w - 1)
    assert not model._pool_pays(1.9, 2) and model._pool_pays(2.1, 2)
    assert not model._pool_pays(1.3, 4) and model._pool_pays(1.4, 4)
    assert not model._pool_pays(100.0, 1)


@pytest.mark.parametrize("start,pool", [(1e9, False), (0.0, True)])
def test_jobs_auto_starts_workers_only_when_they_pay(start, pool, monkeypatch):
    """Automatic jobs: the largest face is fitted here and predicts the rest; with a
    start-up that never pays no worker starts, with a free one they do. The geometry is
    the same as one process's."""
    import concurrent.futures as cf
    import os

    import numpy as np

    import meshcad_vtk as mc
    from meshcad_vtk.core import model
    from tests.helpers import box_grid, hex_to_tets

    pts, hexes = box_grid((4, 3, 3), size=(20.0, 10.0, 10.0))
    mesh = mc.FEMesh(points=pts, cells={"tetra": hex_to_tets(pts, hexes)})
    started = []
    real = cf.ProcessPoolExecutor

    def counting(*a, **k):
        started.append(k.get("max_workers"))
        return real(*a, **k)

    monkeypatch.setattr(model, "WORKER_START", start)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(cf, "ProcessPoolExecutor", counting)
    auto = mc.reconstruct(mesh)
    assert bool(started) == pool
    one = mc.reconstruct(mesh, jobs=1)
    for a, b in zip(auto.faces, one.faces):
        assert np.array_equal(a.surface.control_points, b.surface.control_points)


def _reconstruct_actions():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {a.dest: a for a in sub.choices["reconstruct"]._actions}


@pytest.mark.parametrize("name", list(OPTIONS))
def test_the_command_line_is_built_from_the_options(name):
    opt = OPTIONS[name]
    action = _reconstruct_actions()[name]
    assert opt.flag in action.option_strings
    assert action.default is None  # absent means FitOptions' default, never a copy of it
    assert opt.help.rstrip(".") in action.help
    if opt.default is None:
        assert opt.auto in action.help
    if opt.choices:
        assert tuple(action.choices) == opt.choices
    if opt.kind == "bool":
        assert "--no-" + opt.flag[2:] in action.option_strings


def test_the_filters_carry_the_options_with_their_defaults():
    pytest.importorskip("vtkmodules")
    from meshcad_vtk.vtk import filters

    carried = set()
    for cls in (filters.BoundaryFaces, filters.WaltonRefine, filters.FitFaces):
        alg = cls()
        for name in cls.CARRIES:
            opt = OPTIONS[name]
            want = filters._to_vtk(opt, opt.default)
            assert getattr(alg, f"Get{opt.vtk_name}")() == want, (cls.__name__, name)
            carried.add(name)
    # Every option reaches a filter (face_array, feature_angle and curvature_split the
    # faces; Normals and Level the fit as well as the insertion).
    assert carried == set(OPTIONS)
    assert {"normals", "level"} <= set(filters.FitFaces.CARRIES)
