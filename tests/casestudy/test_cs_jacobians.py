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
@pytest.mark.parametrize("u", [(0.18, 0.3), (0.0, -0.5), (0.2, 0.0), (0.18, 1.5e-4), (-0.1, 0.5)])
def test_motion_jacobians(pose, u):
    ds, dth = u
    _, F, G = slam.motion(pose, ds, dth)
    Fn = _num_jac(lambda p: slam.motion(p, ds, dth)[0], pose)
    Gn = _num_jac(lambda q: slam.motion(pose, q[0], q[1])[0], np.array(u, dtype=float))
    np.testing.assert_allclose(F, Fn, atol=1e-8)
    np.testing.assert_allclose(G, Gn, atol=1e-8)


@pytest.mark.parametrize("u", [(0.18, 0.5), (0.1, -0.3), (0.2, 1e-12), (0.0, 0.4)])
def test_motion_is_the_exact_arc_of_the_plant(u):
    # The filter's motion model and the simulated robot (ArcPlant, exact under zero-order hold) agree.
    from boundtrack.sim.plants import ArcPlant

    pose = np.array([1.0, -2.0, 0.7])
    new, _, _ = slam.motion(pose, u[0], u[1])
    ref = ArcPlant(0.2).step(tuple(pose), u[0] / 0.2, u[1] / 0.2)
    np.testing.assert_allclose(new, ref, atol=1e-12)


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


def _two_wall_state(sd_pose: float = 0.002) -> slam.SlamState:
    st = slam.initial_state((0.0, 0.0, 0.0), sd=(sd_pose, sd_pose, 0.002))
    for z in (np.array([3.0, 0.0]), np.array([2.0, np.pi / 2]), np.array([2.5, -np.pi / 2])):
        st = slam.augment(st, z, np.diag([1e-6, 1e-6]), slam.LINE)
    return st


def _obs(st: slam.SlamState, pose: np.ndarray) -> list:
    from boundtrack.casestudy.features import LineObs

    out = []
    for j in range(st.n_features):
        z, _, _ = slam.observe_line(pose, st.feature(j))
        out.append(LineObs(z=z, R=np.diag([1e-6, 1e-6]), ends=np.zeros((2, 2)), n=100))
    return out


def test_common_pose_error_outside_every_gate_is_recovered_jointly():
    # After a move the heading is off by ~2.8 sigma of the odometry Q: each pairing alone fails the 5.99
    # gate, jointly they are one heading error. Joint compatibility updates with all three.
    st = _two_wall_state(1e-4)
    cfg = slam.SlamConfig()
    pred = slam.predict(st, 0.1, 0.0, cfg)
    truth, _, _ = slam.motion(st.mu[:3], 0.1, 0.0085)
    lines = _obs(st, truth)
    assert all(slam.nearest(pred, ln.z, ln.R, slam.LINE)[1] > 5.99 for ln in lines)
    new, info = slam.associate(pred, lines, [], cfg)
    assert info.mode == "joint" and info.updates == 3 and info.added == 0
    assert abs(new.mu[2] - truth[2]) < 1e-3
    off, info2 = slam.associate(pred, lines, [], slam.SlamConfig(joint=False))
    assert info2.updates == 0 and off.n_features == st.n_features  # no duplicates from a doubtful scan


@pytest.mark.parametrize("dth", [0.4, 0.0])
def test_wheel_slip_is_recovered_under_the_slip_hypothesis(dth):
    # The encoders report (0.2 m, dth), the robot moved 60 % of it (a 40 % slip): far outside the odometry
    # Q, inside the slip hypothesis; the filter ends near the true pose and adds no duplicate walls.
    # Turning (dth = 0.4), every pairing fails; straight, the walls along the motion still fit.
    st = _two_wall_state(1e-4)
    cfg = slam.SlamConfig()
    pred = slam.predict(st, 0.2, dth, cfg)
    truth, _, _ = slam.motion(st.mu[:3], 0.12, 0.6 * dth)
    new, info = slam.associate(pred, _obs(st, truth), [], cfg)
    assert info.mode == "slip" and info.updates >= 2 and info.added == 0
    # Turning, the arc's curvature leaves a few cm along the track to the next scans (linearisation).
    assert np.hypot(*(new.mu[:2] - truth[:2])) < 0.5 * np.hypot(*(pred.mu[:2] - truth[:2]))
    assert abs(new.mu[2] - truth[2]) < 0.01
    assert np.all(np.linalg.eigvalsh(new.P) > 0)
