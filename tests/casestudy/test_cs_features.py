"""Feature extraction on synthetic scans of known walls and corners."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boundtrack.casestudy.features import FeatureConfig, extract, fit_line
from boundtrack.casestudy.laser import LaserConfig, take_scan
from boundtrack.casestudy.world import builtin


def test_tls_fit_recovers_a_known_line_with_its_covariance():
    # Source: the line x cos(a) + y sin(a) = rho with rho = 2, a = 0.3, points with 1 cm noise.
    rng = np.random.default_rng(0)
    a, rho = 0.3, 2.0
    n, d = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    errs = []
    for _ in range(400):
        t = np.linspace(-1, 1, 40)
        pts = rho * n + t[:, None] * d + rng.normal(0, 0.01, (40, 1)) * n
        z, R = fit_line(pts, 0.01)
        errs.append(np.array([z[0] - rho, z[1] - a]))
    e = np.array(errs)
    # The empirical spread matches the predicted one within 15 % (400 trials: sd of a sd estimate ~3.5 %).
    assert np.std(e[:, 0]) == pytest.approx(math.sqrt(R[0, 0]), rel=0.15)
    assert np.std(e[:, 1]) == pytest.approx(math.sqrt(R[1, 1]), rel=0.15)
    assert abs(np.mean(e[:, 0])) < 3 * math.sqrt(R[0, 0] / 400) + 1e-4


@pytest.mark.parametrize("radial", [False, True])
def test_tls_covariance_off_centre_line_matches_the_spread_including_the_cross_term(radial):
    # The foot of the normal is far from the points (t from 1 to 3 m), so rho and alpha are strongly
    # correlated: the full 2x2 spread must match, its sign included. radial=True: laser-like noise along the
    # beam from the origin, whose component across the line shrinks with the incidence.
    rng = np.random.default_rng(1)
    a, rho = 0.3, 2.0
    n, d = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    t = np.linspace(1.0, 3.0, 40)
    clean = rho * n + t[:, None] * d
    u = clean / np.hypot(clean[:, 0], clean[:, 1])[:, None]
    errs, Rs = [], []
    for _ in range(1500):
        noise = rng.normal(0, 0.01, (40, 1))
        pts = clean + noise * (u if radial else n)
        z, R = fit_line(pts, 0.01, radial=radial)
        errs.append([z[0] - rho, z[1] - a])
        Rs.append(R)
    e = np.array(errs)
    R = np.mean(Rs, axis=0)
    assert R[0, 1] > 0  # rho grows when the normal turns toward the points (t_c > 0)
    np.testing.assert_allclose(np.cov(e.T), R, rtol=0.12)
    nis = np.einsum("ni,ni->n", e, np.linalg.solve(np.array(Rs), e[..., None])[..., 0])
    assert np.mean(nis) == pytest.approx(2.0, rel=0.1)  # chi-square, 2 dof


def test_next_surface_points_at_a_segment_end_are_trimmed():
    # A wall x = 3 (y in [-1, 1]) ending in a 10 cm end face, seen obliquely: the 5 cm split tolerance keeps
    # the face's first points in the wall's segment, which tilts the fit far outside its covariance;
    # trimming them brings the normalised error down by an order of magnitude.
    walls = np.array([[3.0, -1.0, 3.0, 1.0], [3.0, 1.0, 2.9, 1.0], [2.9, 1.0, 2.9, 3.0]])
    pose = (1.0, 3.0, -0.6)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rho = 3.0 - pose[0]  # the line x = 3 in the robot frame: normal (cos th, -sin th)
    alpha = math.atan2(-s, c)

    def mean_nis(cfg: FeatureConfig) -> float:
        rng = np.random.default_rng(5)
        out = []
        for _ in range(40):
            lines, _ = extract(take_scan(pose, walls, None, LaserConfig(), rng), cfg)
            ln = min(lines, key=lambda x: abs(x.z[0] - rho) + abs(math.remainder(x.z[1] - alpha, 2 * math.pi)))
            e = np.array([ln.z[0] - rho, math.remainder(ln.z[1] - alpha, 2 * math.pi)])
            out.append(float(e @ np.linalg.solve(ln.R, e)))
        return float(np.mean(out))

    trimmed = mean_nis(FeatureConfig(rho_floor=0.0, alpha_floor=0.0))
    untrimmed = mean_nis(FeatureConfig(rho_floor=0.0, alpha_floor=0.0, trim_max=0, residual_scaling=False))
    assert untrimmed > 50.0 and trimmed < untrimmed / 8


def test_room_corner_scan_gives_two_walls_and_a_concave_corner():
    # Robot at the origin facing (1, 1): a room corner at (3, 3) with walls x = 3 and y = 3.
    walls = np.array([[3.0, -2.0, 3.0, 3.0], [3.0, 3.0, -2.0, 3.0]])
    scan = take_scan((0.0, 0.0, math.pi / 4), walls, None, LaserConfig(), np.random.default_rng(1))
    lines, corners = extract(scan, FeatureConfig())
    assert len(lines) == 2
    got = sorted((float(ln.z[0]), float(math.remainder(ln.z[1] + math.pi / 4, 2 * math.pi))) for ln in lines)
    # Both walls are 3 m from the robot; their normals, turned back to the world frame, are 0 and pi/2.
    got.sort(key=lambda ra: ra[1])
    for (r, a), a_ref in zip(got, (0.0, math.pi / 2), strict=True):
        assert r == pytest.approx(3.0, abs=0.02)
        assert abs(math.remainder(a - a_ref, 2 * math.pi)) < 0.02
    assert len(corners) == 1
    c = corners[0]
    assert not c.convex
    assert c.z[0] == pytest.approx(3 * math.sqrt(2), abs=0.03) and abs(c.z[1]) < 0.01


def test_box_corner_is_convex():
    # A box whose corner (2, 0) points at the robot (at the origin, facing +x).
    walls = np.array([[2.0, 0.0, 3.0, 1.0], [2.0, 0.0, 3.0, -1.0]])
    scan = take_scan((0.0, 0.0, 0.0), walls, None, LaserConfig(), np.random.default_rng(2))
    _, corners = extract(scan, FeatureConfig())
    assert len(corners) == 1 and corners[0].convex
    assert corners[0].z[0] == pytest.approx(2.0, abs=0.03)


def test_shallow_angles_and_short_objects_are_not_corners_or_lines():
    # Two walls meeting at 160 deg are one bent wall, not a 60-120 deg corner; a 0.3 m stub is no line.
    walls = np.array([[4.0, -3.0, 4.0, 0.0], [4.0, 0.0, 4.0 - 3.0 * math.sin(math.radians(20)),
                                                 3.0 * math.cos(math.radians(20))], [2.0, -0.15, 2.0, 0.15]])
    scan = take_scan((0.0, 0.0, 0.0), walls, None, LaserConfig(), np.random.default_rng(3))
    lines, corners = extract(scan, FeatureConfig())
    assert corners == []
    assert all(ln.length >= 0.5 for ln in lines)


def test_room_world_features_lie_on_true_walls():
    w = builtin("room")
    pose = (-9.0, 2.0, 0.0)
    scan = take_scan(pose, w.walls, None, LaserConfig(), np.random.default_rng(4))
    lines, corners = extract(scan)
    assert len(lines) >= 3
    for ln in lines:  # every extracted line's endpoints lie within 3 cm of a real wall
        ends = ln.ends + np.array(pose[:2])
        assert np.all(w.clearance(ends) < 0.03)
    for c in corners:
        assert w.clearance(c.point + np.array(pose[:2]))[0] < 0.05
