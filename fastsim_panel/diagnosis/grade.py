"""Road-grade profile fits on the residual, jointly with the nuisance terms that are not grade.

Pure numeric functions behind :class:`fastsim_panel.diagnosis.effects.RoadGrade` (SI units and
kW; no simulation here: the engine's sensitivities come in as arrays).

The grade power of the model is linear in the grade of each distance segment,
``P(t) ~ a(t) s(t) g[seg(t)]``: ``a(t)`` the ascent power of a unit grade (``m g v``) [kW],
``s(t)`` the engine's sensitivity of the measured channel to ascent power (motor / battery
efficiency, regeneration limits) [-].  A profile is fitted by ridge least squares jointly with
nuisance terms that are not grade (an offset: an auxiliary load; a constant grade over the whole
trip: power ~ m g v everywhere, which rolling resistance or a drivetrain loss gives as well), so
only the profile's *shape along the distance* is the evidence.

That shape can still take up any slow residual while the car moves: a ridge profile with one
grade per few hundred metres is flexible, and where the speed varies little a grade is a power
that changes along the trip like any load.  The load that changes most on a road trip is the
cabin's: a heater warming the cabin draws several times its steady power in the first minutes
(the recorded heater power of the TUM BMW i3 winter trips follows ``P_ss + P_0 exp(-t / tau)``
with ``tau`` 120-300 s and ``P_0`` five or more times ``P_ss``).  So the nuisance terms include
such a warm-up decay (:func:`choose_warmup`), in the evidence and in the profile reported: a cabin
warm-up is not taken for a climb at the start of the trip and a descent later.

What the battery power alone does not fix is the net climb: a constant grade is power ~ m g v,
like rolling resistance, and where the speed grows along the trip (town, then motorway) it also
trades against the warm-up decay.  The evidence is the shape; the reported net climb is the least-
squares one and is bounded by the caller (``RoadGrade.max_net_grade``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


def warmup_column(time_s: np.ndarray, tau_s: float) -> np.ndarray:
    """Cabin warm-up shape ``exp(-(t - t0) / tau)`` [-] (unit power at key-on).

    Parameters
    ----------
    time_s : ndarray
        Time of each second [s].
    tau_s : float
        Time constant [s] (> 0).

    Returns
    -------
    ndarray
        Shape ``(len(time_s), 1)`` [-].
    """
    t = np.asarray(time_s, float)
    return np.exp(-(t - (t[0] if len(t) else 0.0)) / float(tau_s))[:, None]


def segments_of(dist_m: np.ndarray, segment_m: float) -> tuple[np.ndarray, int]:
    """Segment index of each second along the travelled distance.

    Parameters
    ----------
    dist_m : ndarray
        Cumulative distance at each second [m] (non-decreasing, first 0).
    segment_m : float
        Segment length [m] (> 0); the last, partial segment is merged into the one before.

    Returns
    -------
    seg : ndarray of int
        Segment of each second [-].
    n_seg : int
        Number of segments [-].
    """
    dist_m = np.asarray(dist_m, float)
    last = int(dist_m[-1] // segment_m) if len(dist_m) else 0
    seg = np.minimum((dist_m / segment_m).astype(int), last)
    return seg, int(seg.max()) + 1 if len(seg) else 1


def segment_starts(seg: np.ndarray, n_seg: int) -> np.ndarray | None:
    """First second of each segment when the segments are consecutive runs of seconds.

    Along the travelled distance (:func:`segments_of`) each segment is one run of seconds, in
    order, none empty (a second covers less than a segment): per-segment sums are then sums
    over contiguous slices (``np.add.reduceat``), of all columns at once.

    Parameters
    ----------
    seg : ndarray of int
        Segment of each second [-].
    n_seg : int
        Number of segments [-].

    Returns
    -------
    ndarray of int or None
        Index of the first second of each segment [-]; ``None`` when the segments are not
        consecutive non-empty runs ``0, 1, ..., n_seg - 1``.
    """
    seg = np.asarray(seg)
    if len(seg) == 0 or seg[0] != 0 or seg[-1] != n_seg - 1:
        return None
    step = np.diff(seg)
    if np.any((step != 0) & (step != 1)):
        return None
    return np.concatenate([[0], np.flatnonzero(step) + 1])


def _segment_sums(x: np.ndarray, seg: np.ndarray, n_seg: int, starts: np.ndarray | None) -> np.ndarray:
    """Sum of the rows of ``x`` (shape ``(n, q)``) over the seconds of each segment, ``(n_seg, q)``."""
    if starts is not None:
        return np.add.reduceat(x, starts, axis=0)
    q = x.shape[1]
    idx = (np.asarray(seg)[:, None] * q + np.arange(q)).ravel()
    return np.bincount(idx, weights=x.ravel(), minlength=n_seg * q).reshape(n_seg, q)


def solve_profile(r_kw: np.ndarray, cols_kw: np.ndarray, seg: np.ndarray, n_seg: int, mask: np.ndarray,
                  smooth: float, max_grade: float, zero_mean: bool = True,
                  extra_kw: np.ndarray | None = None,
                  starts: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Segment grades [-] by ridge least squares, jointly with the nuisance terms.

    Minimises ``sum_mask (r - N beta - cols g[seg])^2 + lam |D g|^2`` with the nuisance columns
    ``N``: an offset [kW], with ``zero_mean`` a constant grade (``cols``), and ``extra_kw``
    (e.g. a cabin warm-up decay, :func:`warmup_column`); ``D`` the first difference between
    neighbouring segments, ``lam = 0.05 smooth mean(cols^2) n_mask / n_seg``.  With
    ``zero_mean`` the time-weighted mean of ``g`` is held at zero by a stiff penalty (the
    constant grade takes it).  The normal equations are assembled per segment (sums over each
    segment's seconds of all products at once, :func:`segment_starts`), the design having one
    column per segment.

    Parameters
    ----------
    r_kw : ndarray
        Residual to explain [kW].
    cols_kw : ndarray
        Channel change per unit grade at each second, ``a(t) s(t)`` [kW].
    seg : ndarray of int
        Segment of each second [-].
    n_seg : int
        Number of segments [-].
    mask : ndarray of bool
        Seconds fitted.
    smooth : float
        Smoothness weight [-].
    max_grade : float
        Bound of the returned grades [-] (clipped).
    zero_mean : bool, optional
        Fit the profile's shape only (its mean goes to the constant grade); ``False``: the net
        climb too.
    extra_kw : ndarray, optional
        Further nuisance columns, shape ``(n, k)`` [kW per unit coefficient].
    starts : ndarray of int, optional
        :func:`segment_starts` of ``seg`` (found here when not given).

    Returns
    -------
    g : ndarray
        Grade of each segment [-].
    nuisance_kw : ndarray
        The fitted nuisance terms' power at each second [kW].
    """
    g, nuis = _solve_many(r_kw, np.asarray(cols_kw, float)[None], seg, n_seg, np.asarray(mask, bool)[None],
                          smooth, max_grade, zero_mean, None if extra_kw is None else np.asarray(extra_kw, float)[None],
                          starts)
    return g[0], nuis[0]


