"""The CRLB refuses to invert an unobservable window and inverts an observable one."""

import numpy as np
import pytest

from foa_model import measurement_model as mm

F0, C0 = 10000.0, 1500.0


def _circle_window(n, t0=3.0, radius=80.0):
    dt = -t0 * np.arange(n)[::-1]
    ang = 0.05 * np.arange(n)
    p_s = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(n)], axis=-1)
    v_s = np.stack([-np.sin(ang), np.cos(ang), np.zeros(n)], axis=-1) * radius * 0.05 / t0
    x_u = np.array([10.0, -20.0, -100.0, 2.0, 0.5, 0.0])
    return x_u, dt, p_s, v_s


def test_observable_window_gives_finite_bound():
    x_u, dt, p_s, v_s = _circle_window(8)
    info = mm.fisher_information(x_u, dt, p_s, v_s, F0, C0, np.full(8, 1e-6), [0.0], 0.01)
    result = mm.crlb(info)
    assert result.observable and result.rank == 6 and result.reason == ""
    assert np.all(np.isfinite(result.bound)) and np.all(result.bound > 0)
    # The FIM mixes units (Hz/m and Hz/(m/s)); the plain inverse loses ~6 digits to its
    # condition number, the equilibrated one does not, so compare loosely here.
    np.testing.assert_allclose(result.bound, np.diag(np.linalg.inv(info)), rtol=1e-4)
    assert result.condition < 1e12


@pytest.mark.parametrize("n", [1, 3, 5])
def test_fewer_than_six_measurements_is_rank_deficient(n):
    x_u, dt, p_s, v_s = _circle_window(n)
    info = mm.fisher_information(x_u, dt, p_s, v_s, F0, C0, np.full(n, 1e-6))
    assert np.linalg.matrix_rank(info) < 6
    result = mm.crlb(info)
    assert not result.observable
    assert result.rank < 6
    assert "not observable" in result.reason
    assert np.all(np.isinf(result.bound))


def test_four_foa_plus_depth_is_rank_deficient():
    x_u, dt, p_s, v_s = _circle_window(4)
    info = mm.fisher_information(x_u, dt, p_s, v_s, F0, C0, np.full(4, 1e-6), [0.0], 0.01)
    assert not mm.crlb(info).observable


def test_degenerate_geometry_is_unobservable():
    # Both vehicles at rest: the FOA never departs from f0 and carries no position information.
    n = 8
    dt = -3.0 * np.arange(n)[::-1]
    p_s = np.tile([50.0, 0.0, 0.0], (n, 1))
    v_s = np.zeros((n, 3))
    x_u = np.array([0.0, 0.0, -100.0, 0.0, 0.0, 0.0])
    info = mm.fisher_information(x_u, dt, p_s, v_s, F0, C0, np.full(n, 1e-6), [0.0], 0.01)
    result = mm.crlb(info)
    assert not result.observable and result.rank < 6
    assert np.all(np.isinf(result.bound))


def test_ill_conditioned_window_is_reported():
    x_u, dt, p_s, v_s = _circle_window(8)
    info = mm.fisher_information(x_u, dt, p_s, v_s, F0, C0, np.full(8, 1e-6), [0.0], 0.01)
    result = mm.crlb(info, max_condition=1.0)
    assert not result.observable and "ill-conditioned" in result.reason


def test_crlb_batch_marks_each_window():
    good = _circle_window(8)
    x_u, dt, p_s, v_s = good
    info_good = mm.fisher_information(x_u, dt, p_s, v_s, F0, C0, np.full(8, 1e-6), [0.0], 0.01)
    info = np.stack([info_good, np.zeros((6, 6))])
    result = mm.crlb(info)
    assert result.observable.tolist() == [True, False]
    assert np.all(np.isfinite(result.bound[0])) and np.all(np.isinf(result.bound[1]))


def test_nan_fim_raises():
    with pytest.raises(mm.MeasurementModelError):
        mm.crlb(np.full((6, 6), np.nan))


def _kernel_crlb(info):
    """The planner's compiled CRLB (foa_planner.window_kernel.window_bound) over a batch."""
    from foa_planner.window_kernel import window_bound

    bound = np.full(info.shape[:-1], np.inf)
    observable = np.zeros(info.shape[0], dtype=bool)
    out = np.empty(6)
    for i, matrix in enumerate(info):
        observable[i] = window_bound(np.ascontiguousarray(matrix), mm.DEFAULT_MAX_CONDITION, out)
        if observable[i]:
            bound[i] = out
    return bound, observable


def _rotated(eigenvalues, rng):
    q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    return q @ np.diag(eigenvalues) @ q.T


def test_planner_kernel_crlb_equals_eigen_crlb_and_refuses_what_it_refuses():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(50, 6, 6))
    info = a @ np.swapaxes(a, -1, -2) + 0.05 * np.eye(6)
    info[:, :3] *= 1e3        # mixed units: position rows far larger than velocity rows
    info[:, :, :3] *= 1e3
    info[7] = np.outer(np.arange(1.0, 7.0), np.arange(1.0, 7.0))    # rank 1
    info[8] = 0.0                                                     # no information
    info[9] = _rotated([1.0, 1.0, 1.0, 1.0, 1.0, 1e-15], rng)         # condition ~1e15
    eigen = mm.crlb(info)
    bound, observable = _kernel_crlb(info)
    np.testing.assert_array_equal(observable, eigen.observable)
    assert not observable[7:10].any()
    assert np.all(np.isinf(bound[~observable])) and not np.isnan(bound).any()
    np.testing.assert_allclose(bound[observable], eigen.bound[observable], rtol=1e-9)


def test_planner_kernel_crlb_is_stricter_than_eigen_crlb_by_at_most_36x():
    # tr(A) tr(A^-1) bounds the condition number from above, within a factor 36 for 6x6.
    rng = np.random.default_rng(6)
    info = np.stack([_rotated(np.logspace(0, -e, 6), rng) for e in np.linspace(8, 14, 200)])
    eigen = mm.crlb(info)
    _, observable = _kernel_crlb(info)
    assert np.all(eigen.observable[observable])                       # never laxer
    assert np.all(observable[eigen.condition <= mm.DEFAULT_MAX_CONDITION / 36])
    assert observable.any() and not observable.all()
