"""Command interlocks: every limit with clamp and fault, NaN/inf, and the safe-stop ramp's bounds."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from actuator_sim.actuator import ActuatorConfig
from actuator_sim.interlocks import (
    FREE_RAMP,
    FREE_VELOCITY,
    INTERLOCK_PARAMS,
    LIMIT_NAMES,
    Interlock,
    InterlockConfig,
    Trip,
    braking_speed,
    free_distance,
)
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.parameters import Sourced

FS = 1024.0
SCHEMA = InterlockConfig.schema()
# Relative slack for float rounding when a limit is met exactly.
TOL = 1e-9


def make(**changes: Any) -> Interlock:
    values = SCHEMA.defaults()
    values.update({f'interlock.{k.replace("__", ".")}': v for k, v in changes.items()})
    return Interlock(InterlockConfig.from_values(values))


def run(interlock: Interlock, commands: Any, forces: Any = None) -> np.ndarray:
    forces = np.zeros(len(commands)) if forces is None else forces
    return np.array([interlock.filter(float(x), float(f)) for x, f in zip(commands, forces, strict=True)])


def rates(x: np.ndarray, x0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    v = np.diff(np.concatenate([[x0], x])) * FS
    a = np.diff(np.concatenate([[0.0], v])) * FS
    return v, a


def test_defaults_and_keys() -> None:
    keys = {p.key for p in INTERLOCK_PARAMS}
    for name in LIMIT_NAMES:
        assert {f'interlock.{name}.limit', f'interlock.{name}.action'} <= keys
    assert {'interlock.safe.mode', 'interlock.safe.rate'} <= keys
    config = InterlockConfig.from_values(SCHEMA.defaults())
    assert config.velocity == 0.09  # NUMBERS.md setup A velocity limit, 90 mm/s (INFERRED)


def test_bad_action_names_the_key() -> None:
    with pytest.raises(ParameterError, match=r'interlock\.stroke\.action'):
        SCHEMA.validate({'interlock.stroke.action': Sourced('stop', 'test.yaml')})


def test_safe_rate_above_velocity_limit_is_refused_naming_the_key() -> None:
    values = SCHEMA.defaults()
    values['interlock.safe.rate'] = 0.2
    values = {key: Sourced(value, 'lab.yaml') for key, value in values.items()}
    with pytest.raises(ParameterError, match=r'interlock\.safe\.rate') as caught:
        InterlockConfig.from_values(values)
    assert 'lab.yaml' in str(caught.value)
    assert 'interlock.velocity.limit' in str(caught.value)


@pytest.mark.parametrize('name', ['stroke', 'force'])
def test_limit_past_the_actuators_own_is_refused_naming_the_key(name: str) -> None:
    config = InterlockConfig.from_values({})  # the bridge: the hardware's limits are the target's business
    actuator = ActuatorConfig.from_values({f'limits.{name}': config.value(f'interlock.{name}.limit') / 2})
    with pytest.raises(ParameterError, match=rf'interlock\.{name}\.limit') as caught:
        config.within(actuator)
    assert f'limits.{name}' in str(caught.value)


def test_velocity_interlock_may_lie_above_the_valve_flow_limit() -> None:
    # The valve saturates the motion (and the run reports it); the command interlock guards the test.
    config = InterlockConfig.from_values({})
    assert config.within(ActuatorConfig.from_values({'limits.velocity': config.velocity / 2})) is config


def test_commands_within_the_limits_pass_unchanged() -> None:
    interlock = make()
    t = np.arange(2048) / FS
    x_c = 0.01 * np.sin(2 * np.pi * 1.0 * t)  # peak velocity 0.063 m/s, accel 0.39 m/s^2
    assert np.array_equal(run(interlock, x_c), x_c)
    assert interlock.tripped is None
    assert all(count == 0 for count in interlock.clamp_counts.values())


# --- each limit, clamp and fault ------------------------------------------------------------------
def test_stroke_clamp() -> None:
    interlock = make(stroke__action='clamp')
    x = run(interlock, np.full(3000, 0.5))
    v, a = rates(x)
    assert np.max(np.abs(x)) <= 0.1
    assert x[-1] == 0.1
    assert np.max(np.abs(v)) <= 0.09 * (1 + TOL)
    assert np.max(np.abs(a)) <= 200.0 * (1 + TOL)
    assert interlock.clamp_counts['stroke'] == 3000
    assert interlock.tripped is None


def test_stroke_fault() -> None:
    interlock = make()
    x = run(interlock, [0.0001, 0.11, 0.0])
    assert interlock.tripped is Trip.STROKE
    assert interlock.trip_value == 0.11
    assert interlock.trip_step == 1
    assert np.max(np.abs(x)) <= 0.1
    assert 'stroke' in interlock.fault_cause()
    assert '0.11' in interlock.fault_cause()


def test_velocity_clamp() -> None:
    interlock = make(velocity__limit=0.05)
    x = run(interlock, np.full(400, 0.01))
    v, _ = rates(x)
    assert np.max(np.abs(v)) <= 0.05 * (1 + TOL)
    assert x[-1] == pytest.approx(0.01, abs=1e-15)
    assert interlock.clamp_counts['velocity'] > 0


def test_velocity_fault() -> None:
    interlock = make(velocity__action='fault', velocity__limit=0.05)
    run(interlock, [0.0, 0.06 / FS])  # 0.06 m/s on the second command
    assert interlock.tripped is Trip.VELOCITY
    assert interlock.trip_value == pytest.approx(0.06)


def test_acceleration_clamp() -> None:
    interlock = make(acceleration__limit=1.0)
    t = np.arange(1500) / FS
    x = run(interlock, 0.05 * t)  # a ramp at 0.05 m/s from rest: an acceleration step
    v, a = rates(x)
    assert np.max(np.abs(a)) <= 1.0 * (1 + TOL)
    assert v[-1] == pytest.approx(0.05, rel=1e-3)  # it catches up with the ramp
    assert x[-1] == pytest.approx(0.05 * t[-1], rel=1e-3)
    assert interlock.clamp_counts['acceleration'] > 0
    assert interlock.tripped is None


def test_acceleration_fault() -> None:
    interlock = make(acceleration__action='fault', acceleration__limit=1.0)
    run(interlock, [0.0, 0.0, 2.0 / FS / FS])  # 2 m/s^2 at the third command
    assert interlock.tripped is Trip.ACCELERATION
    assert interlock.trip_value == pytest.approx(2.0)


def test_force_clamp_stops_motion_into_the_specimen() -> None:
    # f_e resists the motion: positive when moving towards +x; past the limit, no further +x motion.
    interlock = make(force__action='clamp', force__limit=1000.0)
    t = np.arange(200) / FS
    x_c = 0.02 * t
    f_e = np.where(np.arange(200) >= 100, 1500.0, 0.0)
    x = run(interlock, x_c, f_e)
    v, a = rates(x)
    assert np.all(v[101:] <= 0.0)
    assert np.max(np.abs(a)) <= 200.0 * (1 + TOL)
    assert interlock.clamp_counts['force'] > 0
    assert interlock.tripped is None
    # moving away from the load is allowed
    back = interlock.filter(float(x[-1]) - 1e-5, 1500.0)
    assert back < x[-1]


def test_force_fault() -> None:
    interlock = make(force__limit=1000.0)
    run(interlock, [0.0, 0.0], [0.0, -1000.5])
    assert interlock.tripped is Trip.FORCE
    assert interlock.trip_value == -1000.5
    assert 'force' in interlock.fault_cause()


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('where', ['x_c', 'f_e'])
def test_non_finite_is_always_a_fault(bad: float, where: str) -> None:
    interlock = make(**{f'{name}__action': 'clamp' for name in LIMIT_NAMES})
    interlock.filter(0.001, 0.0)
    out = interlock.filter(bad, 0.0) if where == 'x_c' else interlock.filter(0.001, bad)
    assert interlock.tripped is Trip.NON_FINITE
    assert math.isfinite(out)
    assert 'non-finite' in interlock.fault_cause()


# --- the safe-stop ramp -----------------------------------------------------------------------------
@pytest.mark.parametrize('mode', ['zero', 'hold'])
@pytest.mark.parametrize('acceleration', [0.5, 200.0])
@pytest.mark.parametrize('start', [0.099, -0.05, 0.002])
def test_ramp_stays_within_rate_and_stroke_and_reaches_the_safe_position(
    mode: str, acceleration: float, start: float
) -> None:
    interlock = make(safe__mode=mode, safe__rate=0.01, acceleration__limit=acceleration)
    x = list(run(interlock, np.linspace(0.0, start, 2000)))  # moving at ~0.05 m/s
    moving = interlock.v_c
    assert moving != 0.0
    interlock.trip('test fault')
    assert interlock.tripped is Trip.EXTERNAL
    last_safe = interlock.x_c
    for _ in range(interlock.ramp_steps_bound()):
        x.append(interlock.filter(0.5))  # the request is ignored once tripped
        if interlock.ramp_done:
            break
    assert interlock.ramp_done
    ramp = np.array(x[1999:])
    assert ramp[0] == last_safe
    v = np.diff(ramp) * FS
    assert np.max(np.abs(v)) <= 0.01 * (1 + TOL)
    assert np.max(np.abs(ramp)) <= 0.1
    assert ramp[-1] == (0.0 if mode == 'zero' else last_safe)
    if acceleration == 0.5:  # slow enough to brake within the rate: the acceleration limit holds too
        a = np.diff(v) * FS
        assert np.max(np.abs(a[1:])) <= 0.5 * (1 + 1e-6)


def test_ramp_after_a_limit_fault_starts_from_the_last_safe_command() -> None:
    interlock = make(safe__rate=0.005)
    run(interlock, np.linspace(0.0, 0.02, 1000))
    last_safe = interlock.x_c
    first = interlock.filter(0.5)  # past the stroke: trips, and returns the first ramp step
    assert interlock.tripped is Trip.STROKE
    assert abs(first - last_safe) <= 0.005 / FS * (1 + TOL)
    assert first < last_safe


def test_ramp_step_without_a_trip_trips() -> None:
    interlock = make()
    interlock.ramp_step()
    assert interlock.tripped is Trip.EXTERNAL
    assert interlock.ramp_done  # at rest at zero already


def test_ramp_bound_covers_the_whole_stroke() -> None:
    interlock = make(safe__rate=0.02, stroke__action='clamp')
    run(interlock, np.full(5000, -1.0))
    assert interlock.x_c == -0.1
    interlock.trip()
    steps = 0
    while not interlock.ramp_done and steps < interlock.ramp_steps_bound():
        interlock.ramp_step()
        steps += 1
    assert interlock.ramp_done
    assert steps == pytest.approx(0.1 / 0.02 * FS, rel=0.01)  # distance / rate, in samples


def test_reset_and_follow() -> None:
    interlock = make()
    interlock.filter(math.nan)
    interlock.reset(0.003)
    assert interlock.tripped is None
    assert interlock.x_c == 0.003
    interlock.follow(0.004)
    assert interlock.v_c == pytest.approx(0.001 * FS)
    assert interlock.counters()['interlock.tripped'] == 'no'


@pytest.mark.parametrize('distance', [0.0, 1e-7, 0.001, 0.05])
def test_braking_speed_closed_form(distance: float) -> None:
    # speeds v, v - dv, ... down to 0 cover exactly the distance (closed form in the docstring)
    dv, dt = 200.0 / FS, 1.0 / FS
    v = braking_speed(distance, dv, dt)
    covered = 0.0
    while v > 0.0:
        covered += v * dt
        v -= dv
    assert covered == pytest.approx(distance, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize('acceleration', [0.5, 20.0, 200.0, 1.0e6])
@pytest.mark.parametrize('v_bound', [1e-4, 0.01, 0.15, 3.0])
def test_braking_speed_exceeds_the_bound_from_the_free_distance_on(v_bound: float, acceleration: float) -> None:
    dv, dt = acceleration / FS, 1.0 / FS
    free = free_distance(v_bound, dv, dt)
    for distance in free * np.array([1.0, 1.0 + 1e-12, 1.5, 10.0, 1e3]):
        assert braking_speed(float(distance), dv, dt) > v_bound


@pytest.mark.parametrize('changes', [{}, {'acceleration__limit': 2.0}, {'stroke__limit': 0.004}])
def test_the_free_distance_shortcut_changes_no_command(changes: dict[str, float]) -> None:
    # Random commands over the whole stroke, with clamps and a ramp: bit for bit the same as always braking.
    rng = np.random.default_rng(7)
    stroke = make(**changes).config.stroke
    commands = np.cumsum(rng.normal(0.0, 0.2 * stroke, 3000)).clip(-1.3 * stroke, 1.3 * stroke)

    def outputs(shortcut: bool) -> list[float]:
        interlock = make(
            **{**changes, 'stroke__action': 'clamp', 'velocity__action': 'clamp', 'acceleration__action': 'clamp'}
        )
        if not shortcut:
            constants = interlock.arrays[0]
            constants[FREE_VELOCITY] = constants[FREE_RAMP] = math.inf
        out = [interlock.filter(float(x)) for x in commands]
        interlock.trip('test')
        return out + [interlock.ramp_step() for _ in range(2000)]

    assert outputs(shortcut=False) == outputs(shortcut=True)


def test_interlock_keys_in_the_actuators_own_section_are_taken_and_misspelt_ones_refused(tmp_path: Any) -> None:
    # The README lists interlock.* among the actuator's keys: its section may hold them beside /**'s.
    from riac_msgs_py.parameters import load_parameter_files

    own = tmp_path / 'own.yaml'
    own.write_text('actuator:\n  ros__parameters:\n    interlock:\n      stroke:\n        limit: 0.004\n')
    parameters = load_parameter_files(['setup_a', str(own)])
    assert ActuatorConfig.from_parameters(parameters).stroke_limit == 0.125  # the actuator's own keys as before
    interlock = InterlockConfig.from_parameters(parameters)
    assert interlock.stroke == 0.004
    assert interlock.sources['interlock.stroke.limit'] == str(own)
    typo = tmp_path / 'typo.yaml'
    typo.write_text('actuator:\n  ros__parameters:\n    interlock:\n      strok:\n        limit: 0.004\n')
    with pytest.raises(
        ParameterError, match=r'interlock\.strok\.limit .*unknown key.*did you mean interlock\.stroke\.limit'
    ):
        ActuatorConfig.from_parameters(load_parameter_files(['setup_a', str(typo)]))