def _penalised_solve(a: np.ndarray, b: np.ndarray, cc: np.ndarray, lam: np.ndarray, dtd: np.ndarray,
                     scale: np.ndarray, n_seg: int) -> np.ndarray:
    """Solve the batched normal equations ``a x = b`` after adding, in place, the segments' own
    squares ``cc``, the smoothness penalty ``lam D'D`` (``dtd`` its diagonal, ``-lam`` beside it),
    a ridge ``1e-6 scale`` on the segments and ``1e-9`` on the nuisance diagonal.

    ``a`` shape ``(B, p, p)`` with the ``n_seg`` segment unknowns first; returns ``(B, p)``.
    """
    n_b, p = a.shape[0], a.shape[1]
    flat = a.reshape(n_b, -1)  # a view: the diagonals by stride
    flat[:, 0:n_seg * (p + 1):p + 1] += cc + (lam[:, None] * dtd + 1e-6 * scale[:, None])
    if n_seg > 1:
        flat[:, 1:(n_seg - 1) * (p + 1):p + 1] -= lam[:, None]
        flat[:, p:(n_seg - 1) * (p + 1) + p:p + 1] -= lam[:, None]
    dn = flat[:, n_seg * (p + 1)::p + 1]
    dn += 1e-9 * np.maximum(dn, 1.0)
    return np.linalg.solve(a, b[..., None])[..., 0]


