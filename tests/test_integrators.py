"""Integrators: closed-form SDOF and MDOF responses, order of accuracy, energy balance, trial/commit."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from numerical_substructure.integrators import (
    INTEGRATOR_KINDS,
    Integrator,
    IntegratorKind,
    make_integrator,
)
from numerical_substructure.structure import Frame
from numerical_substructure.substructure_config import SubstructureConfig
from riac_ros.studies.bench.substructure import measure_step_costs

M_SDOF, K_SDOF, ZETA_SDOF = 419.0, 419.0 * (2 * np.pi * 2.0) ** 2, 0.02  # a 2 Hz oscillator
OMEGA = np.sqrt(K_SDOF / M_SDOF)
KINDS = list(IntegratorKind)


def _sdof(zeta: float = ZETA_SDOF) -> Frame:
    c = 2 * zeta * np.sqrt(K_SDOF * M_SDOF)
    return Frame(np.array([[M_SDOF]]), np.array([[c]]), np.array([[K_SDOF]]), np.array([1.0]), np.array([1.0]))


def _free(t: np.ndarray, x0: float, v0: float, omega: float = OMEGA, zeta: float = ZETA_SDOF) -> np.ndarray:
    """Closed-form damped free vibration x(t) of x'' + 2 zeta w x' + w^2 x = 0."""
    wd = omega * np.sqrt(1 - zeta**2)
    e = np.exp(-zeta * omega * t)
    return e * (x0 * np.cos(wd * t) + (v0 + zeta * omega * x0) / wd * np.sin(wd * t))


def _harmonic(t: np.ndarray, p: float, Omega: float) -> np.ndarray:
    """Closed form from rest of x'' + 2 zeta w x' + w^2 x = p sin(Omega t): particular plus transient."""
    P = p / (OMEGA**2 - Omega**2 + 2j * ZETA_SDOF * OMEGA * Omega)
    particular = np.imag(P * np.exp(1j * Omega * t))
    return particular + _free(t, -P.imag, -Omega * P.real)


def _run(integrator: Integrator, a_g: np.ndarray, f_e: Callable[[int, float, float], float]) -> np.ndarray:
    x_d = np.empty(a_g.size)
    for i in range(a_g.size):
        x_d[i] = integrator.trial(a_g[i])
        integrator.commit(f_e(i, x_d[i], integrator.v_d))
    return x_d


def _zero_force(i: int, x: float, v: float) -> float:
    return 0.0


def _free_error(kind: IntegratorKind, dt: float, x0: float = 0.01, zeta: float = ZETA_SDOF) -> float:
    t = np.arange(0, 2.0, dt)
    integrator = Integrator(_sdof(zeta), dt, kind)
    integrator.reset([x0], [0.05])
    x_d = _run(integrator, np.zeros(t.size), _zero_force)
    return float(np.max(np.abs(x_d - _free(t, x0, 0.05, zeta=zeta))))


def _free_error_from_velocity(kind: IntegratorKind, dt: float) -> float:
    return _free_error(kind, dt, x0=0.0, zeta=0.0)


def _ground_harmonic_error(kind: IntegratorKind, dt: float) -> float:
    # Ground acceleration 1.0 sin(2 pi 3 t): Eq. 1 per unit mass forces -a_g.
    t = np.arange(0, 2.0, dt)
    Omega = 2 * np.pi * 3.0
    integrator = Integrator(_sdof(), dt, kind)
    x_d = _run(integrator, np.sin(Omega * t), _zero_force)
    return float(np.max(np.abs(x_d - _harmonic(t, -1.0, Omega))))


def _specimen_harmonic_error(kind: IntegratorKind, dt: float) -> float:
    # A prescribed specimen force f_e = 200 sin(2 pi 3 t) N: per unit mass it forces -f_e / m.
    t = np.arange(0, 2.0, dt)
    Omega = 2 * np.pi * 3.0
    integrator = Integrator(_sdof(), dt, kind)
    x_d = _run(integrator, np.zeros(t.size), lambda i, x, v: 200.0 * np.sin(Omega * t[i]))
    return float(np.max(np.abs(x_d - _harmonic(t, -200.0 / M_SDOF, Omega))))


