"""Line (wall) and corner features extracted from one scan, in the robot frame (Section 4.5).

Pipeline: adaptive-breakpoint segmentation (Borges & Aldon) -> split-and-merge -> total-least-squares (TLS)
line fits with their covariance -> corners where consecutive lines of one segment meet at 60-120 deg.

Conventions: a line is in Hessian form ``x cos(alpha) + y sin(alpha) = rho`` with ``rho >= 0`` (m) and
``alpha`` in [-pi, pi) (rad), in the frame of the robot that took the scan; a corner is ``(range m,
bearing rad)`` in that frame, tagged ``convex`` (pointing at the robot, e.g. a cabinet's corner) or concave
(a room's inside corner).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from boundtrack.casestudy.laser import Scan
from boundtrack.core.angles import wrap


@dataclass(frozen=True, slots=True)
class FeatureConfig:
    """Extraction thresholds.

    breakpoint_lambda : rad, the worst incidence angle still joined (10 deg, Borges & Aldon).
    split_tol : m, the largest point-to-line distance inside one line.
    min_points, min_length : a line needs this many points and metres.
    corner_min, corner_max : rad, the angle between two lines making a corner (60-120 deg).
    corner_gap : m, both lines must end within this distance of their intersection.
    sigma : m, the range noise used in the covariances (the laser's).
    corner_inflation : factor on a corner's covariance, because its two lines are also observed **[choice]**.
    rho_floor, alpha_floor : m, rad; standard deviations added to every line's covariance **[choice]**
        (0.25 mm, 0.005 deg): the part of a line's error that repeats from scan to scan at one pose (which
        beams a segment keeps at its ends), which the filter must not average away over repeated scans.
        The per-scan covariance itself is first-order exact for the laser (radial noise, see
        :func:`fit_line`): on scans of the room from 350 poses, the normalised line errors have mean 2.0 and
        6 % above the 95 % point, as chi-square with 2 dof should.
    trim_sigmas, trim_max : end points farther than this many of their own noise standard deviations from
        the fitted line are dropped (at most ``trim_max`` per end) and the line refitted (the first points
        of the next surface, left in a segment by the 5 cm split tolerance).
    residual_scaling : scale a line's covariance by its normalised residual variance when above 1 (a fit
        whose points scatter more than the laser noise explains is less certain than its formula says).
    """

    breakpoint_lambda: float = math.radians(10.0)
    split_tol: float = 0.05
    min_points: int = 8
    min_length: float = 0.5
    corner_min: float = math.radians(60.0)
    corner_max: float = math.radians(120.0)
    corner_gap: float = 0.2
    sigma: float = 0.01
    corner_inflation: float = 4.0
    rho_floor: float = 0.00025
    alpha_floor: float = math.radians(0.005)
    trim_sigmas: float = 3.0
    trim_max: int = 3
    residual_scaling: bool = True


@dataclass(frozen=True, slots=True)
class LineObs:
    """A TLS line: ``z = (rho, alpha)``, covariance ``R (2, 2)``, ``ends (2, 2)`` endpoints (m), ``n`` points."""

    z: np.ndarray
    R: np.ndarray
    ends: np.ndarray
    n: int

    @property
    def length(self) -> float:
        """Distance between the two endpoints, m."""
        return float(np.hypot(*(self.ends[1] - self.ends[0])))


@dataclass(frozen=True, slots=True)
class CornerObs:
    """A corner: ``z = (range, bearing)``, ``R (2, 2)``, ``point (2,)`` m, ``convex`` tag."""

    z: np.ndarray
    R: np.ndarray
    point: np.ndarray
    convex: bool


def breakpoints(scan: Scan, cfg: FeatureConfig) -> list[np.ndarray]:
    """Split the valid returns into groups of consecutive beams: a list of index arrays into the scan.

    A new group starts where the gap between consecutive returns exceeds the adaptive threshold
    ``r sin(dphi) / sin(lambda - dphi) + 3 sigma`` (dphi the angle between them, several beams if dropouts
    lie between).
    """
    idx = np.flatnonzero(scan.valid)
    if idx.size == 0:
        return []
    r, a = scan.ranges[idx], scan.angles[idx]
    pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
    gap = np.hypot(*np.diff(pts, axis=0).T)
    dphi = np.diff(a)
    lam = cfg.breakpoint_lambda
    dphi_c = np.minimum(dphi, 0.5 * lam)
    thr = r[:-1] * np.sin(dphi_c) / np.sin(lam - dphi_c) + 3.0 * cfg.sigma
    cut = np.flatnonzero((gap > thr) | (dphi > 4.0 * (a[1] - a[0] if a.size > 1 else 1.0) + 1e-9))
    return [g for g in np.split(idx, cut + 1) if g.size]


def fit_line(pts: np.ndarray, sigma: float, *, radial: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """TLS fit of ``pts (K, 2)``: ``(z = (rho, alpha), R (2, 2))``, first-order covariance of the fit.

    Each point has an error ``e_i`` across the line of variance ``s_i^2``: ``s_i = sigma`` (isotropic point
    noise), or with ``radial=True`` the laser's case, range noise along the beam from the origin (the
    sensor), ``s_i = sigma |n . u_i|`` with ``u_i`` the beam direction. With ``t_i`` the coordinates along
    the line about the centroid, ``S_tt = sum t_i^2``, and ``t_c`` the centroid's own coordinate along it,
    the fit's offset at the centroid is ``dc = mean(e_i)`` and its rotation ``da = -sum(t_i e_i) / S_tt``;
    ``rho = m . n`` moves by ``dc + t_c da``, so

        var(a) = sum(t_i^2 s_i^2) / S_tt^2,  cov(c, a) = -sum(t_i s_i^2) / (K S_tt),  var(c) = sum(s_i^2) / K^2,
        var(rho) = var(c) + 2 t_c cov(c, a) + t_c^2 var(a),  cov(rho, a) = cov(c, a) + t_c var(a).

    (Isotropic: var(a) = s2/S_tt, var(rho) = s2/K + t_c^2 s2/S_tt, cov = +t_c s2/S_tt, Arras & Siegwart.)
    """
    m = pts.mean(axis=0)
    d = pts - m
    sxx, syy, sxy = float(d[:, 0] @ d[:, 0]), float(d[:, 1] @ d[:, 1]), float(d[:, 0] @ d[:, 1])
    alpha = 0.5 * math.atan2(-2.0 * sxy, syy - sxx)  # normal direction minimising the perpendicular residuals
    rho = m[0] * math.cos(alpha) + m[1] * math.sin(alpha)
    if rho < 0.0:
        rho, alpha = -rho, wrap(alpha + math.pi)
    nrm = np.array([math.cos(alpha), math.sin(alpha)])
    dirv = np.array([-math.sin(alpha), math.cos(alpha)])
    t = d @ dirv
    stt = max(float(t @ t), 1e-9)
    tc = float(m @ dirv)
    k = pts.shape[0]
    if radial:
        cos_inc = (pts @ nrm) / np.maximum(np.hypot(pts[:, 0], pts[:, 1]), 1e-12)
        s2 = (sigma * sigma) * cos_inc * cos_inc
    else:
        s2 = np.full(k, sigma * sigma)
    var_a = float(t * t @ s2) / (stt * stt)
    cov_ca = -float(t @ s2) / (k * stt)
    var_c = float(s2.sum()) / (k * k)
    cov_ra = cov_ca + tc * var_a
    var_r = var_c + 2.0 * tc * cov_ca + tc * tc * var_a
    R = np.array([[var_r, cov_ra], [cov_ra, var_a]])
    return np.array([rho, alpha]), R


def _split(pts: np.ndarray, tol: float, start: int, out: list[tuple[int, int]]) -> None:
    """Recursive split of ``pts`` (the range ``start..start+len``) at the point farthest from the chord."""
    if pts.shape[0] < 3:
        out.append((start, start + pts.shape[0]))
        return
    p0, p1 = pts[0], pts[-1]
    ch = p1 - p0
    L = math.hypot(ch[0], ch[1])
    if L < 1e-9:
        dist = np.hypot(*(pts - p0).T)
    else:
        dist = np.abs((pts[:, 0] - p0[0]) * ch[1] - (pts[:, 1] - p0[1]) * ch[0]) / L
    k = int(np.argmax(dist))
    if dist[k] > tol and 0 < k < pts.shape[0] - 1:
        _split(pts[: k + 1], tol, start, out)
        _split(pts[k:], tol, start + k, out)
    else:
        out.append((start, start + pts.shape[0]))


def _residual(pts: np.ndarray) -> float:
    z, _ = fit_line(pts, 1.0)
    return float(np.max(np.abs(pts @ np.array([math.cos(z[1]), math.sin(z[1])]) - z[0])))


def _trimmed_fit(seg: np.ndarray, cfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit ``seg`` and drop end points that lie off the fitted line by more than ``trim_sigmas`` of their own
    noise across it, refitting after each drop (at most ``trim_max`` per end). Split-and-merge with a 5 cm
    tolerance leaves the first points of the next surface (a 10 cm end face, the far side of a corner) in a
    segment; a handful of them tilt a short fit by several times its covariance."""
    lo, hi = 0, seg.shape[0]
    z, R = fit_line(seg, cfg.sigma, radial=True)
    for _ in range(2 * cfg.trim_max):
        if hi - lo <= 3:  # too few left: the caller rejects the line
            break
        nrm = np.array([math.cos(z[1]), math.sin(z[1])])
        ends = seg[[lo, hi - 1]]
        res = np.abs(ends @ nrm - z[0])
        sd = cfg.sigma * np.maximum(np.abs(ends @ nrm) / np.hypot(ends[:, 0], ends[:, 1]), 0.1)
        bad = res > cfg.trim_sigmas * sd
        if not bad.any() or (lo >= cfg.trim_max and not bad[1]) or (seg.shape[0] - hi >= cfg.trim_max and not bad[0]):
            break
        if bad[0] and (not bad[1] or res[0] / sd[0] >= res[1] / sd[1]) and lo < cfg.trim_max:
            lo += 1
        elif bad[1] and seg.shape[0] - hi < cfg.trim_max:
            hi -= 1
        else:
            break
        z, R = fit_line(seg[lo:hi], cfg.sigma, radial=True)
    seg = seg[lo:hi]
    if cfg.residual_scaling and seg.shape[0] > 2:
        nrm = np.array([math.cos(z[1]), math.sin(z[1])])
        sd = cfg.sigma * np.maximum(np.abs(seg @ nrm) / np.hypot(seg[:, 0], seg[:, 1]), 0.1)
        chi = float(np.sum(np.square((seg @ nrm - z[0]) / sd))) / (seg.shape[0] - 2)
        R = R * max(1.0, chi)
    return seg, z, R


