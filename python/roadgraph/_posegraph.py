"""The pose graph of :class:`roadgraph.drive.MapBuilder`: loop closures as linear
measurements of the frames' pose corrections, solved by a random-walk least squares or a
Gaussian process along the distance driven (``RegistrationParams``, "The pose graph").

A loop closure is ``(k, i, meas, across, lever_k, lever_i)``: frame ``k``'s correction minus
frame ``i``'s (``i < 0``: frame ``k``'s alone) measured as ``meas`` (dx, dy, dyaw) at a
matched place, across the road only when ``across`` (a unit vector) is given; the levers say
how the place moves per radian of each frame's yaw.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu, spsolve

#: the settings every solver here reads: a :class:`roadgraph.drive.RegistrationParams` (typed
#: loosely: this module sits below roadgraph.drive, which imports it)
RegistrationParams = Any

#: a loop closure (the module docstring)
Closure = tuple[int, int, np.ndarray, "np.ndarray | None", np.ndarray, np.ndarray]


def _lever(q: np.ndarray, pose: Any) -> np.ndarray:
    """How a point ``q`` (2,) moves per radian of yaw of a frame at ``pose``: J (q - position)."""
    return np.array([-(q[1] - pose[1]), q[0] - pose[0]], np.float64)


def _window_closures(
    closures: Sequence[Closure],
    c: np.ndarray,
    lo: int,
    hold: int = 10,
) -> list[Closure]:
    """The closures of a solve of the frames ``lo:`` only (indices from ``lo``), the older frames
    kept at their corrections ``c`` (N, 3): a closure to an older frame measures the newer one
    alone (reference -1), and the first ``hold`` frames of the window are held at their
    corrections (measurements of themselves)."""
    out: list[Closure] = []
    z = np.zeros(2)
    for kc, i, meas, across, lk, li in closures:
        if kc < lo:
            continue
        if i >= lo:
            out.append((kc - lo, i - lo, meas, across, lk, li))
        else:
            m = np.r_[meas[:2] + c[i, :2] + c[i, 2] * li, meas[2] + c[i, 2]]
            out.append((kc - lo, -1, m, across, lk, z))
    for j in range(lo, min(lo + hold, len(c))):
        out.append((j - lo, -1, c[j].copy(), None, z, z))
    return out


def _run_bias(closures: Sequence[Closure], reg: RegistrationParams, m: int) -> Any:
    """Covariance (M, M) sparse of the closure rows of :func:`_closure_rows` from an error that
    one revisit's closures share (``closure_bias_m`` per axis, ``closure_bias_deg``): the closures
    of consecutive frames (3 or fewer apart) against nearby references (15 or fewer apart) are one
    revisit, and a run of them that measures the same wrong offset (a false match repeated) is
    evidence of one error, not of as many."""
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    run, r0 = -1, 0
    prev: tuple[int, int] | None = None
    for kc, i, _, across, _, _ in closures:
        if prev is None or kc - prev[0] > 3 or abs(i - prev[1]) > 15:
            run += 1
        prev = (kc, i)
        dirs = [np.array([1.0, 0.0]), np.array([0.0, 1.0])] if across is None else [across]
        for a in dirs:
            rows += [r0, r0]
            cols += [3 * run, 3 * run + 1]
            vals += [float(a[0]), float(a[1])]
            r0 += 1
        rows.append(r0)
        cols.append(3 * run + 2)
        vals.append(1.0)
        r0 += 1
    B = sp.csr_matrix((vals, (rows, cols)), shape=(m, 3 * (run + 1)))
    var = np.tile([reg.closure_bias_m**2, reg.closure_bias_m**2, math.radians(reg.closure_bias_deg) ** 2], run + 1)
    return B @ sp.diags(var) @ B.T


def _solve_pose_graph(
    given: np.ndarray,
    closures: Sequence[Closure],
    reg: RegistrationParams,
    frame_m: float,
) -> np.ndarray:
    """Corrections (N, 3) float64 of the frames at ``given`` (N, 3): the pose graph of
    :meth:`MapBuilder.optimize` (sparse least squares, a few Huber reweightings)."""
    n = len(given)
    so = np.array([reg.odometry_m, reg.odometry_m, math.radians(reg.odometry_deg)])
    sprior = np.array([reg.prior_m, reg.prior_m, math.radians(reg.prior_deg)])
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    rhs: list[np.ndarray] = []
    sig: list[np.ndarray] = []
    robust: list[np.ndarray] = []
    r0 = 0
    # prior
    for d in range(3):
        k = np.arange(n)
        rows.append(r0 + k)
        cols.append(3 * k + d)
        vals.append(np.ones(n))
        rhs.append(np.zeros(n))
        sig.append(np.full(n, sprior[d]))
        robust.append(np.zeros(n, bool))
        r0 += n
    # odometry, per 5 m driven
    if n > 1:
        step = np.hypot(*(given[1:, :2] - given[:-1, :2]).T)
        scale = np.maximum(1.0, step / (frame_m / 8.0))
        k = np.arange(1, n)
        for d in range(3):
            rows += [r0 + k - 1, r0 + k - 1]
            cols += [3 * k + d, 3 * (k - 1) + d]
            vals += [np.ones(n - 1), -np.ones(n - 1)]
            rhs.append(np.zeros(n - 1))
            sig.append(so[d] * scale)
            robust.append(np.zeros(n - 1, bool))
            r0 += n - 1
    # loop closures
    (cr, cc, cv), cb, cs, m = _closure_rows(closures, reg)
    cr = [r0 + r for r in cr]
    r0 += m
    if cr:
        rows.append(np.asarray(cr))
        cols.append(np.asarray(cc))
        vals.append(np.asarray(cv, np.float64))
        rhs.append(np.asarray(cb, np.float64))
        sig.append(np.asarray(cs, np.float64))
        robust.append(np.ones(len(cb), bool))
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, 3 * n))
    b = np.concatenate(rhs)
    s = np.concatenate(sig)
    rob = np.concatenate(robust)
    w = 1.0 / s**2
    x = np.zeros(3 * n)
    for _ in range(4):
        AtW = A.T.multiply(w).tocsr()
        x = spsolve((AtW @ A).tocsc(), AtW @ b)
        res = np.abs(A @ x - b) / s
        hub = np.where(res > 2.0, 2.0 / np.maximum(res, 1e-12), 1.0)  # Huber at 2 sigma
        w = np.where(rob, hub, 1.0) / s**2
    return np.asarray(x, np.float64).reshape(n, 3)


def _closure_rows(closures: Sequence[Closure], reg: RegistrationParams) -> tuple[Any, np.ndarray, np.ndarray, int]:
    """The loop closures as linear measurements ``H c = y`` of the stacked corrections
    ``c = (x_0, y_0, yaw_0, x_1, ...)``: H (M, 3N) sparse rows, y (M,), sigma (M,), and M."""
    cr: list[int] = []
    cc: list[int] = []
    cv: list[float] = []
    cb: list[float] = []
    cs: list[float] = []
    r0 = 0
    for kc, i, meas, across, lk, li in closures:
        dirs = [np.array([1.0, 0.0]), np.array([0.0, 1.0])] if across is None else [across]
        pair = ((kc, 1.0, lk), (i, -1.0, li)) if i >= 0 else ((kc, 1.0, lk),)  # i < 0: of frame kc alone
        for a in dirs:
            for j, w, lev in pair:
                cr += [r0, r0, r0]
                cc += [3 * j, 3 * j + 1, 3 * j + 2]
                cv += [w * a[0], w * a[1], w * float(a @ lev)]
            cb.append(float(a @ meas[:2]))
            cs.append(reg.closure_m)
            r0 += 1
        for j, w, _ in pair:
            cr.append(r0)
            cc.append(3 * j + 2)
            cv.append(w)
        cb.append(float(meas[2]))
        cs.append(math.radians(reg.closure_deg))
        r0 += 1
    return (cr, cc, cv), np.asarray(cb, np.float64), np.asarray(cs, np.float64), r0


def _solve_drift_gp(
    given: np.ndarray,
    closures: Sequence[Closure],
    reg: RegistrationParams,
) -> tuple[np.ndarray, float]:
    """Corrections (N, 3) float64 and the amplitude chosen: the posterior mean of the drift given the loop closures,
    the drift a Gaussian process along the distance driven ``s`` with covariance
    ``(a prior)^2 exp(-(ds / drift_length_m)^2)`` per axis (cut where it falls under 1e-4, a
    sparse matrix) plus ``noise^2`` white; Cauchy-robust (reweighted at ``robust_k`` sigmas).
    The amplitude ``a`` is the one of ``reg.drift_scales`` under which the closures are most
    likely (the marginal likelihood, with the robust weights of the widest prior): closures
    that measure only white pose noise and the parse's jitter choose a small drift, which
    then moves the frames little."""
    n = len(given)
    if not closures:
        return np.zeros((n, 3)), 1.0
    (cr, cc, cv), y, sig, m = _closure_rows(closures, reg)
    H = sp.csr_matrix((np.asarray(cv, np.float64), (np.asarray(cr), np.asarray(cc))), shape=(m, 3 * n))
    dist = np.r_[0.0, np.cumsum(np.hypot(*(given[1:, :2] - given[:-1, :2]).T))]
    L = float(reg.drift_length_m)
    cut = L * math.sqrt(math.log(1e4))
    lo = np.searchsorted(dist, dist - cut, side="left")
    hi = np.searchsorted(dist, dist + cut, side="right")
    kr = np.repeat(np.arange(n), hi - lo)
    kc = np.concatenate([np.arange(a, b) for a, b in zip(lo.tolist(), hi.tolist())])
    kv = np.exp(-(((dist[kr] - dist[kc]) / L) ** 2))
    var = np.array([reg.prior_m**2, reg.prior_m**2, math.radians(reg.prior_deg) ** 2])
    nug = np.array([reg.noise_m**2, reg.noise_m**2, math.radians(reg.noise_deg) ** 2])
    rows = np.concatenate([3 * kr + d for d in range(3)])
    cols = np.concatenate([3 * kc + d for d in range(3)])
    Pd = sp.csr_matrix((np.concatenate([var[d] * kv for d in range(3)]), (rows, cols)), shape=(3 * n, 3 * n))
    Pn = sp.diags(np.tile(nug, n))
    PdHt, PnHt = (Pd @ H.T).tocsc(), (Pn @ H.T).tocsc()
    Sd, Sn = (H @ PdHt).tocsc(), (H @ PnHt).tocsc()

    def factor(a2: float, w: np.ndarray, extra: Any = None) -> Any:
        # symmetric positive definite: SuperLU's symmetric mode (diagonal pivots, A + A^T ordering)
        K = (a2 * Sd + Sn + sp.diags(sig**2 / np.maximum(w, 1e-6))).tocsc()
        if extra is not None:
            K = (K + extra).tocsc()
        return splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})

    def fit(a2: float, w0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Robust posterior at amplitude^2 ``a2``: (closure weights, alpha); from the weights
        ``w0`` (two reweightings) when given."""
        w = np.ones(m) if w0 is None else w0
        alpha = np.zeros(m)
        for _ in range(int(reg.robust_iterations) if w0 is None else 2):
            alpha = factor(a2, w).solve(y)
            res = np.abs(a2 * (Sd @ alpha) + Sn @ alpha - y) / sig
            w = 1.0 / (1.0 + (res / reg.robust_k) ** 2)  # Cauchy: a far-off closure loses its say
        return w, alpha

    scales = sorted({float(a) for a in reg.drift_scales} | {1.0})
    w, alpha = fit(scales[-1] ** 2)
    best = scales[-1]
    if len(scales) > 1:
        # the amplitude: one revisit's closures share their error (a false match repeated by
        # the next frames is one piece of evidence for a drift, not as many)
        bias = _run_bias(closures, reg, m) if reg.closure_bias_m > 0 or reg.closure_bias_deg > 0 else None
        lls = []
        for a in scales:
            lu = factor(a * a, w, bias)
            logdet = float(np.log(np.abs(lu.U.diagonal())).sum())
            lls.append(-0.5 * float(y @ lu.solve(y)) - 0.5 * logdet)
        best = scales[int(np.argmax(lls))]
        if best != scales[-1]:
            w, alpha = fit(best**2, w)
    c = best * best * (PdHt @ alpha) + PnHt @ alpha
    return np.asarray(c, np.float64).reshape(n, 3), best
