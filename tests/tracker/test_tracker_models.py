"""Motion and measurement models: Jacobians, ego compensation, converted initialisation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2
from tracker_sim import ego_pose, world_to_ego

from tracker.models import (
    cwna_process_noise,
    ego_noise_jacobian,
    ego_transform,
    initiate_from_polar,
    measure,
    transition,
    wrap_angle,
)

STATES = np.array([
    [50.0, 3.0, 24.0, 0.5],
    [10.0, -8.0, 0.0, 0.0],
    [-30.0, 20.0, -5.0, 3.0],
    [120.0, 0.2, 30.0, -1.0],
])


def _numeric_jacobian(fun, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    cols = []
    for k in range(x.shape[0]):
        dx = np.zeros_like(x)
        dx[k] = eps
        cols.append((fun(x + dx) - fun(x - dx)) / (2 * eps))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("with_angle", [True, False])
@pytest.mark.parametrize("ego_speed", [0.0, 25.0])
def test_measurement_jacobian_matches_finite_differences(with_angle: bool, ego_speed: float):
    z, h = measure(STATES, ego_speed, with_angle)
    m = 3 if with_angle else 2
    assert z.shape == (4, m) and h.shape == (4, m, 4)
    for i, s in enumerate(STATES):
        num = _numeric_jacobian(lambda v: measure(v[None], ego_speed, with_angle)[0][0], s)
        np.testing.assert_allclose(h[i], num, rtol=1e-6, atol=1e-8)


def test_measurement_function_values():
    # object 30 m ahead, 10 m to the left, closing at 5 m/s relative along x
    z, _ = measure(np.array([[30.0, 10.0, 15.0, 0.0]]), 20.0, True)
    r = np.hypot(30, 10)
    np.testing.assert_allclose(z[0], [r, np.arctan2(10, 30), 30 * (15 - 20) / r])


@pytest.mark.parametrize("speed,yaw_rate", [(0.0, 0.0), (25.0, 0.0), (20.0, 0.3), (5.0, -1.0),
                                            (30.0, 1e-5)])
def test_prediction_of_stationary_points_matches_closed_form_ego_arc(speed, yaw_rate):
    """A stationary world point seen from the ego at t and t + dt: the linear prediction must
    give its exact position in the new ego frame and keep its velocity zero."""
    dt, t0 = 0.05, 1.3
    world = np.array([[40.0, -3.0, 0.0, 0.0], [5.0, 12.0, 0.0, 0.0]])
    before = world_to_ego(world, t0, speed, yaw_rate)
    after = world_to_ego(world, t0 + dt, speed, yaw_rate)
    f, b = transition(dt, speed, yaw_rate)
    np.testing.assert_allclose(before @ f.T + b, after, atol=1e-9)


@pytest.mark.parametrize("speed,yaw_rate", [(25.0, 0.0), (20.0, 0.4), (10.0, -2.0)])
def test_prediction_of_moving_points_matches_world_motion(speed, yaw_rate):
    dt, t0 = 0.1, 0.7
    w0 = np.array([[40.0, -3.0, 22.0, 1.0], [-20.0, 4.0, 30.0, -2.0]])
    w1 = w0.copy()
    w1[:, :2] += dt * w0[:, 2:]
    f, b = transition(dt, speed, yaw_rate)
    np.testing.assert_allclose(world_to_ego(w0, t0, speed, yaw_rate) @ f.T + b,
                               world_to_ego(w1, t0 + dt, speed, yaw_rate), atol=1e-9)


def test_ego_transform_turns_left_for_positive_yaw_rate():
    rot, d = ego_transform(1.0, 10.0, 0.2)
    assert d[1] > 0  # displaced to the left
    ahead = rot @ np.array([10.0, 0.0])
    assert ahead[1] < 0  # a point that was ahead now appears to the right


@pytest.mark.parametrize("yaw_rate", [0.0, 1e-6, 0.3, -2.0])
def test_ego_noise_jacobian_matches_finite_differences(yaw_rate):
    dt, speed = 0.05, 22.0
    g = ego_noise_jacobian(STATES, dt, speed, yaw_rate)
    assert g.shape == (4, 4, 2)
    for i, s in enumerate(STATES):
        def pred(u, s=s):
            f, b = transition(dt, u[0], u[1])
            return f @ s + b
        num = _numeric_jacobian(pred, np.array([speed, yaw_rate]), eps=1e-5)
        np.testing.assert_allclose(g[i], num, rtol=1e-6, atol=1e-7)


def test_cwna_process_noise_is_the_exact_discretisation():
    dt, q = 0.05, 2.0
    qd = cwna_process_noise(dt, q)
    # integral of e^{A t} G q G^T e^{A^T t} dt for the 1-D double integrator, per axis
    ts = np.linspace(0, dt, 20001)
    integrand = np.stack([[ts**2, ts], [ts, np.ones_like(ts)]])  # (dt-t)-shifted symmetric
    one_axis = q * np.trapezoid(integrand, ts, axis=-1)
    np.testing.assert_allclose(qd[np.ix_([0, 2], [0, 2])], one_axis, rtol=1e-6)
    np.testing.assert_allclose(qd[np.ix_([1, 3], [1, 3])], one_axis, rtol=1e-6)
    assert qd[0, 1] == qd[0, 3] == 0.0


@pytest.mark.parametrize(
    "angle,expected",
    [(np.pi + 0.1, -np.pi + 0.1), (-np.pi - 0.1, np.pi - 0.1), (0.3, 0.3), (7 * np.pi, -np.pi)],
)
def test_wrap_angle(angle, expected):
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    "range_m,az_std_deg,range_std_m",
    [(150.0, 3.0, 0.05),  # r sigma_az^2 / sigma_r = 8: the first-order conversion fails here
     (40.0, 1.0, 0.2),
     (80.0, 5.0, 0.5)],
)
def test_converted_position_is_unbiased_and_consistent(range_m, az_std_deg, range_std_m):
    """Monte Carlo NEES of the converted position (2 dof): not over-confident (below the
    99 % chi-square bound) and at most 5 % conservative. The plain first-order conversion
    gives 2.7 in the first case."""
    rng = np.random.default_rng(7)
    n = 4000
    az_true = 0.3
    sig = np.array([range_std_m, np.deg2rad(az_std_deg), 0.1])
    z = np.array([range_m, az_true, -2.0]) + rng.normal(size=(n, 3)) * sig
    cov = np.broadcast_to(np.diag(sig**2), (n, 3, 3))
    x, p = initiate_from_polar(z, cov, 20.0, 10.0)
    err = x[:, :2] - range_m * np.array([np.cos(az_true), np.sin(az_true)])
    nees = np.einsum("ki,ki->k", err, np.linalg.solve(p[:, :2, :2], err[..., None])[..., 0])
    hi = chi2.ppf(0.995, 2 * n) / n
    assert 0.95 * 2.0 < nees.mean() < hi
    # and the mean error is within 4 standard errors of zero along the line of sight
    los = np.array([np.cos(az_true), np.sin(az_true)])
    radial = err @ los
    assert abs(radial.mean()) < 4 * radial.std() / np.sqrt(n)


def test_initiation_velocity_is_radial_relative_velocity_plus_ego():
    z = np.array([[50.0, np.deg2rad(10.0), -3.0]])
    cov = np.diag([0.04, 1e-4, 0.01])[None]
    x, p = initiate_from_polar(z, cov, 25.0, 10.0)
    los = np.array([np.cos(np.deg2rad(10)), np.sin(np.deg2rad(10))])
    np.testing.assert_allclose(x[0, 2:], np.array([25.0, 0.0]) + -3.0 * los)
    tan = np.array([-los[1], los[0]])
    assert tan @ p[0, 2:, 2:] @ tan == pytest.approx(100.0, rel=1e-3)
    assert los @ p[0, 2:, 2:] @ los < 0.02
    assert np.all(np.linalg.eigvalsh(p[0]) > 0)


def test_ego_pose_helper_is_consistent():
    # sanity of the test helper itself: heading and position after a full circle
    pos, psi = ego_pose(2 * np.pi / 0.5, 10.0, 0.5)
    np.testing.assert_allclose(pos, [0.0, 0.0], atol=1e-9)
    assert psi == pytest.approx(2 * np.pi)
