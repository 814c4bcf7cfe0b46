"""Every analytic Jacobian of the EKF-SLAM models against central finite differences (STYLE habit 7)."""

from __future__ import annotations

import numpy as np
import pytest

from boundtrack.casestudy import slam
from boundtrack.core.angles import wrap

H = 1e-6


def _num_jac(f, x: np.ndarray, angle_rows: tuple[int, ...] = ()) -> np.ndarray:
    cols = []
    for i in range(x.size):
        d = np.zeros_like(x)
        d[i] = H
        diff = f(x + d) - f(x - d)
        for r in angle_rows:
            diff[r] = wrap(diff[r])
        cols.append(diff / (2 * H))
    return np.column_stack(cols)


POSES = [np.array([0.3, -1.2, 0.4]), np.array([-9.0, 2.0, 0.0]), np.array([2.0, 3.0, -2.9])]


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("u", [(0.18, 0.3), (0.0, -0.5), (0.2, 0.0)])
def test_motion_jacobians(pose, u):
    ds, dth = u
    _, F, G = slam.motion(pose, ds, dth)
    Fn = _num_jac(lambda p: slam.motion(p, ds, dth)[0], pose)
    Gn = _num_jac(lambda q: slam.motion(pose, q[0], q[1])[0], np.array(u, dtype=float))
    np.testing.assert_allclose(F, Fn, atol=1e-8)
    np.testing.assert_allclose(G, Gn, atol=1e-8)


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("line", [np.array([4.0, 0.3]), np.array([11.0, np.pi]), np.array([1.0, -1.4])])
def test_line_observation_jacobians(pose, line):
    _, Hr, Hf = slam.observe_line(pose, line)
    Hrn = _num_jac(lambda p: slam.observe_line(p, line)[0], pose, angle_rows=(1,))
    Hfn = _num_jac(lambda f: slam.observe_line(pose, f)[0], line, angle_rows=(1,))
    np.testing.assert_allclose(Hr, Hrn, atol=1e-7)
    np.testing.assert_allclose(Hf, Hfn, atol=1e-7)


def test_line_observation_flips_to_positive_range():
    # Robot beyond the line as seen from the origin: rho_r < 0 before the flip.
    z, _, _ = slam.observe_line(np.array([5.0, 0.0, 0.0]), np.array([2.0, 0.0]))
    assert z[0] == pytest.approx(3.0) and abs(wrap(z[1] - np.pi)) < 1e-12


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("corner", [np.array([3.0, 1.0]), np.array([-11.0, -3.0])])
def test_corner_observation_jacobians(pose, corner):
    _, Hr, Hf = slam.observe_corner(pose, corner)
    np.testing.assert_allclose(Hr, _num_jac(lambda p: slam.observe_corner(p, corner)[0], pose, (1,)), atol=1e-7)
    np.testing.assert_allclose(Hf, _num_jac(lambda f: slam.observe_corner(pose, f)[0], corner, (1,)), atol=1e-7)


@pytest.mark.parametrize("pose", POSES)
def test_inverse_models_invert_and_their_jacobians(pose):
    for inv, obs, z in ((slam.inverse_line, slam.observe_line, np.array([2.5, 0.7])),
                        (slam.inverse_corner, slam.observe_corner, np.array([3.0, -0.6]))):
        f, Gr, Gz = inv(pose, z)
        back, _, _ = obs(pose, f)
        np.testing.assert_allclose([back[0], wrap(back[1] - z[1])], [z[0], 0.0], atol=1e-12)
        rows = (1,) if inv is slam.inverse_line else ()
        np.testing.assert_allclose(Gr, _num_jac(lambda p, inv=inv, z=z: inv(p, z)[0], pose, rows), atol=1e-7)
        np.testing.assert_allclose(Gz, _num_jac(lambda q, inv=inv: inv(pose, q)[0], z, rows), atol=1e-7)


def test_update_joseph_form_keeps_covariance_symmetric_positive_and_shrinks_it():
    st = slam.initial_state((0.0, 0.0, 0.0), sd=(0.1, 0.1, 0.05))
    st = slam.augment(st, np.array([3.0, 0.2]), np.diag([1e-4, 1e-4]), slam.LINE)
    st = slam.augment(st, np.array([4.0, 0.5]), np.diag([1e-3, 1e-4]), slam.CONCAVE)
    st = slam.predict(st, 0.2, 0.1, slam.SlamConfig())
    before = np.trace(st.P)
    z, _, _ = slam.observe_corner(st.mu[:3], st.feature(1))
    new = slam.update(st, 1, z + np.array([0.01, -0.01]), np.diag([1e-3, 1e-4]))
    np.testing.assert_allclose(new.P, new.P.T, atol=0)
    assert np.all(np.linalg.eigvalsh(new.P) > 0)
    assert np.trace(new.P) < before
    assert st.mu is not new.mu and st.P is not new.P  # pure: the input state is untouched