def extract(scan: Scan, cfg: FeatureConfig = FeatureConfig()) -> tuple[list[LineObs], list[CornerObs]]:
    """Lines and corners of one scan (robot frame). See the module docstring for the pipeline."""
    lines: list[LineObs] = []
    corners: list[CornerObs] = []
    for g in breakpoints(scan, cfg):
        if g.size < cfg.min_points:
            continue
        r, a = scan.ranges[g], scan.angles[g]
        pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
        parts: list[tuple[int, int]] = []
        _split(pts, cfg.split_tol, 0, parts)
        # The split point belongs to both halves; give it to one so fits stay independent.
        parts = [(s if i == 0 else s + 1, e) for i, (s, e) in enumerate(parts)]
        merged: list[tuple[int, int]] = []
        for s, e in parts:  # merge neighbours that are one line after all
            if merged and e - merged[-1][0] >= 3 and _residual(pts[merged[-1][0]: e]) <= cfg.split_tol:
                merged[-1] = (merged[-1][0], e)
            else:
                merged.append((s, e))
        group_lines: list[LineObs | None] = []
        for s, e in merged:
            seg = pts[s:e]
            if seg.shape[0] < cfg.min_points or math.hypot(*(seg[-1] - seg[0])) < cfg.min_length:
                group_lines.append(None)
                continue
            seg, z, R = _trimmed_fit(seg, cfg)
            if seg.shape[0] < cfg.min_points or math.hypot(*(seg[-1] - seg[0])) < cfg.min_length:
                group_lines.append(None)
                continue
            R = R + np.diag([cfg.rho_floor ** 2, cfg.alpha_floor ** 2])
            nrm = np.array([math.cos(z[1]), math.sin(z[1])])
            ends = np.array([seg[0] - (seg[0] @ nrm - z[0]) * nrm, seg[-1] - (seg[-1] @ nrm - z[0]) * nrm])
            obs = LineObs(z=z, R=R, ends=ends, n=int(seg.shape[0]))
            lines.append(obs)
            group_lines.append(obs)
        for la, lb in itertools.pairwise(group_lines):
            if la is not None and lb is not None:
                c = corner_of(la, lb, cfg)
                if c is not None:
                    corners.append(c)
    return lines, corners


