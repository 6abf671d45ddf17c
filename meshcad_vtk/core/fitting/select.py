"""Choosing a face's control net and stiffness by the error at FE nodes the fit did not
see: k-fold cross-validation (method.md, "Faces with holes, sparse faces, and choosing
the net").

The FE nodes lie on the true surface; the inserted points and the facets do not. The
max deviation at the fitted points rewards a net that threads every point, however it
swings between them. So some of the nodes are held out in turn, the net is fitted
without them, and its distance to them is the honest error; the net and the uniform
thin-plate weight (the stiffness) with the least held-out error are kept.

Held out with a node go the points inserted on its triangles (they were made from it:
keeping them would let the fit see the node anyway). The nodes on the face's border are
never held out: the edge curves pin them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import FitError
from .problem import NetProblem

#: Folds of the cross-validation.
FOLDS = 5
#: Fewest nodes that can be held out for the cross-validation to run (two per fold).
MIN_HELD_OUT = 2 * FOLDS
#: Uniform thin-plate weights tried, relative to the data term (0: the fading smoothing
#: only, as without cross-validation); a decade apart, the sensitivity of a smoothing
#: spline to its weight.
STIFFNESS = (0.0, 1e-4, 1e-3, 1e-2, 1e-1)
#: Each net direction is tried at these fractions of the grown net (and one step above).
NET_STEPS = (1.25, 1.0, 0.8, 0.64, 0.5)
#: Newton steps that take a held-out node from its parameters on the full fit to its foot
#: point on a refitted surface (a warm start: the surfaces differ little).
HELD_OUT_NEWTON = 6


@dataclass
class HoldOut:
    """Which points may be held out, and what goes with each.

    Attributes
    ----------
    nodes : (k,) int
        Indices (into the fitted points) of the FE nodes that may be held out.
    companions : scipy.sparse matrix (k, n_points), optional
        Row i: the other points to leave out with ``nodes[i]`` (those inserted on its
        triangles).
    """

    nodes: np.ndarray
    companions: object = None


@dataclass
class Choice:
    """The chosen net and stiffness, and the held-out RMS error of every pair tried."""

    net: tuple
    stiffness: float
    error: float
    tried: dict


def folds(holdout, n_points, k=FOLDS, seed=0):
    """Per fold: (held-out nodes, every point left out), from a seeded shuffle."""
    order = np.random.default_rng(seed).permutation(len(holdout.nodes))
    out = []
    comp = None if holdout.companions is None else holdout.companions.tocsr()
    for part in np.array_split(order, k):
        nodes = holdout.nodes[part]
        drop = nodes if comp is None else np.concatenate([nodes, comp[part].indices])
        out.append((nodes, np.unique(drop).astype(np.int64)))
    return out


def held_out_error(points, uv, weights, net, degree, periodic_u, smoothing, stiffnesses,
                   splits, periodic_v=False):
    """RMS distance of held-out nodes to the fits without them, for each stiffness.

    Least squares at fixed parameters (those of the fit on all points): the normal
    system of all points less each fold's rows, one solve per fold and stiffness.

    Returns
    -------
    dict[float, float]
    """
    prob = NetProblem(points, net, degree, periodic_u, smoothing, weights, periodic_v=periodic_v)
    rows = prob.rows(uv)
    gram = prob.gram(rows, weights)
    rhs = prob.rhs(rows)
    regs = {mu: prob.regulariser(rows, mu) for mu in stiffnesses}
    sq = {mu: 0.0 for mu in stiffnesses}
    count = 0
    for nodes, drop in splits:  # loop over folds (FOLDS)
        w_drop = None if weights is None else weights[drop]
        rows_d = prob.rows(uv[drop])
        g = gram - prob.gram(rows_d, w_drop)
        r = rhs - rows_d.rmatvec(points[drop] if w_drop is None else points[drop] * w_drop[:, None])
        for mu in stiffnesses:
            try:
                c = prob.solve(g + regs[mu], r)
            except FitError:
                sq[mu] = np.inf
                continue
            # The node's distance to the refitted surface, from its foot point on the fit
            # with it: a point distance at fixed parameters would count the other net's
            # tangential drift as error, which favours the net the parameters came from.
            s = prob.surface(c)
            _, _, foot = s.project(points[nodes], u0=uv[nodes, 0], v0=uv[nodes, 1],
                                   iterations=HELD_OUT_NEWTON)
            d = foot - points[nodes]
            sq[mu] += float(np.einsum("ij,ij->", d, d))
        count += len(nodes)
    return {mu: float(np.sqrt(v / max(count, 1))) for mu, v in sq.items()}


def _ladder(n, lowest, cap):
    """Net sizes of one direction to try around n: NET_STEPS of it, within [lowest, cap]."""
    out = sorted({int(min(cap, max(lowest, round(n * f)))) for f in NET_STEPS})
    return out


def choose_net(points, uv, weights, net, degree, periodic_u, smoothing, holdout, *,
               cap=None, max_total=None, periodic_v=False):
    """The net near ``net`` and the stiffness with the least held-out error.

    A coordinate search: the stiffness at ``net``, then the u size, then the v size
    (each over :data:`NET_STEPS` of the grown net), then the stiffness again.

    Parameters
    ----------
    points : (n, 3) float
    uv : (n, 2) float
        Parameters of the points (from the fit on all of them).
    weights : (n,) float or None
    net : (int, int)
        The grown net.
    holdout : HoldOut
    cap : (int, int), optional
        Largest net per direction.
    max_total : int, optional
        Most control points in all (the data's own limit).

    Returns
    -------
    Choice or None
        None when too few nodes can be held out.
    """
    if len(holdout.nodes) < MIN_HELD_OUT:
        return None
    splits = folds(holdout, len(points))
    ku, kv = degree
    low_u = ku + 1 + (1 if periodic_u else 0)
    low_v = kv + 1 + (1 if periodic_v else 0)
    cap = cap or (max(net[0], 4 * net[0]), max(net[1], 4 * net[1]))
    tried = {}

    def score(nt, mus):
        key_missing = [mu for mu in mus if (nt, mu) not in tried]
        if key_missing:
            errs = held_out_error(points, uv, weights, nt, degree, periodic_u, smoothing,
                                  key_missing, splits, periodic_v)
            tried.update({(nt, mu): e for mu, e in errs.items()})
        return min((tried[(nt, mu)], mu) for mu in mus)

    best_err, best_mu = score(tuple(net), STIFFNESS)
    best_net = tuple(net)
    for axis in (0, 1):
        lo, hi = (low_u, cap[0]) if axis == 0 else (low_v, cap[1])
        for size in _ladder(net[axis], lo, hi):
            cand = (size, best_net[1]) if axis == 0 else (best_net[0], size)
            if max_total is not None and cand[0] * cand[1] > max(max_total, net[0] * net[1]):
                continue
            err, _ = score(cand, (best_mu,))
            if err < best_err:
                best_err, best_net = err, cand
    best_err, best_mu = score(best_net, STIFFNESS)
    return Choice(net=best_net, stiffness=best_mu, error=best_err,
                  tried={f"{k[0][0]}x{k[0][1]}@{k[1]:g}": v for k, v in tried.items()})
