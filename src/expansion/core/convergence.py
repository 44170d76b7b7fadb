"""Convergence in the resolution: the one home of the package's extrapolations.

* :func:`observed_order`, :func:`richardson`, :func:`richardson_ladder`: values (or whole curves)
  on levels that double in resolution, extrapolated with the observed order (the continuum
  reference, ``expansion reference``);
* :func:`linear_fit`, :func:`fit_form`, :func:`asymptotic_tail`, :func:`limit`: a quantity against
  x = 1/L over a method's sizes, its limit at x = 0 by the form (linear, quadratic, or a power of
  the observed order) that best predicts the largest size from the smaller ones, fitted on the
  sizes in the asymptotic range only (Table I).

Tested on manufactured sequences with known limits and orders (``tests/unit/test_convergence.py``).
"""
from __future__ import annotations

import math

import numpy as np

ORDER_RANGE = (0.3, 6.0)   # an observed order outside it: not in the asymptotic range
FORMS = {"linear": 3, "quadratic": 4, "order": 3}   # form -> points it needs


# -- doubling levels ----------------------------------------------------------------------------

def observed_order(a, b, c) -> float:
    """p from three levels' values (or curves: their max norms), coarse to fine, refinement 2."""
    d1, d2 = np.max(np.abs(np.asarray(b) - np.asarray(a))), np.max(np.abs(np.asarray(c) - np.asarray(b)))
    if d2 == 0 or d1 == 0:
        return math.nan
    return float(math.log2(d1 / d2))


def richardson(coarse, fine, p):
    return np.asarray(fine) + (np.asarray(fine) - np.asarray(coarse)) / (2.0 ** p - 1.0)


def _in_range(p) -> bool:
    return math.isfinite(p) and ORDER_RANGE[0] <= p <= ORDER_RANGE[1]


def richardson_ladder(values: list, floor: float = 0.0, orders: tuple | None = None) -> dict:
    """Richardson on a sequence of doubling levels (coarse to fine, at least three): the estimate,
    its uncertainty (the spread of the alternative estimates) and the observed orders (of the three
    finest levels and of the triple before; ``orders`` gives them). Outside the asymptotic range:
    the finest value, +- its last change."""
    v = [np.asarray(x, float) for x in values]
    p, p_prev = orders if orders is not None else (
        observed_order(v[-3], v[-2], v[-1]), observed_order(v[-4], v[-3], v[-2]) if len(v) >= 4 else math.nan)
    if not _in_range(p):
        return dict(value=v[-1], err=np.maximum(np.abs(v[-1] - v[-2]), floor), order=p, order_prev=p_prev,
                    asymptotic=False)
    est = richardson(v[-2], v[-1], p)
    if _in_range(p_prev):
        alts = [richardson(v[-3], v[-2], p_prev),        # one level coarser, with its own order
                richardson(v[-2], v[-1], p_prev)]        # the finest pair with the coarser order
    else:
        # No coarser order to compare with (three levels, or a coarser triple outside the range). The
        # coarser pair with p itself is no second estimate: p is defined by those three values, so it
        # gives est exactly. The finest level stands in: the correction is its own uncertainty.
        alts = [v[-1]]
    err = np.maximum.reduce([np.abs(a - est) for a in alts] + [np.full_like(est, floor)])
    return dict(value=est, err=err, order=p, order_prev=p_prev, asymptotic=True)


# -- a quantity against 1/L ---------------------------------------------------------------------

def linear_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(intercept, its standard error from the residuals (NaN with two points), slope) of y = a + b x."""
    A = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    dof = len(x) - 2
    err = math.sqrt(np.sum((y - A @ coef) ** 2) / dof * np.linalg.inv(A.T @ A)[0, 0]) if dof > 0 else math.nan
    return float(coef[0]), err, float(coef[1])


def fit_form(form: str, x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(limit at x = 0, standard error or NaN) of ``form`` fitted to the points (x = 1/L, L doubling)."""
    if form == "linear":
        a, err, _ = linear_fit(x[-3:], y[-3:])
        return a, err
    if form == "quadratic":
        A = np.column_stack([np.ones_like(x), x, x * x])[-4:]
        coef, *_ = np.linalg.lstsq(A, y[-4:], rcond=None)
        dof = len(A) - 3
        err = math.sqrt(np.sum((y[-4:] - A @ coef) ** 2) / dof * np.linalg.inv(A.T @ A)[0, 0]) if dof > 0 else math.nan
        return float(coef[0]), err
    d1, d2 = y[-2] - y[-3], y[-1] - y[-2]           # "order": a + b L^-p through the three largest
    if d1 == 0 or d2 == 0 or d1 / d2 <= 1.0:
        return math.nan, math.nan
    p = math.log2(d1 / d2)
    return float(y[-1] + d2 / (2.0 ** p - 1.0)), math.nan


