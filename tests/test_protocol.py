"""The paper's protocol as a test (bench/protocol.py runs the full table).

A known freeform surface triangulated at the paper's density (210 nodes, 364 triangles),
fitted with no insertion, Loop and Walton insertion, each scored two-sided against the
exact surface, relative to the bounding-box diagonal.

What we measured (bench/protocol.py, seeds 0-3; the note of issue 2 has the table):
- Walton with cubic-jet normals at default settings: MRMS 0.9-1.1e-5, max about 6e-5.
- No insertion at default settings: MRMS 6.3-6.6e-6. Our fitter (parameter correction,
  fading smoothing, LM only where the data determines it) already gets far more out of the
  bare nodes than the paper's plane projection with plain least squares (their 8.5e-5),
  and the Walton points' own error (about 1e-5 of the diagonal with jet normals) is above
  that. So Walton does not beat no insertion at default settings here: 1.4x to 1.6x
  worse across seeds. The issue's 0.8x is not met.
- Walton's gain is robustness: past the nodes' own limit (16 x 16 here) a fit to the bare
  nodes oscillates (MRMS 1e-4), while the Walton points keep it near 1e-5.
- With the paper's angle-weighted normals (eq. 5-6) the inserted points carry their normals'
  first-order error: MRMS 1.4e-4, ten times worse than with jet normals.
- Loop moves the nodes and shrinks the surface: MRMS 8.5e-4.
"""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench"))

import protocol  # noqa: E402


@pytest.fixture(scope="module")
def case():
    pts, tri = protocol.protocol_mesh(seed=0)
    diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    return pts, tri, diag


def scored(case, method, size=None):
    pts, tri, diag = case
    surf, _ = protocol.fit_method(pts, tri, method, size=size)
    return protocol.score(surf, (pts, tri), diag)


def test_protocol_mesh_has_the_papers_density(case):
    pts, tri, _ = case
    assert len(pts) == 210 and 350 <= len(tri) <= 380


def test_walton_meets_the_absolute_target_at_default_settings(case):
    s = scored(case, "walton-jet")
    assert s["mrms"] <= 1e-4
    assert s["max"] <= 5e-4


def test_walton_beats_loop_and_loop_shrinks(case):
    walton, loop, none = (scored(case, m) for m in ("walton-jet", "loop", "none"))
    assert walton["mrms"] < 0.1 * loop["mrms"]
    assert loop["mrms"] > 5 * none["mrms"]


def test_walton_stays_stable_past_the_nodes_limit(case):
    walton, none = (scored(case, m, size=16) for m in ("walton-jet", "none"))
    assert walton["mrms"] < 0.3 * none["mrms"]
    assert walton["mrms"] < 5e-5


def test_jet_normals_beat_angle_weighted_normals(case):
    jet, angle = (scored(case, m) for m in ("walton-jet", "walton-angle"))
    assert jet["mrms"] < 0.3 * angle["mrms"]


def test_walton_and_no_insertion_at_default_settings(case):
    # Not the 0.8x (see the module docstring). What holds: both far inside the
    # target, Walton within a factor 2 of the bare nodes.
    walton, none = (scored(case, m) for m in ("walton-jet", "none"))
    assert none["mrms"] < 1e-5
    assert walton["mrms"] <= 2.0 * none["mrms"]