def corner_of(la: LineObs, lb: LineObs, cfg: FeatureConfig) -> CornerObs | None:
    """The corner where line ``la`` ends and ``lb`` begins, or None if they do not make one."""
    ang = abs(wrap(la.z[1] - lb.z[1]))
    ang = min(ang, math.pi - ang)  # acute angle between the two lines, 0..pi/2
    if ang < min(cfg.corner_min, math.pi - cfg.corner_max):
        return None
    (ra, aa), (rb, ab) = la.z, lb.z
    A = np.array([[math.cos(aa), math.sin(aa)], [math.cos(ab), math.sin(ab)]])
    Ai = np.linalg.inv(A)
    p = Ai @ np.array([ra, rb])
    if np.hypot(*(p - la.ends[1])) > cfg.corner_gap or np.hypot(*(p - lb.ends[0])) > cfg.corner_gap:
        return None
    # dp/d(rho_a, alpha_a, rho_b, alpha_b): p = A^-1 rho, dA/dalpha_a only touches row 0.
    Jp = np.empty((2, 4))
    Jp[:, 0] = Ai[:, 0]
    Jp[:, 1] = -Ai[:, 0] * (-math.sin(aa) * p[0] + math.cos(aa) * p[1])
    Jp[:, 2] = Ai[:, 1]
    Jp[:, 3] = -Ai[:, 1] * (-math.sin(ab) * p[0] + math.cos(ab) * p[1])
    S = np.zeros((4, 4))
    S[:2, :2], S[2:, 2:] = la.R, lb.R
    r = math.hypot(p[0], p[1])
    Jz = np.array([[p[0] / r, p[1] / r], [-p[1] / (r * r), p[0] / (r * r)]])
    J = Jz @ Jp
    R = cfg.corner_inflation * (J @ S @ J.T)
    # Convex if the corner lies on the robot's side of the chord between the two lines' far ends.
    fa, fb = la.ends[0], lb.ends[1]
    ch = fb - fa
    side_c = ch[0] * (p[1] - fa[1]) - ch[1] * (p[0] - fa[0])
    side_o = ch[0] * (0.0 - fa[1]) - ch[1] * (0.0 - fa[0])
    convex = bool(side_c * side_o > 0.0)
    return CornerObs(z=np.array([r, math.atan2(p[1], p[0])]), R=R, point=p, convex=convex)