def _solve_many(r_kw: np.ndarray, cols_kw: np.ndarray, seg: np.ndarray, n_seg: int, mask: np.ndarray,
                smooth: float, max_grade: float, zero_mean: bool, extra_kw: np.ndarray | None,
                starts: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`solve_profile` of ``B`` problems at once (the rows of ``cols_kw``, ``mask``, ``extra_kw``).

    ``r_kw`` shape ``(n,)`` or ``(B, n)``; ``cols_kw`` and ``mask`` ``(B, n)``; ``extra_kw``
    ``(B, n, e)`` or ``None``.  Returns the grades ``(B, n_seg)`` [-] and the nuisance power
    ``(B, n)`` [kW]: each row as :func:`solve_profile` gives it for that row alone.
    """
    m = np.asarray(mask, bool)
    cols = np.asarray(cols_kw, float)
    n_b, n = cols.shape
    n_extra = int(np.shape(extra_kw)[2]) if extra_kw is not None and np.size(extra_kw) else 0
    k = 1 + int(bool(zero_mean)) + n_extra
    # the per-second columns [c | N (offset, constant grade, extra) | r]; N kept unmasked for the
    # nuisance power returned, the rest zero outside the mask
    z = np.empty((n_b, n, k + 2))
    z[..., 0] = cols
    z[..., 1] = 1.0
    if zero_mean:
        z[..., 2] = cols
    if n_extra:
        z[..., k + 1 - n_extra:k + 1] = extra_kw
    z[..., k + 1] = r_kw
    nn = z[..., 1:k + 1].copy()
    z[~m] = 0.0
    if starts is None:
        starts = segment_starts(seg, n_seg)
    zc = z * z[..., :1]
    if starts is not None:  # per segment: c c, c N_j, c r
        s = np.add.reduceat(zc, starts, axis=1)
    else:
        s = np.stack([_segment_sums(row, seg, n_seg, None) for row in zc])
    nm = z[..., 1:k + 1]
    nmt = nm.transpose(0, 2, 1)
    p = n_seg + k
    a = np.zeros((n_b, p, p))
    b = np.empty((n_b, p))
    a[:, :n_seg, n_seg:] = s[..., 1:k + 1]
    a[:, n_seg:, :n_seg] = s[..., 1:k + 1].transpose(0, 2, 1)
    a[:, n_seg:, n_seg:] = nmt @ nm
    b[:, :n_seg] = s[..., k + 1]
    b[:, n_seg:] = (nmt @ z[..., k + 1:k + 2])[..., 0]
    n_m = m.sum(axis=1)
    cc = s[..., 0]
    scale = np.where(n_m > 0, np.sum(cc, axis=1) / np.maximum(n_m, 1), 1.0)
    lam = smooth * scale * np.maximum(n_m / n_seg, 1.0) * 0.05
    # lam D'D (D the first difference, D'D tridiagonal: 1, 2, ..., 2, 1 and -1 beside) + a ridge
    dtd = np.full(n_seg, 2.0)
    dtd[[0, -1]] = 1.0 if n_seg > 1 else 0.0
    if zero_mean:
        if starts is not None:
            w = np.diff(np.append(starts, n)).astype(float)
        else:
            w = np.bincount(seg, minlength=n_seg).astype(float)
        w /= w.sum()
        a[:, :n_seg, :n_seg] = (1e3 * scale * n_m)[:, None, None] * np.outer(w, w)
    sol = _penalised_solve(a, b, cc, lam, dtd, scale, n_seg)
    return np.clip(sol[:, :n_seg], -max_grade, max_grade), (nn @ sol[:, n_seg:, None])[..., 0]


def fit_profile(r_kw: np.ndarray, a_unit_kw: np.ndarray, s_up: np.ndarray, s_dn: np.ndarray, seg: np.ndarray,
                n_seg: int, mask: np.ndarray, smooth: float, max_grade: float, zero_mean: bool = True,
                extra_kw: np.ndarray | None = None,
                starts: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A grade profile with the up- or downhill sensitivity of each second chosen by its sign.

    Starts from the mean sensitivity and re-solves twice with ``s_up`` where the fitted grade
    is >= 0 and ``s_dn`` elsewhere (regeneration on descents is limited differently than
    traction on climbs).

    Parameters
    ----------
    r_kw : ndarray
        Residual to explain [kW].
    a_unit_kw : ndarray
        Ascent power of a unit grade at each second [kW].
    s_up, s_dn : ndarray
        Sensitivity of the channel to ascent power uphill / downhill [-].
    seg, n_seg, mask, smooth, max_grade, zero_mean, extra_kw, starts
        As :func:`solve_profile`.

    Returns
    -------
    g : ndarray
        Grade of each segment [-].
    sens : ndarray
        Sensitivity used at each second [-].
    nuisance_kw : ndarray
        The nuisance terms' power at each second [kW].
    """
    g, sens, nuis = _fit_many(r_kw, a_unit_kw, s_up, s_dn, seg, n_seg, np.asarray(mask, bool)[None], smooth,
                              max_grade, zero_mean, None if extra_kw is None else np.asarray(extra_kw, float)[None],
                              starts)
    return g[0], sens[0], nuis[0]


def _fit_many(r_kw, a_unit_kw, s_up, s_dn, seg, n_seg, masks, smooth, max_grade, zero_mean, extra_kw, starts):
    """:func:`fit_profile` of several masks (rows of ``masks``, ``extra_kw`` ``(B, n, e)``) at once.

    Each row iterates its up- / downhill sensitivities as :func:`fit_profile` does for it alone
    (the third solve only for the rows whose signs changed); returns ``(B, n_seg)`` grades [-],
    ``(B, n)`` sensitivities [-] and ``(B, n)`` nuisance power [kW].
    """
    if starts is None:
        starts = segment_starts(seg, n_seg)
    a_unit_kw, s_up, s_dn = (np.asarray(x, float) for x in (a_unit_kw, s_up, s_dn))
    n_b = len(masks)
    sens = np.broadcast_to(0.5 * (s_up + s_dn), (n_b, len(s_up)))
    g, nuis = _solve_many(r_kw, a_unit_kw * sens, seg, n_seg, masks, smooth, max_grade, zero_mean, extra_kw, starts)
    up = g >= 0
    sens = np.where(up[:, seg], s_up, s_dn)
    g, nuis = _solve_many(r_kw, a_unit_kw * sens, seg, n_seg, masks, smooth, max_grade, zero_mean, extra_kw, starts)
    # a second pass only where the signs changed (the same sensitivities again: the same solution)
    redo = np.flatnonzero(np.any((g >= 0) != up, axis=1))
    if len(redo):
        sens_r = np.where((g[redo] >= 0)[:, seg], s_up, s_dn)
        g_r, nuis_r = _solve_many(r_kw, a_unit_kw * sens_r, seg, n_seg, masks[redo], smooth, max_grade, zero_mean,
                                  None if extra_kw is None else extra_kw[redo], starts)
        g[redo], nuis[redo], sens[redo] = g_r, nuis_r, sens_r
    return g, sens, nuis


def _fit_folds(design: "ProfileDesign", r_kw: np.ndarray, train: np.ndarray, cols: np.ndarray | None,
               zero_mean: bool = True) -> tuple:
    """:func:`_fit_many` of every (warm-up column, training mask) pair, from per-segment sums.

    The rows are column-major, mask-minor (``cols[i]`` with each row of ``train``), as
    :func:`choose_warmup` batches them; ``cols`` ``(n_col, n, 1)`` or ``None`` (no column
    besides the offset and, with ``zero_mean``, the constant grade).  Every row's normal
    equations are sums over its training seconds of products of the same per-second columns:
    the sensitivity of each segment is one of three (the mean, the up- or the downhill one),
    the warm-up column one of ``n_col``.  So the per-segment sums of all those products are
    taken once per training mask (one :func:`numpy.add.reduceat` over the seconds zeroed
    outside the mask: the same additions as :func:`_solve_many` makes), and each of the up to
    three solves of a row picks its segments' sums instead of summing its seconds again.  Needs
    consecutive segments (``design._starts``); returns as :func:`_fit_many`.
    """
    starts = design._starts
    n_seg, seg = design.n_seg, design.seg
    a = np.asarray(design.a_unit_kw, float)
    s_up, s_dn = np.asarray(design.s_up, float), np.asarray(design.s_dn, float)
    r = np.asarray(r_kw, float)
    n = len(r)
    m = np.asarray(train, bool)
    n_fold = len(m)
    has_e = cols is not None and np.size(cols) > 0
    e = np.asarray(cols, float)[..., 0] if has_e else np.zeros((1, n))  # (n_col, n)
    n_tau = len(e)
    s3 = np.stack([0.5 * (s_up + s_dn), s_up, s_dn])  # the three sensitivities, (3, n)
    c3 = a * s3  # the grade column with each, (3, n)
    # per-second products: [c c, c, c r] (3 each), [c e] (3 x n_col, x-major), [e, e e, e r]
    # (n_col each), [1, r]
    q_cc, q_c, q_cr, q_ce = 0, 3, 6, 9
    q_e = q_ce + 3 * n_tau
    q_ee, q_er = q_e + n_tau, q_e + 2 * n_tau
    q_1 = q_e + 3 * n_tau
    prod = np.empty((q_1 + 2, n))
    prod[q_cc:q_cc + 3] = c3 * c3
    prod[q_c:q_c + 3] = c3
    prod[q_cr:q_cr + 3] = c3 * r
    prod[q_ce:q_e] = (c3[:, None, :] * e[None, :, :]).reshape(3 * n_tau, n)
    prod[q_e:q_ee] = e
    prod[q_ee:q_er] = e * e
    prod[q_er:q_1] = e * r
    prod[q_1] = 1.0
    prod[q_1 + 1] = r
    # (n_mask, Q, n_seg): each training mask's segment sums of every product
    ssum = np.add.reduceat(prod[None] * m[:, None, :], starts, axis=2)
    n_b = n_tau * n_fold
    fold_of = np.tile(np.arange(n_fold), n_tau)
    tau_of = np.repeat(np.arange(n_tau), n_fold)
    tot = ssum.sum(axis=2)  # (n_mask, Q): over all segments
    ar_b = np.arange(n_b)
    tot_cnt = tot[fold_of, q_1]
    tot_r = tot[fold_of, q_1 + 1]
    tot_e, tot_ee, tot_er = (tot[fold_of, q + tau_of] for q in (q_e, q_ee, q_er))
    n_m = m.sum(axis=1)[fold_of].astype(float)
    w = np.diff(np.append(starts, n)).astype(float)
    w /= w.sum()
    wout = np.outer(w, w)
    # the nuisance columns among [offset, constant grade, warm-up] (the order of _solve_many)
    active = [0] + ([1] if zero_mean else []) + ([2] if has_e else [])
    k = len(active)
    p = n_seg + k
    dtd = np.full(n_seg, 2.0)
    dtd[[0, -1]] = 1.0 if n_seg > 1 else 0.0
    smooth, max_grade = design.smooth, design.max_grade
    jseg = np.arange(n_seg)[None, None, :]
    q_x = np.array([q_cc, q_c, q_cr, q_ce])[None, :, None]
    q_step = np.array([1, 1, 1, n_tau])[None, :, None]
    act = np.array(active)

    def solve_rows(idx, x):
        """Grades and nuisance coefficients of rows ``idx``, segment sensitivities ``x`` (0 mean, 1 up, 2 down)."""
        qi = q_x + x[:, None, :] * q_step
        qi[:, 3] += tau_of[idx][:, None]
        picked = ssum[fold_of[idx][:, None, None], qi, jseg]  # (B', 4, n_seg): c c, c, c r, c e per segment
        cc, c1, cr, ce = picked[:, 0], picked[:, 1], picked[:, 2], picked[:, 3]
        nb = len(idx)
        s_c, s_cc, s_ce, s_cr = c1.sum(axis=1), cc.sum(axis=1), ce.sum(axis=1), cr.sum(axis=1)
        cross = np.stack([c1, cc, ce], axis=1)[:, act]  # (B', k, n_seg): segments x nuisance
        nnb = np.empty((nb, 3, 3))
        nnb[:, 0, 0], nnb[:, 0, 1], nnb[:, 0, 2] = tot_cnt[idx], s_c, tot_e[idx]
        nnb[:, 1, 1], nnb[:, 1, 2], nnb[:, 2, 2] = s_cc, s_ce, tot_ee[idx]
        nnb[:, 1, 0], nnb[:, 2, 0], nnb[:, 2, 1] = s_c, tot_e[idx], s_ce
        nr = np.stack([tot_r[idx], s_cr, tot_er[idx]], axis=1)
        am = np.empty((nb, p, p))
        b = np.empty((nb, p))
        am[:, :n_seg, n_seg:] = cross.transpose(0, 2, 1)
        am[:, n_seg:, :n_seg] = cross
        am[:, n_seg:, n_seg:] = nnb[:, act][:, :, act]
        b[:, :n_seg] = cr
        b[:, n_seg:] = nr[:, act]
        nmi = n_m[idx]
        scale = np.where(nmi > 0, s_cc / np.maximum(nmi, 1), 1.0)
        lam = smooth * scale * np.maximum(nmi / n_seg, 1.0) * 0.05
        if zero_mean:
            am[:, :n_seg, :n_seg] = (1e3 * scale * nmi)[:, None, None] * wout
        else:
            am[:, :n_seg, :n_seg] = 0.0
        sol = _penalised_solve(am, b, cc, lam, dtd, scale, n_seg)
        beta = np.zeros((nb, 3))
        beta[:, act] = sol[:, n_seg:]
        return np.clip(sol[:, :n_seg], -max_grade, max_grade), beta

    g, _ = solve_rows(ar_b, np.zeros((n_b, n_seg), int))
    up = g >= 0
    x = np.where(up, 1, 2)
    g, beta = solve_rows(ar_b, x)
    redo = np.flatnonzero(np.any((g >= 0) != up, axis=1))
    if len(redo):
        x[redo] = np.where(g[redo] >= 0, 1, 2)
        g[redo], beta[redo] = solve_rows(redo, x[redo])
    sens = np.where(x[:, seg] == 1, s_up, s_dn)  # (B, n)
    nuis = beta[:, :1] + (beta[:, 1:2] * (a * sens) if zero_mean else 0.0)
    if has_e:
        nuis = nuis + beta[:, 2:3] * e[tau_of]
    return g, sens, nuis


def _fit_one(design: "ProfileDesign", r_kw: np.ndarray, mask: np.ndarray, zero_mean: bool) -> tuple:
    """:func:`fit_profile` of one mask with ``design`` (at most one extra column), from segment sums.

    The one-problem case of :func:`_fit_folds` with plain 2-D arrays: the per-segment sums of
    the products of the grade column under each of the three sensitivities (the mean, the up-
    and the downhill one), the extra column and the residual are taken once (one
    :func:`numpy.add.reduceat`, the additions of :func:`_solve_many`), and each of the up to
    three solves picks its segments' sums.  Needs consecutive segments (``design._starts``).
    """
    starts, n_seg, seg = design._starts, design.n_seg, design.seg
    a = np.asarray(design.a_unit_kw, float)
    s_up, s_dn = np.asarray(design.s_up, float), np.asarray(design.s_dn, float)
    r = np.asarray(r_kw, float)
    m = np.asarray(mask, bool)
    n = len(r)
    extra = design.extra_kw
    has_e = extra is not None and np.size(extra) > 0
    e = np.asarray(extra, float)[:, 0] if has_e else np.zeros(n)
    c3 = a * np.stack([0.5 * (s_up + s_dn), s_up, s_dn])  # the grade column under each sensitivity
    # rows: c c (3), c (3), c r (3), c e (3), e, e e, e r, 1, r
    prod = np.empty((17, n))
    prod[0:3] = c3 * c3
    prod[3:6] = c3
    prod[6:9] = c3 * r
    prod[9:12] = c3 * e
    prod[12] = e
    prod[13] = e * e
    prod[14] = e * r
    prod[15] = 1.0
    prod[16] = r
    ssum = np.add.reduceat(prod * m, starts, axis=1)  # (17, n_seg)
    tot = ssum.sum(axis=1)
    n_m = float(m.sum())
    active = [0] + ([1] if zero_mean else []) + ([2] if has_e else [])
    act = np.array(active)
    p = n_seg + len(active)
    dtd = np.full(n_seg, 2.0)
    dtd[[0, -1]] = 1.0 if n_seg > 1 else 0.0
    if zero_mean:
        w = np.diff(np.append(starts, n)).astype(float)
        w /= w.sum()
        wout = np.outer(w, w)
    jseg = np.arange(n_seg)
    diag = np.arange(n_seg)

    def solve(x):
        cc, c1, cr, ce = ssum[x, jseg], ssum[3 + x, jseg], ssum[6 + x, jseg], ssum[9 + x, jseg]
        s_c, s_cc, s_ce = c1.sum(), cc.sum(), ce.sum()
        nnb = np.array([[tot[15], s_c, tot[12]], [s_c, s_cc, s_ce], [tot[12], s_ce, tot[13]]])
        nr = np.array([tot[16], cr.sum(), tot[14]])
        cross = np.stack([c1, cc, ce])[act]  # (k, n_seg)
        scale = s_cc / max(n_m, 1) if n_m > 0 else 1.0
        lam = design.smooth * scale * max(n_m / n_seg, 1.0) * 0.05
        am = np.empty((p, p))
        if zero_mean:
            am[:n_seg, :n_seg] = (1e3 * scale * n_m) * wout
        else:
            am[:n_seg, :n_seg] = 0.0
        am[:n_seg, n_seg:] = cross.T
        am[n_seg:, :n_seg] = cross
        am[n_seg:, n_seg:] = nnb[act][:, act]
        am[diag, diag] += cc + (lam * dtd + 1e-6 * scale)
        if n_seg > 1:
            am[diag[:-1], diag[1:]] -= lam
            am[diag[1:], diag[:-1]] -= lam
        dn = np.arange(n_seg, p)
        am[dn, dn] += 1e-9 * np.maximum(am[dn, dn], 1.0)
        b = np.concatenate([cr, nr[act]])
        sol = np.linalg.solve(am, b)
        beta = np.zeros(3)
        beta[act] = sol[n_seg:]
        return np.clip(sol[:n_seg], -design.max_grade, design.max_grade), beta

    g, _ = solve(np.zeros(n_seg, int))
    up = g >= 0
    x = np.where(up, 1, 2)
    g, beta = solve(x)
    if np.any((g >= 0) != up):
        x = np.where(g >= 0, 1, 2)
        g, beta = solve(x)
    sens = np.where(x[seg] == 1, s_up, s_dn)
    nuis = beta[0] + (beta[1] * (a * sens) if zero_mean else 0.0)
    if has_e:
        nuis = nuis + beta[2] * e
    return g, sens, nuis

@dataclass
class ProfileDesign:
    """The linear grade model of one recording (see the module notes).

    Parameters
    ----------
    a_unit_kw : ndarray
        Ascent power of a unit grade [kW].
    s_up, s_dn : ndarray
        Channel sensitivity to ascent power uphill / downhill [-].
    seg : ndarray of int
        Segment of each second [-].
    n_seg : int
        Number of segments [-].
    smooth : float
        Smoothness weight [-].
    max_grade : float
        Grade bound [-].
    extra_kw : ndarray, optional
        Nuisance columns besides the offset and the constant grade (:func:`solve_profile`).
    """

    a_unit_kw: np.ndarray
    s_up: np.ndarray
    s_dn: np.ndarray
    seg: np.ndarray
    n_seg: int
    smooth: float
    max_grade: float
    extra_kw: np.ndarray | None = field(default=None)
    #: :func:`segment_starts` of ``seg`` (found once per design)
    _starts: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self._starts = segment_starts(self.seg, self.n_seg)

    def fit(self, r_kw: np.ndarray, mask: np.ndarray, zero_mean: bool = True) -> tuple:
        """:func:`fit_profile` with this design.

        Parameters
        ----------
        r_kw : ndarray
            Residual measured - simulated [kW].
        mask : ndarray of bool
            Seconds fitted.
        zero_mean : bool, optional
            Hold the profile's time-weighted mean grade at zero (its shape only).

        Returns
        -------
        tuple
            ``(segment grades [-], sensitivity [-], nuisance [kW])``.
        """
        extra = self.extra_kw
        if self._starts is not None and (extra is None or np.ndim(extra) == 2 and np.shape(extra)[1] <= 1):
            return _fit_one(self, r_kw, mask, zero_mean)
        return fit_profile(r_kw, self.a_unit_kw, self.s_up, self.s_dn, self.seg, self.n_seg, mask,
                           self.smooth, self.max_grade, zero_mean, self.extra_kw, self._starts)

    def heldout(self, r_kw: np.ndarray, valid: np.ndarray, folds: np.ndarray, n_folds: int,
                lowpass: Callable[[np.ndarray], np.ndarray],
                fold_fits: list | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Held-out squared error of the smoothed residual left by the profile, fold by fold.

        The zero-mean profile is fitted on each fold's training seconds jointly with its
        nuisance terms; the held-out seconds are predicted by the profile alone (the nuisance
        terms are other effects' business: an offset is an auxiliary load, a constant grade
        rolling resistance), so the score credits the grade with its shape only.

        Parameters
        ----------
        r_kw : ndarray
            Residual [kW].
        valid : ndarray of bool
            Seconds fitted and scored.
        folds : ndarray of int
            Fold of each second [-].
        n_folds : int
            Number of folds [-].
        lowpass : callable
            The smoothing of the scored residual (``FitContext.lowpass``).
        fold_fits : list, optional
            This design's fits on each fold's training seconds, ``(g, sens, nuisance)`` as
            :meth:`fit` returns them (``choose_warmup(..., return_fold_fits=True)`` has them):
            not fitted again.

        Returns
        -------
        fold_sse : ndarray
            Held-out SSE per fold [kW^2 s].
        heldout_sq : ndarray
            Squared held-out smoothed error per second (0 where not valid) [kW^2].
        """
        fold_sse = np.zeros(n_folds)
        heldout_sq = np.zeros(len(r_kw))
        for k in range(n_folds):
            train = valid & (folds != k)
            test = valid & (folds == k)
            g, sens, _ = fold_fits[k] if fold_fits is not None else self.fit(r_kw, train)
            e = lowpass(r_kw - self.a_unit_kw * sens * g[self.seg])
            heldout_sq[test] = e[test] ** 2
            fold_sse[k] = np.sum(heldout_sq[test])
        return fold_sse, heldout_sq


def constant_grade_of(design: ProfileDesign, sens: np.ndarray, nuisance_kw: np.ndarray) -> float:
    """The constant grade [-] in a zero-mean profile fit's nuisance power.

    The nuisance power of :meth:`ProfileDesign.fit` (``zero_mean=True``) is ``b0 + c a(t) s(t) +
    b2 e(t)``: an offset, the constant grade ``c`` on the grade column and the warm-up column
    ``e`` (``design.extra_kw``); its coefficients are recovered by least squares on those columns
    (exact: the power is their sum).

    Parameters
    ----------
    design : ProfileDesign
        The design the fit was made with.
    sens : ndarray
        The fit's sensitivity at each second [-].
    nuisance_kw : ndarray
        The fit's nuisance power at each second [kW].

    Returns
    -------
    float
        The constant grade ``c`` [-].
    """
    col = np.asarray(design.a_unit_kw, float) * np.asarray(sens, float)
    cols = [np.ones(len(col)), col]
    if design.extra_kw is not None and np.size(design.extra_kw):
        cols.append(np.asarray(design.extra_kw, float)[:, 0])
    x = np.stack(cols, axis=1)
    coef = np.linalg.lstsq(x, np.asarray(nuisance_kw, float), rcond=None)[0]
    return float(coef[1])


def credit_net_climb(design: ProfileDesign, fold_fits: list, low: float, high: float) -> list:
    """Fold fits whose profile carries the part of its constant grade outside ``[low, high]``.

    A zero-mean profile's held-out score credits its shape only: its mean, a constant grade, is
    power ~ m g v like a rolling-resistance error.  A constant grade beyond what such an error can
    give (``low``, ``high``: the grades a rolling-resistance factor's search range adds,
    ``(factor - 1) Crr``) is no rolling resistance: that part is the road's net climb or descent,
    and it is added to each fold's profile, so that the held-out seconds are predicted with it.

    Parameters
    ----------
    design : ProfileDesign
        The design of the fits.
    fold_fits : list of tuple
        ``(g, sens, nuisance)`` of each fold (:func:`choose_warmup`).
    low, high : float
        The constant grades a rolling-resistance error can give [-] (``low <= 0 <= high``).

    Returns
    -------
    list of tuple
        The fold fits, each profile shifted by its constant grade's excess over ``[low, high]``.
    """
    out = []
    for g, sens, nuis in fold_fits:
        c = constant_grade_of(design, sens, nuis)
        excess = c - min(max(c, low), high)
        out.append((g + excess, sens, nuis) if excess else (g, sens, nuis))
    return out


def choose_warmup(design: ProfileDesign, r_kw: np.ndarray, time_s: np.ndarray, valid: np.ndarray,
                  folds: np.ndarray, n_folds: int, lowpass: Callable[[np.ndarray], np.ndarray],
                  taus_s=(), return_fold_fits: bool = False) -> tuple:
    """The design with the cabin warm-up decay whose time constant predicts held-out seconds best.

    For each candidate ``tau`` the zero-mean profile is fitted on each fold's training seconds
    jointly with its nuisance terms and one warm-up decay ``exp(-t / tau)``
    (:func:`warmup_column`), and the whole model (profile and nuisance terms) predicts the
    fold's held-out seconds; the ``tau`` of least held-out squared error of the smoothed
    residual is kept.  Held out, not in-sample: in-sample a decay and a profile can trade
    against each other, and the choice would follow that trade rather than the residual.

    Parameters
    ----------
    design : ProfileDesign
        The grade model (its ``extra_kw`` is replaced).
    r_kw : ndarray
        Residual [kW].
    time_s : ndarray
        Time [s].
    valid : ndarray of bool
        Seconds fitted and scored.
    folds : ndarray of int
        Cross-validation fold of each second [-].
    n_folds : int
        Number of folds [-].
    lowpass : callable
        Smoothing of the scored residual (``FitContext.lowpass``).
    taus_s : sequence of float, optional
        Candidate time constants [s] (the search's ``DiagnosisSettings.grade_warmup_taus_s``);
        empty: no warm-up term.
    return_fold_fits : bool, optional
        Also return the chosen design's fold fits (for :meth:`ProfileDesign.heldout`).

    Returns
    -------
    design : ProfileDesign
        A copy with the chosen warm-up column as ``extra_kw`` (``None`` without candidates).
    tau_s : float or None
        The chosen time constant [s].
    fold_fits : list or None
        With ``return_fold_fits``: the chosen design's ``(g, sens, nuisance)`` on each fold's
        training seconds (``None`` without candidates).
    """
    import dataclasses

    best = (np.inf, None, dataclasses.replace(design, extra_kw=None), None)
    taus = [float(tau) for tau in taus_s]
    if not taus:
        return (best[2], best[1], best[3]) if return_fold_fits else (best[2], best[1])
    # every (tau, fold) fit in one batch: rows tau-major, fold-minor
    train = np.array([valid & (folds != k) for k in range(n_folds)])
    cols = np.array([warmup_column(time_s, tau) for tau in taus])  # (n_tau, n, 1)
    if design._starts is not None:
        g, sens, nuis = _fit_folds(design, r_kw, train, cols)
    else:
        masks = np.tile(train, (len(taus), 1))
        extra = np.repeat(cols, n_folds, axis=0)
        g, sens, nuis = _fit_many(r_kw, design.a_unit_kw, design.s_up, design.s_dn, design.seg, design.n_seg, masks,
                                  design.smooth, design.max_grade, True, extra, design._starts)
    e = lowpass(r_kw - design.a_unit_kw * sens * g[:, design.seg] - nuis)
    tests = [np.flatnonzero(valid & (folds == k)) for k in range(n_folds)]  # each fold's held-out seconds
    for i, tau in enumerate(taus):
        sse = 0.0
        for k in range(n_folds):
            sse += float(np.sum(e[i * n_folds + k][tests[k]] ** 2))
        if sse < best[0]:
            fits = [(g[j], sens[j], nuis[j]) for j in range(i * n_folds, (i + 1) * n_folds)]
            best = (sse, tau, dataclasses.replace(design, extra_kw=cols[i]), fits)
    if return_fold_fits:
        return best[2], best[1], best[3]
    return best[2], best[1]
