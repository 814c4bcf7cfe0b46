"""Corner preview: the reference smoothed where it turns faster than the robot can, and nowhere else.

The paper's law sees only pd(n+1) and pd(n+2), so at a corner that needs |W| > w_max it starts turning late
and loops outside the corner. Every reference the controller tracks is known in advance, so the controller may
look further ahead: :func:`corner_preview` replaces the reference, around each stretch whose turn rate exceeds
``margin * w_max``, by its Gaussian average over time with a window just wide enough for the robot to make
that turn at ``margin * w_max`` (the path then cuts the corner, symmetrically, instead of overshooting it).
Where the reference is within the turn-rate bound it is left exactly as it is.

``margin`` may exceed 1 (up to :data:`MARGIN_MAX`): the previewed corner then still asks more than ``w_max``
and the bounded controller cuts the rest. The cut, which is the error at the corner's apex, shrinks with a
narrower window, and the controller's own overshoot grows. On the square of Sec. 4.1 (tuned options, arc plant),
the largest error after the first lap was 0.25 m at margin 1, 0.20 m at 1.2, 0.16 m at 1.5 and 0.22 m at 2
(2026-12-15).

For sample n, with the cumulative heading change ``C(n) = sum_k |theta(k+1) - theta(k)|``, the half-window is
the smallest ``h`` (samples) with ``C(n + h) - C(n - h) <= margin * w_max * 2 h T0`` (the turn around n takes
at least that long); the Gaussian's standard deviation is ``h / 2`` samples, and the map of standard deviations
is itself smoothed so the blend from the original to the averaged reference is gradual.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from boundtrack.core.params import FEASIBILITY_RTOL, check_positive
from boundtrack.core.reference import Reference, from_poses, heading_of_motion

#: The largest ``margin``: beyond about 2 the previewed corner is barely wider than the reference's.
MARGIN_MAX = 2.0
#: Standard deviations are rounded to this many samples (one smoothing pass per distinct value).
_SIGMA_STEP = 0.5


def turn_windows(theta: np.ndarray, w_max: float, sample_time: float, *, margin: float = 0.9,
                 trigger: float = 1.0, max_half_window: int = 100) -> np.ndarray:
    """Half-window ``h[n]`` (samples, int (N,)) each sample's turn needs at ``margin * w_max``.

    Only samples whose own turn rate exceeds ``trigger * w_max`` get a window (0 elsewhere), so a reference
    that is feasible stays untouched whatever ``margin``. ``theta (N,)`` is the reference heading in rad.
    Capped at ``max_half_window``.
    """
    th = np.unwrap(np.asarray(theta, dtype=float))
    n = th.size
    step = np.abs(np.diff(th))
    cum = np.concatenate(([0.0], np.cumsum(step)))  # C(k), heading change from sample 0 to k
    rate = margin * w_max * sample_time  # rad per sample the previewed reference may turn
    fire = trigger * w_max * sample_time * (1.0 + FEASIBILITY_RTOL)
    h = np.zeros(n, dtype=int)
    need = np.zeros(n, dtype=bool)
    need[:-1] |= step > fire
    need[1:] |= step > fire
    todo = np.flatnonzero(need)
    for k in range(1, max_half_window + 1):
        if todo.size == 0:
            break
        lo = np.maximum(todo - k, 0)
        hi = np.minimum(todo + k, n - 1)
        ok = (cum[hi] - cum[lo]) <= rate * 2 * k * (1.0 + FEASIBILITY_RTOL)
        h[todo[ok]] = k
        todo = todo[~ok]
    h[todo] = max_half_window
    return h


def corner_preview(reference: Reference, w_max: float, *, margin: float = 0.9, trigger: float = 1.0,
                   max_window_s: float = 10.0) -> Reference:
    """``reference`` averaged over time around its corners, the rest untouched (see the module doc).

    ``w_max`` (rad/s): the robot's turn-rate bound; ``margin`` in (0, :data:`MARGIN_MAX`]: the multiple of it
    the previewed corners may ask for; ``trigger`` in (0, 1]: the fraction of it above which a stretch counts
    as a corner;
    ``max_window_s`` (s): the longest half-window. The result has the same samples and
    times (``t`` kept, absolute); its heading is the direction of motion of the averaged path.
    """
    check_positive("w_max", w_max)
    for name, val, top in (("margin", margin, MARGIN_MAX), ("trigger", trigger, 1.0)):
        if not 0.0 < val <= top:
            raise ValueError(f"{name}: must lie in (0, {top:g}], got {val}")
    t0 = reference.sample_time
    hmax = max(1, int(round(max_window_s / t0)))
    h = turn_windows(reference.theta, w_max, t0, margin=margin, trigger=trigger, max_half_window=hmax)
    if not h.any():
        return reference
    # A heading step smoothed by a Gaussian of sd sigma turns at most at step / (sigma sqrt(2 pi) T0): sigma =
    # 2 h / sqrt(2 pi) makes that the rate of the uniform window 2 h, i.e. margin * w_max.
    sigma = (2.0 / np.sqrt(2.0 * np.pi)) * h.astype(float)
    # One standard deviation over each corner's whole stretch (out to 4 of them, where the average of a
    # straight side equals the side to a relative e^-8): no seam inside a corner.
    reach = int(np.ceil(4.0 * sigma.max()))
    sigma = maximum_filter1d(sigma, size=2 * reach + 1, mode="nearest")
    sigma = np.round(sigma / _SIGMA_STEP) * _SIGMA_STEP
    xy = reference.xy.copy()
    for s in np.unique(sigma):
        if s <= 0.0:
            continue
        sel = sigma == s
        xy[sel] = gaussian_filter1d(reference.xy, s, axis=0, mode="nearest")[sel]
    th = heading_of_motion(xy)
    # Keep the original heading where the path did not move (a stop), and its winding.
    th = th + 2 * np.pi * np.round((np.unwrap(reference.theta) - th) / (2 * np.pi))
    return from_poses(xy, th, t0, t0=float(reference.t[0]))