def _slope(error: Callable[[IntegratorKind, float], float], kind: IntegratorKind) -> float:
    e = [error(kind, dt) for dt in (1 / 256, 1 / 512, 1 / 1024)]
    return float(np.mean(np.log2(np.array(e[:-1]) / np.array(e[1:]))))


def test_newmark_free_vibration_second_order() -> None:
    assert _free_error(IntegratorKind.NEWMARK, 1 / 1024) < 5e-4 * 0.01
    assert _slope(_free_error, IntegratorKind.NEWMARK) == pytest.approx(2.0, abs=0.1)


def test_cr_free_vibration_order() -> None:
    # CR (as published) is second order from a state of zero acceleration (here x0 = 0, undamped)...
    assert _free_error_from_velocity(IntegratorKind.CR, 1 / 1024) < 5e-4 * 0.05 / OMEGA
    assert _slope(_free_error_from_velocity, IntegratorKind.CR) == pytest.approx(2.0, abs=0.1)
    # ...and first order from a displaced start: x[1] = x0 + dt v0 + dt^2 alpha a0 misses dt^2 a0 / 2.
    assert _slope(_free_error, IntegratorKind.CR) == pytest.approx(1.0, abs=0.1)
    assert _free_error(IntegratorKind.CR, 1 / 1024) < 0.01 * 0.01


def test_zoh_free_vibration_is_exact() -> None:
    # No input: the ZOH transition matrix expm(A dt) is the exact solution (closed form).
    assert _free_error(IntegratorKind.ZOH, 1 / 64) < 1e-12


@pytest.mark.parametrize('error', [_ground_harmonic_error, _specimen_harmonic_error])
@pytest.mark.parametrize('kind', KINDS)
def test_harmonic_forcing_order(kind: IntegratorKind, error: Callable[[IntegratorKind, float], float]) -> None:
    # CR and Newmark: second order; ZOH with samples held over the step: first order (the hold lags dt/2).
    expected = 1.0 if kind is IntegratorKind.ZOH else 2.0
    assert _slope(error, kind) == pytest.approx(expected, abs=0.12)
    peak = float(np.max(np.abs(_harmonic(np.arange(0, 2.0, 1e-3), -1.0, 2 * np.pi * 3.0))))
    assert error(kind, 1 / 1024) < (0.01 if kind is IntegratorKind.ZOH else 2e-4) * peak


@pytest.mark.parametrize('kind', KINDS)
def test_mdof_free_vibration_matches_modal_superposition(kind: IntegratorKind) -> None:
    # Closed form: x(t) = sum_k phi_k q_k(t), each q_k a damped SDOF with the frame's w_k and zeta_k,
    # started here from rest at x = 0 with floor velocities v0.
    frame = Frame.shear_building()
    modes = frame.modes()
    v0 = np.array([0.04, 0.06, 0.07])
    qdot0 = modes.shapes.T @ frame.M @ v0
    dt = 1 / 1024
    t = np.arange(0, 1.0, dt)
    exact = sum(
        np.outer(_free(t, 0.0, qdot0[k], 2 * np.pi * modes.frequencies[k], modes.damping_ratios[k]), modes.shapes[:, k])
        for k in range(3)
    )
    integrator = Integrator(frame, dt, kind)
    response = integrator.response(np.zeros(t.size), np.zeros(t.size), v0=v0)
    tolerance = 1e-10 if kind is IntegratorKind.ZOH else 2e-3
    np.testing.assert_allclose(response.x, exact, atol=tolerance * np.max(np.abs(exact)))


@pytest.mark.parametrize('kind', [IntegratorKind.CR, IntegratorKind.NEWMARK])
def test_amplification_matrix_is_the_trapezoidal_rule(kind: IntegratorKind) -> None:
    # Undamped SDOF, closed form of average acceleration (and of CR, Chen and Ricles 2008):
    # |lambda| = 1 and arg(lambda) = 2 arctan(w dt / 2), for any w dt (unconditionally stable).
    frame = _sdof(zeta=0.0)
    for omega_dt in (0.1, 1.0, 10.0, 1000.0):
        dt = omega_dt / OMEGA
        A = Integrator(frame, dt, kind).maps.advance[:2, :2]
        eig = np.linalg.eigvals(A)
        np.testing.assert_allclose(np.abs(eig), 1.0, atol=1e-9)
        assert np.max(np.abs(np.angle(eig))) == pytest.approx(2 * np.arctan(omega_dt / 2), rel=1e-9)


