"""The RIAC design (K = -Gc Gd, Tustin, LQE, feed-forward) and the streaming controller of every variant."""

from __future__ import annotations

import re
from dataclasses import replace

import control
import numpy as np
import pytest
from controller_cases import SETUP_B, SETUP_B_PAPER_LOOP_SHAPE, config

from riac_msgs_py.errors import DesignError
from riac_ros.control.config import Compensator
from riac_ros.control.controller import ControllerDesign, design_controller, make_controller
from riac_ros.control.stability import frequency_response


@pytest.fixture(scope='module')
def design() -> ControllerDesign:
    return design_controller(config())


def _inputs(steps: int = 400, seed: int = 11) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return 1e-3 * rng.standard_normal(steps), 1e-3 * rng.standard_normal(steps)


@pytest.mark.parametrize('compensator', list(Compensator))
def test_every_variant_steps_and_resets(design: ControllerDesign, compensator: Compensator) -> None:
    x_d, x_m = _inputs()
    controller = design.make(compensator)
    assert controller.compensator is compensator
    first = [controller.step(float(a), float(b)) for a, b in zip(x_d, x_m, strict=True)]
    assert all(isinstance(v, float) and np.isfinite(v) for v in first)
    assert controller.state.shape == (controller.order,)
    controller.reset()
    assert not controller.state.any()
    again = [controller.step(float(a), float(b)) for a, b in zip(x_d, x_m, strict=True)]
    assert again == first
    # make_controller builds the same variant from the configuration alone.
    alone = make_controller(replace(design.config, compensator=compensator))
    assert [alone.step(float(a), float(b)) for a, b in zip(x_d, x_m, strict=True)] == pytest.approx(first, rel=1e-12)


@pytest.mark.parametrize('compensator', [Compensator.RIAC, Compensator.HINF, Compensator.HINF_LQE])
def test_step_is_the_realization(design: ControllerDesign, compensator: Compensator) -> None:
    # The streaming controller against python-control's simulation of the same discrete state space.
    x_d, x_m = _inputs()
    a, b, c, d = design.realization(compensator)
    expected = control.forced_response(control.ss(a, b, c, d, 1.0 / 1024.0), U=np.vstack([x_d, x_m])).outputs
    controller = design.make(compensator)
    got = np.array([controller.step(float(p), float(q)) for p, q in zip(x_d, x_m, strict=True)])
    assert np.allclose(got, np.squeeze(expected), rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_feedback_is_minus_gc_gd_and_shapes_the_loop(design: ControllerDesign) -> None:
    f = np.logspace(-1.0, 3.0, 50)
    k = frequency_response(design.feedback, f)
    gc = frequency_response(design.inverse, f)
    gd = frequency_response(design.robustifier, f)
    assert np.allclose(k, -gc * gd, rtol=1e-8)
    # G K = -W Gd: the direct inverse makes the achieved loop the robustified target.
    g = frequency_response(design.plant, f)
    w = frequency_response(design.loop_shape, f)
    assert np.allclose(g * k, -w * gd, rtol=1e-7)


def test_tustin_is_exact_at_the_prewarp_frequency(design: ControllerDesign) -> None:
    f_c = np.array([design.crossover_frequency])
    continuous = frequency_response(design.feedback, f_c)[0]
    discrete = frequency_response(design.feedback_discrete, f_c)[0]
    assert discrete == pytest.approx(continuous, rel=1e-8)
    assert np.max(np.abs(np.linalg.eigvals(design.feedback_discrete.A))) <= 1.0 + 1e-9  # K stable stays stable


def test_time_varying_gain_converges_to_the_steady_controller() -> None:
    steady = design_controller(config()).make()
    varying = design_controller(config(lqe__time_varying=True)).make()
    x_d, x_m = _inputs(3000)
    a = np.array([steady.step(float(p), float(q)) for p, q in zip(x_d, x_m, strict=True)])
    b = np.array([varying.step(float(p), float(q)) for p, q in zip(x_d, x_m, strict=True)])
    assert np.abs(a[:20] - b[:20]).max() > 1e-6 * np.abs(a).max()  # P = 0 at the start: a different gain
    assert np.abs(a[-200:] - b[-200:]).max() < 1e-6 * np.abs(a).max()


def test_design_ignores_the_switches_for_the_comparison_variants() -> None:
    switched_off = design_controller(config(lqe__enabled=False, feedforward__enabled=False))
    assert switched_off.make(Compensator.RIAC).order == switched_off.make(Compensator.HINF).order
    full = design_controller(config())
    assert full.make(Compensator.HINF_LQE).order == switched_off.make(Compensator.HINF_LQE).order


def test_setup_b_paper_loop_shape_is_refused_as_improper() -> None:
    # NUMBERS.md Eq. 38 has relative degree 3 and the plant of Eq. 37 has 4: W/G needs a derivative.
    with pytest.raises(DesignError) as info:
        design_controller(config(SETUP_B, **{k.replace('.', '__'): v for k, v in SETUP_B_PAPER_LOOP_SHAPE.items()}))
    assert info.value.key == 'loop_shape.denominator'
    assert 'improper' in str(info.value)
    assert '1 more pole' in str(info.value)


@pytest.mark.parametrize(
    ('values', 'key', 'words'),
    [
        ({'plant__denominator': [1.0, 281.79, 6.0e5, 6.0e7, -1.0e9]}, 'plant.denominator', 'non-negative real part'),
        ({'plant__denominator': [1.0, 281.79, 6.0e5, 6.0e7, 0.0]}, 'plant.denominator', 'non-negative real part'),
        ({'plant__numerator': [-1.0e7, 1.0e9]}, 'plant.numerator', 'non-minimum phase'),
        ({'plant__numerator': [0.5, 140.895, 3.0e5, 3.0e7, 5.0e8]}, 'plant.numerator', 'strictly proper'),
        ({'sample_rate': 40.0}, 'loop_shape.numerator', 'Nyquist'),
    ],
)
def test_impossible_designs_are_refused_naming_the_key(values: dict[str, object], key: str, words: str) -> None:
    with pytest.raises(DesignError) as info:
        design_controller(config(**values))
    assert info.value.key == key
    # where the value came from (no file here: given values, or the default), the section, the key, the value
    assert re.match(rf'(<values>|default): riac_controller\.{re.escape(key)} = ', str(info.value)), str(info.value)
    assert words in str(info.value)


def test_variants_without_feedback_need_no_design() -> None:
    # An unstable plant cannot be inverted, but the baseline and the classic compensators do not try.
    unstable = {'plant__denominator': [1.0, 281.79, 6.0e5, 6.0e7, -1.0e9]}
    for compensator in ('none', 'inverse_compensation', 'polynomial_extrapolation'):
        assert make_controller(config(compensator=compensator, **unstable)).step(1.0, 0.0) != 0.0
