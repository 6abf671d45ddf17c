"""The benchmark point sets, seeded, each with its exact surface.

Every data set is a patch of a known surface ``X(s, t)``, ``(s, t)`` in ``[0, 1]^2``:

- ``wave``: ``(s, t, 0.3 sin(2 s) cos(3 t))`` -- z = 0.3 sin(2x) cos(3y) over [0, 1]^2.
- ``cylinder``: radius 1, unit height, 150 degrees wide, symmetric about the y axis:
  ``theta = 90deg + (s - 1/2) 150deg``, ``(cos theta, sin theta, t)``.

``wave`` / ``cylinder`` hold 2,000 uniform random parameter pairs; ``wave-grid`` /
``cylinder-grid`` a 45 x 45 grid (s-major order, ``grid_shape`` set). Scores use
``exact_samples``: the exact surface on a dense grid of ``[0.03, 0.97]^2`` of its own
parameters, inside the patch and between the data points.

numpy only; runs under Debian's numpy 1.24 as well.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Dataset",
    "wave_surface",
    "cylinder_surface",
    "make",
    "fit_datasets",
    "scaling_datasets",
    "NAMES",
    "SCALING_SIZES",
]

NAMES = ("wave", "cylinder", "wave-grid", "cylinder-grid")
SCALING_SIZES = (1_000, 3_000, 10_000, 30_000, 100_000)
SCATTERED_POINTS = 2_000
GRID_POINTS = 45
SAMPLE_RANGE = (0.03, 0.97)
# One seed per family, fixed: never re-drawn to flatter a method.
SEEDS = {"wave": 20240501, "cylinder": 20240502, "scaling": 20240503}


def wave_surface(s, t):
    """z = 0.3 sin(2x) cos(3y) with (x, y) = (s, t).

    Parameters
    ----------
    s, t : (n,) float

    Returns
    -------
    (n, 3) float
    """
    s = np.asarray(s, dtype=float)
    t = np.asarray(t, dtype=float)
    return np.column_stack([s, t, 0.3 * np.sin(2.0 * s) * np.cos(3.0 * t)])


CYLINDER_SPAN = np.radians(150.0)


def cylinder_surface(s, t):
    """Radius-1 cylinder patch, 150 degrees about the y axis, z = t in [0, 1].

    Parameters
    ----------
    s, t : (n,) float

    Returns
    -------
    (n, 3) float
    """
    s = np.asarray(s, dtype=float)
    t = np.asarray(t, dtype=float)
    theta = 0.5 * np.pi + (s - 0.5) * CYLINDER_SPAN
    return np.column_stack([np.cos(theta), np.sin(theta), t])


_SURFACES = {"wave": wave_surface, "cylinder": cylinder_surface}


@dataclass
class Dataset:
    """A point set sampled from a known surface.

    Attributes
    ----------
    name : str
    points : (n, 3) float
        The data to fit.
    params : (n, 2) float
        The exact (s, t) of each point.
    surface : callable
        ``surface(s, t) -> (m, 3)``, the exact surface in its own parameters.
    grid_shape : (int, int) or None
        For gridded sets: points are ``reshape(grid_shape + (3,))``-able, s-major.
    """

    name: str
    points: np.ndarray
    params: np.ndarray
    surface: object
    grid_shape: tuple | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def diagonal(self):
        """Bounding-box diagonal of the data points (the scale of every relative score)."""
        return float(np.linalg.norm(self.points.max(axis=0) - self.points.min(axis=0)))

    def exact_samples(self, n=200):
        """The exact surface on an n x n grid of [0.03, 0.97]^2 of its parameters.

        Returns
        -------
        (n * n, 3) float
        """
        if n not in self._cache:
            g = np.linspace(SAMPLE_RANGE[0], SAMPLE_RANGE[1], int(n))
            S, T = np.meshgrid(g, g, indexing="ij")
            self._cache[n] = self.surface(S.ravel(), T.ravel())
        return self._cache[n]


def _scattered(n, seed):
    return np.random.default_rng(seed).random((int(n), 2))


def _grid(m):
    g = np.linspace(0.0, 1.0, m)
    S, T = np.meshgrid(g, g, indexing="ij")
    return np.column_stack([S.ravel(), T.ravel()])


def make(name):
    """Build one named data set: 'wave', 'cylinder', 'wave-grid', 'cylinder-grid' or 'wave-N'.

    Returns
    -------
    Dataset
    """
    if name.startswith("wave-") and name[5:].isdigit():
        n = int(name[5:])
        st = _scattered(n, SEEDS["scaling"])
        return Dataset(name, wave_surface(st[:, 0], st[:, 1]), st, wave_surface)
    family, _, kind = name.partition("-")
    if family not in _SURFACES or kind not in ("", "grid"):
        raise ValueError(f"unknown data set {name!r}; use one of {NAMES} or 'wave-<N>'")
    surf = _SURFACES[family]
    if kind == "grid":
        st = _grid(GRID_POINTS)
        shape = (GRID_POINTS, GRID_POINTS)
    else:
        st = _scattered(SCATTERED_POINTS, SEEDS[family])
        shape = None
    return Dataset(name, surf(st[:, 0], st[:, 1]), st, surf, shape)


def fit_datasets(only=None):
    """The four accuracy data sets (or those whose name contains ``only``)."""
    return [make(n) for n in NAMES if only is None or only in n]


def scaling_datasets(sizes=SCALING_SIZES):
    """Wave point sets of the given sizes, for timing."""
    return [make(f"wave-{int(n)}") for n in sizes]