def asymptotic_tail(y) -> int:
    """How many of the largest sizes (y in increasing size, L doubling) are in the asymptotic range:
    the longest run ending at the largest size over which the successive changes keep one sign and
    shrink. A limit is fitted on those sizes only; fewer than three, and none is claimed."""
    d = np.diff(np.asarray(y, dtype=float))
    k = 1
    while k < len(d) and np.sign(d[-k - 1]) == np.sign(d[-k]) != 0 and abs(d[-k - 1]) > abs(d[-k]):
        k += 1
    return min(len(y), k + 1)


def limit(x, y, sizes) -> dict:
    """The limit at x = 1/L = 0 of y over ``sizes`` (increasing), fitted on the asymptotic range
    (:func:`asymptotic_tail`) by the form that best predicts the largest size from the smaller ones
    (each form's prediction residual kept). Fewer than three sizes in that range: no limit, and
    ``why`` says whether the sequence turns over (its last change has the other sign) or does not
    settle.

    Its uncertainty adds, in quadrature, the fit's standard error (the scatter of the points about
    the form) and the form's own error: the larger of the spread to the next-best form and the best
    form's out-of-sample prediction error, |prediction of the largest size from the smaller ones -
    its value|. That prediction steps from 1/L_(k-1) to 1/L_k = 1/L_(k-1) / 2, a step as long as the
    last one to 1/L = 0, so its miss measures the extrapolation's own error; a standard error alone
    leaves it out (SPAM_M's K_max/M limit was 7 of those sigmas from the continuum it converges to,
    with a prediction miss of 1.4e-3). The parts are kept (``err_fit``, ``err_form``)."""
    x, y_all = np.asarray(x, float), np.asarray(y, float)
    tail = asymptotic_tail(y_all)
    used = list(sizes)[len(y_all) - tail:]
    if tail < 3:
        d = np.diff(y_all)
        turn = len(d) >= 2 and np.sign(d[-1]) != np.sign(d[-2])
        why = (f"turns {'down' if d[-1] < 0 else 'up'} at {list(sizes)[-1]}^2" if turn
               else "changes do not shrink") + ": no limit claimed"
        return dict(value=None, err=None, form=None, forms={}, sizes=used, why=why)
    x, y = x[len(x) - tail:], y_all[len(y_all) - tail:]
    forms = {}
    for form, need in FORMS.items():
        if len(x) < need:
            continue
        value, err = fit_form(form, x, y)
        pred = fit_form(form, x[:-1], y[:-1])[0] if len(x) - 1 >= need else math.nan
        forms[form] = dict(value=value, err=err, residual=(pred - y[-1]) if math.isfinite(pred) else math.nan)
    ranked = sorted((f for f in forms if math.isfinite(forms[f]["value"]) and math.isfinite(forms[f]["residual"])),
                    key=lambda f: abs(forms[f]["residual"]))
    if not ranked:
        ranked = [f for f in forms if math.isfinite(forms[f]["value"])]
    if not ranked:
        return dict(value=None, err=None, form=None, forms=forms, sizes=used, why="no form fits: no limit claimed")
    best = ranked[0]
    spread = abs(forms[best]["value"] - forms[ranked[1]]["value"]) if len(ranked) > 1 else math.nan
    model = [v for v in (spread, abs(forms[best]["residual"])) if math.isfinite(v)]
    err_form = max(model) if model else math.nan
    err_fit = forms[best]["err"]
    parts = [v for v in (err_fit, err_form) if math.isfinite(v)]
    err = math.sqrt(sum(v * v for v in parts)) if parts else math.nan
    return dict(value=forms[best]["value"], err=float(err), err_fit=err_fit, err_form=err_form, form=best,
                forms=forms, sizes=used, why=None)