@pytest.mark.parametrize('kind', KINDS)
def test_unconditionally_stable_for_the_frame(kind: IntegratorKind) -> None:
    frame = Frame.shear_building()
    for dt in (1 / 1024, 0.01, 1.0):
        A = Integrator(frame, dt, kind).maps.advance[:6, :6]
        assert np.max(np.abs(np.linalg.eigvals(A))) <= 1.0 + 1e-12


def test_zoh_eigenvalues_are_exact() -> None:
    frame = _sdof()
    dt = 1 / 1024
    A = Integrator(frame, dt, IntegratorKind.ZOH).maps.advance[:2, :2]
    continuous = np.linalg.eigvals(frame.state_space()[0])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(np.exp(continuous * dt)))


def _energy_error(kind: IntegratorKind, dt: float) -> float:
    # SDOF with a linear specimen (spring and dashpot) in the loop, driven by two ground sines.
    t = np.arange(0, 4.0, dt)
    a_g = np.sin(2 * np.pi * 1.5 * t) + 0.5 * np.sin(2 * np.pi * 4.0 * t)
    frame = _sdof()
    integrator = Integrator(frame, dt, kind)
    f_e = np.empty(t.size)

    def specimen(i: int, x: float, v: float) -> float:
        f_e[i] = 2.0e4 * x + 300.0 * v
        return float(f_e[i])

    _run(integrator, a_g, specimen)
    response = integrator.response(a_g, f_e)
    balance = frame.energy_balance(dt, response.x, response.v, a_g, f_e)
    assert balance.specimen[-1] > 0  # the dashpot takes energy out of the frame
    return balance.relative_error()


@pytest.mark.parametrize('kind', KINDS)
def test_energy_balance_converges(kind: IntegratorKind) -> None:
    # input = kinetic + strain + damped + specimen work, to a residual that shrinks with dt: second order
    # for Newmark; first order for ZOH (held inputs) and CR (its velocity is (x[i] - x[i-1]) / dt).
    errors = [_energy_error(kind, dt) for dt in (1 / 256, 1 / 512, 1 / 1024)]
    ratio = 3.5 if kind is IntegratorKind.NEWMARK else 1.8
    assert errors[0] / errors[1] > ratio
    assert errors[1] / errors[2] > ratio
    assert errors[2] < 0.01


@pytest.mark.parametrize('kind', KINDS)
def test_streaming_equals_replay_and_reset_repeats(kind: IntegratorKind) -> None:
    rng = np.random.default_rng(7)
    a_g = rng.standard_normal(2000)
    f_e = 100.0 * rng.standard_normal(2000)
    integrator = Integrator(Frame.shear_building(), 1 / 1024, kind)
    first = _run(integrator, a_g, lambda i, x, v: float(f_e[i]))
    integrator.reset()
    second = _run(integrator, a_g, lambda i, x, v: float(f_e[i]))
    np.testing.assert_array_equal(first, second)
    response = integrator.response(a_g, f_e)
    np.testing.assert_array_equal(response.x_d, first)
    np.testing.assert_allclose(response.x_d, response.x @ integrator.frame.damper_direction, atol=1e-6)


@pytest.mark.parametrize('kind', KINDS)
def test_trial_is_explicit_and_commit_satisfies_eq_1(kind: IntegratorKind) -> None:
    frame = Frame.shear_building()
    integrator = Integrator(frame, 1 / 1024, kind)
    rng = np.random.default_rng(3)
    for _ in range(50):
        a_g, f_e = float(rng.standard_normal()), float(100 * rng.standard_normal())
        x_d = integrator.trial(123.0)
        assert integrator.trial(a_g) == x_d  # x_d[i] does not depend on a_g[i] (nor on f_e[i])
        integrator.commit(f_e)
        np.testing.assert_allclose(frame.acceleration(integrator.x, integrator.v, a_g, f_e), integrator.a, atol=1e-9)
    assert integrator.steps == 50


def test_initial_conditions_and_properties_before_a_step() -> None:
    integrator = Integrator(Frame.shear_building(), 1 / 1024)
    integrator.reset([0.01, 0.02, 0.03], [0.1, 0.0, 0.0])
    assert integrator.trial(0.0) == 0.01
    assert integrator.v_d == 0.1
    np.testing.assert_array_equal(integrator.x, [0.01, 0.02, 0.03])
    np.testing.assert_array_equal(integrator.a, 0.0)
    integrator.commit(0.0)
    np.testing.assert_array_equal(integrator.x, [0.01, 0.02, 0.03])  # step 0 keeps the exact initial state


def test_cr_velocity_is_the_backward_difference() -> None:
    # x[i+1] = x[i] + dt (v[i] + dt alpha a[i]) = x[i] + dt v[i+1] (Chen and Ricles 2008 update).
    rng = np.random.default_rng(5)
    a_g = rng.standard_normal(500)
    response = Integrator(Frame.shear_building(), 1 / 1024, 'cr').response(a_g, 50 * rng.standard_normal(500))
    np.testing.assert_allclose(response.v_d[1:], np.diff(response.x_d) * 1024, rtol=1e-9, atol=1e-15)


def test_newmark_imposes_the_predictor() -> None:
    # Operator splitting: x_d is the explicit predictor x~ = x + dt v + dt^2 / 4 a (Nakashima et al. 1990).
    frame = Frame.shear_building()
    dt = 1 / 1024
    integrator = Integrator(frame, dt, 'newmark')
    integrator.trial(2.0)
    integrator.commit(50.0)
    x, v, a = integrator.x, integrator.v, integrator.a
    assert integrator.trial(0.0) == pytest.approx(float(x[0] + dt * v[0] + dt**2 / 4 * a[0]), rel=1e-12)


def test_make_integrator_from_config_and_frame() -> None:
    config = SubstructureConfig.from_values({'integrator': 'zoh', 'sample_rate': 512.0})
    integrator = make_integrator(config)
    assert integrator.kind is IntegratorKind.ZOH
    assert integrator.dt == 1 / 512
    assert make_integrator(Frame.shear_building(), 0.001).kind is IntegratorKind.CR
    with pytest.raises(ValueError, match='give dt'):
        make_integrator(Frame.shear_building())
    with pytest.raises(ValueError, match='positive step'):
        Integrator(Frame.shear_building(), 0.0)
    with pytest.raises(ValueError, match='euler'):
        Integrator(Frame.shear_building(), 0.001, 'euler')
    assert set(INTEGRATOR_KINDS) == {'cr', 'newmark', 'zoh'}


def test_response_refuses_mismatched_inputs() -> None:
    with pytest.raises(ValueError, match='f_e has 3'):
        Integrator(Frame.shear_building(), 0.001).response(np.zeros(4), np.zeros(3))


def test_bench_reports_every_kind() -> None:
    costs = measure_step_costs(steps=200, repeats=1)
    assert set(costs) == set(INTEGRATOR_KINDS)
    assert all(cost > 0 for cost in costs.values())


@pytest.mark.parametrize('kind', KINDS)
def test_committed_state_is_x_v_and_a_in_one_array_at_every_step(kind: IntegratorKind) -> None:
    # The pacing node's one product against the replay's matrix product of every step's state (response()),
    # from the initial conditions (before step 0) through step 1's own maps and after.
    integrator = Integrator(Frame.shear_building(), 1 / 1024, kind)
    x0, v0 = [0.01, 0.02, 0.03], [0.1, 0.0, -0.1]
    rng = np.random.default_rng(5)
    a_g, f_e = rng.standard_normal(5), 100 * rng.standard_normal(5)
    integrator.reset(x0, v0)
    np.testing.assert_array_equal(integrator.committed_state(), np.concatenate([x0, v0, np.zeros(3)]))
    streamed = []
    for i in range(5):
        integrator.trial(float(a_g[i]))
        integrator.commit(float(f_e[i]))
        streamed.append(integrator.committed_state().copy())
        np.testing.assert_array_equal(integrator.x, streamed[-1][:3])
    replay = integrator.response(a_g, f_e, x0, v0)
    np.testing.assert_allclose(np.array(streamed), np.hstack([replay.x, replay.v, replay.a]), rtol=1e-12, atol=1e-15)
