"""``riac reproduce``: run the paper's studies, compare the compensators, and check the claims.

:func:`reproduce` runs every study of :mod:`riac_ros.studies.reproduce.cases` for setups A and B and
returns a :class:`Reproduction`; :func:`check_claims` turns it into the claims the report stands
on (each one a test that can fail); :mod:`riac_ros.studies.reproduce.report` writes it out.

The records are the three of section 5 (0.5 x El Centro, 0.3 x Kobe, 1.0 x Morgan Hill), the RTHS
benchmark's files, read from a directory (``--records``; run from a checkout, ``../shared/records``
beside it) or named one by one. The package does not ship them: the bundled ``elcentro`` is another
processing of the 1940 record (PEER, dt 0.01 s), not the benchmark's.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from actuator_sim.actuator import ActuatorConfig
from actuator_sim.identification import IdentificationConfig, IdentificationResult, identify, response_errors
from actuator_sim.rig import SimulatedRig
from numerical_substructure.substructure_config import SubstructureConfig
from riac_msgs_py.paper import EQ33_SETUP_A, EQ35_SETUP_B_OFF, EQ36_SETUP_B_ON, PaperPlant
from riac_msgs_py.parameters import ParameterSet, load_parameter_files, overlay
from riac_ros.control.config import Compensator, ControllerConfig
from riac_ros.control.controller import ControllerDesign, design_controller
from riac_ros.run.engine import run_complete_reference
from riac_ros.run.summary import RunHistory
from riac_ros.studies.acceptance import IDENTIFICATION_BAND
from riac_ros.studies.design_report import design_summary
from riac_ros.studies.reproduce.cases import (
    COMPENSATORS,
    RECORDS,
    LoopShapeResult,
    NoiseResponse,
    PoleCheck,
    RecordCase,
    case_parameters,
    loop_shape_tradeoff,
    noise_response,
    pole_check,
    predicted_pole_radius,
    rths_case,
)
from riac_ros.studies.tasks import Execution, run_tasks
from riac_ros.studies.uncertainty import draw_rig, nominal_physical, nominal_specimen, with_rig

#: The two setups of section 4, as bundled parameter files.
SETUPS = ('setup_a', 'setup_b')

#: Files tried for a record in a records directory, in order.
RECORD_SUFFIXES = ('.csv', '.AT2', '.at2', '.txt')

#: The checkout this module runs from, if it runs from one (an installed copy has no pyproject.toml above it).
_CHECKOUT = Path(__file__).resolve().parents[3]

#: Where the RTHS benchmark's records sit beside a checkout (``../shared/records`` from its root); None when installed.
SHARED_RECORDS = _CHECKOUT.parent / 'shared' / 'records' if (_CHECKOUT / 'pyproject.toml').is_file() else None

#: The paper's identified plant of each setup, by the damper of the identification (off, then on):
#: what the identification study is compared with.
PAPER_PLANTS: Mapping[str, Mapping[str, PaperPlant]] = {
    'setup_a': {'off': EQ33_SETUP_A},
    'setup_b': {'off': EQ35_SETUP_B_OFF, 'on': EQ36_SETUP_B_ON},
}

#: Tolerance of "the feed-forward leaves the poles unchanged" (Eq. 31-32), on |z|.
POLE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class ReproduceOptions:
    """What to run.

    Attributes
    ----------
    records : mapping
        Record name (``RECORDS``) -> file path, or a bundled record's name.
    duration : float
        Seconds of each record to run (0: the whole record).
    monte_carlo_samples : int
        Drawn rigs per setup (:mod:`riac_ros.studies.uncertainty`).
    noise_seconds : float
        Length of the zero-command noise runs, s.
    seed : int
        Seed of the Monte Carlo.
    quick : bool
        For the report's header.
    """

    records: Mapping[str, str]
    duration: float
    monte_carlo_samples: int
    noise_seconds: float = 32.0
    seed: int = 2015
    quick: bool = False


def full_options(records: Mapping[str, str]) -> ReproduceOptions:
    """The full report: whole records, 200 drawn rigs per setup."""
    return ReproduceOptions(records=records, duration=0.0, monte_carlo_samples=200)


def quick_options(records: Mapping[str, str]) -> ReproduceOptions:
    """The CI report: the first 15 s of each record (5 s of them the records' leading zeros), 3 plants per setup."""
    return ReproduceOptions(records=records, duration=15.0, monte_carlo_samples=3, noise_seconds=8.0, quick=True)


def find_records(directory: Path | None, named: Mapping[str, str] | None = None) -> dict[str, str]:
    """The file of each record of section 5: named ones first, then ``directory``, then the shared records.

    Raises
    ------
    FileNotFoundError
        For a record found nowhere, naming where it was looked for.
    """
    named = dict(named or {})
    unknown = sorted(set(named) - {case.name for case in RECORDS})
    if unknown:
        raise FileNotFoundError(f'unknown record {unknown[0]!r}: expected one of {", ".join(c.name for c in RECORDS)}')
    found: dict[str, str] = {}
    places = [p for p in (directory, SHARED_RECORDS) if p is not None]
    if not places and set(named) != {case.name for case in RECORDS}:
        raise FileNotFoundError(
            'the benchmark records (elcentro, kobe, morgan_hill as .csv or .AT2) are not part of the package: '
            'give --records DIR, or --record NAME=PATH for each'
        )
    for case in RECORDS:
        if case.name in named:
            found[case.name] = named[case.name]
            continue
        candidates = [place / f'{case.name}{suffix}' for place in places for suffix in RECORD_SUFFIXES]
        existing = [c for c in candidates if c.is_file()]
        if not existing:
            raise FileNotFoundError(
                f'record {case.name!r} ({case.title}) not found as {case.name}.csv or .AT2 in '
                f'{", ".join(str(p) for p in places)}: give --records DIR or --record {case.name}=PATH'
            )
        found[case.name] = str(existing[0])
    return found


@dataclass
class SetupStudy:
    """Everything measured on one setup (Fig. 7, 11-12, 15-16)."""

    name: str
    design: ControllerDesign
    summary: dict[str, Any]
    identification: dict[str, IdentificationResult]
    identification_errors: dict[str, tuple[float, float]]
    noise: dict[Compensator, NoiseResponse]
    poles: PoleCheck
    modal_frequencies: list[float]
    bare_actuator_radius: dict[Compensator, float]


@dataclass
class Reproduction:
    """The results of :func:`reproduce` (rows are plain dicts, ready for CSV and JSON)."""

    options: ReproduceOptions
    loop_shapes: list[LoopShapeResult]
    setups: dict[str, SetupStudy]
    runs: list[dict[str, Any]]
    monte_carlo: list[dict[str, Any]]
    saturation_histories: dict[str, RunHistory] = field(default_factory=dict)
    wall_s: float = 0.0


Progress = Callable[[str], None]


def reproduce(
    options: ReproduceOptions, progress: Progress = lambda message: None, execution: Execution | None = None
) -> Reproduction:
    """Run every study; ``progress`` gets one line per stage.

    Each setup's study, the Table III cases and the Monte Carlo samples are independent tasks
    (:func:`setup_study`, :func:`table3_task`, :func:`monte_carlo_task`), run as ``execution`` says
    (default: a local Dask cluster); each is a pure function of its arguments, so the results do not
    depend on where they ran.
    """
    execution = execution or Execution()
    started = time.perf_counter()
    progress('Fig. 6: three loop shapes on the illustrative plant')
    loop_shapes = loop_shape_tradeoff()
    cases = [(options, setup, case, damper) for setup in SETUPS for case in RECORDS for damper in ('on', 'off')]
    samples = [(options, setup, k) for setup in SETUPS for k in range(options.monte_carlo_samples)]
    progress(
        f'each setup ({len(SETUPS)}: identification, design, poles, noise), Table III ({len(cases)} cases) '
        f'and the Monte Carlo ({len(samples)} drawn rigs)'
    )
    tasks: list[tuple[str, tuple[Any, ...]]] = [
        *(('setup', (setup, options)) for setup in SETUPS),
        *(('table3', c) for c in cases),
        *(('monte_carlo', s) for s in samples),
    ]
    results = run_tasks(_task, tasks, execution, 'riac reproduce')
    setups: dict[str, SetupStudy] = {}
    runs: list[dict[str, Any]] = []
    histories: dict[str, RunHistory] = {}
    monte_carlo: list[dict[str, Any]] = []
    for (kind, arguments), result in zip(tasks, results, strict=True):
        if kind == 'setup':
            setups[arguments[0]] = result
        elif kind == 'table3':
            rows, history = result
            runs.extend(rows)
            if history is not None:
                histories[arguments[2].name] = history
        else:
            monte_carlo.extend(result)
    return Reproduction(
        options, loop_shapes, setups, runs, monte_carlo, histories, wall_s=time.perf_counter() - started
    )


def case_parameters_for(
    options: ReproduceOptions, setup: str, record: str, scale: float, damper: str, compensator: Compensator
) -> ParameterSet:
    """A Table III run's parameters, with the record's file and the options' duration."""
    return case_parameters(setup, options.records[record], scale, options.duration, damper, compensator)


def setup_study(setup: str, options: ReproduceOptions) -> SetupStudy:
    """Identification (damper off, and on for setup B), the design and its summary, Fig. 7 poles, Fig. 12 noise."""
    parameters = load_parameter_files([setup])
    identification = {}
    errors = {}
    for damper in PAPER_PLANTS[setup]:
        config = IdentificationConfig.from_parameters(parameters)
        rig = SimulatedRig.from_parameters(_damper_voltage(parameters, damper), damper=damper == 'on')
        result = identify(rig, config)
        identification[damper] = result
        errors[damper] = response_errors(
            result.fit.frequency_response(result.frequency),
            rig.actuator.config.plant.frequency_response(result.frequency),
            result.frequency,
            IDENTIFICATION_BAND,
        )
    design = design_controller(ControllerConfig.from_parameters(parameters))
    noise = {c: noise_response(parameters, c, options.noise_seconds) for c in (Compensator.HINF, Compensator.RIAC)}
    frame = SubstructureConfig.from_parameters(parameters).frame
    actuator_plant = ActuatorConfig.from_parameters(parameters).plant
    return SetupStudy(
        name=setup,
        design=design,
        summary=design_summary(design),
        identification=identification,
        identification_errors=errors,
        noise=noise,
        poles=pole_check(design),
        modal_frequencies=[float(f) for f in frame.modes().frequencies],
        bare_actuator_radius={
            c: predicted_pole_radius(design, c, actuator_plant.numerator, actuator_plant.denominator)
            for c in COMPENSATORS
        },
    )


def _damper_voltage(parameters: ParameterSet, damper: str) -> ParameterSet:
    from actuator_sim.mr_damper import VOLTAGE_MAX

    return overlay(parameters, 'mr_damper', {'voltage': VOLTAGE_MAX if damper == 'on' else 0.0}, 'riac reproduce')


def run_row(
    study: str, setup: str, record: str, scale: float, damper: str, compensator: Compensator, summary: dict[str, Any]
) -> dict[str, Any]:
    """One row of results.csv from a run's summary."""
    errors = summary.get('peak_floor_error')
    return {
        'study': study,
        'setup': setup,
        'record': record,
        'scale': scale,
        'damper': damper,
        'compensator': compensator.value,
        'J1': summary['J1'],
        'J2': summary['J2'],
        'J3_mm': 1e3 * summary['J3'],
        'delay_ms': summary['delay_ms'],
        'saturated_steps': summary['saturated_steps'],
        'velocity_saturated_steps': summary['velocity_saturated_steps'],
        'fault': summary['fault'] or '',
        'steps': summary['steps'],
        'duration_s': summary['duration_s'],
        'peak_floor_error_percent': 100.0 * float(np.max(np.abs(errors))) if errors else float('nan'),
        'wall_s': summary.get('wall_s', float('nan')),
    }


def _task(item: tuple[str, tuple[Any, ...]]) -> Any:
    """One task of :func:`reproduce`: a setup's study, a Table III case or a Monte Carlo sample."""
    kind, arguments = item
    if kind == 'setup':
        return setup_study(*arguments)
    return table3_task(*arguments) if kind == 'table3' else monte_carlo_task(*arguments)


def table3_task(
    options: ReproduceOptions, setup: str, case: RecordCase, damper: str
) -> tuple[list[dict[str, Any]], RunHistory | None]:
    """One Table III case: the complete reference and every compensator; setup A's passive-off RIAC history."""
    base = case_parameters_for(options, setup, case.name, case.scale, damper, Compensator.RIAC)
    reference = run_complete_reference(base)
    rows = []
    kept = None
    for compensator in COMPENSATORS:
        parameters = case_parameters_for(options, setup, case.name, case.scale, damper, compensator)
        history, summary = rths_case(parameters, reference)
        rows.append(run_row('table3', setup, case.name, case.scale, damper, compensator, summary))
        if setup == 'setup_a' and damper == 'off' and compensator is Compensator.RIAC:
            kept = history
    return rows, kept


@functools.lru_cache(maxsize=len(SETUPS))
def _nominal_design(setup: str) -> ControllerDesign:
    return design_controller(ControllerConfig.from_parameters(load_parameter_files([setup])))


def monte_carlo_task(options: ReproduceOptions, setup: str, sample: int) -> list[dict[str, Any]]:
    """Sample ``sample`` of a setup's Monte Carlo: 0.5 x El Centro, damper passive on, a drawn rig, every compensator.

    The rig (actuator and specimen) is drawn around the setup's physical form
    (:mod:`riac_ros.studies.uncertainty`) with the generator of (seed, setup, sample); the controllers keep
    the nominal design and tuning.  Each row also has the largest closed-loop |pole| of the nominal
    controller around the bare drawn actuator (no specimen): >= 1 is reported as unstable without the damper.
    """
    case = RECORDS[0]
    nominal = case_parameters_for(options, setup, case.name, case.scale, 'on', Compensator.RIAC)
    stream = SETUPS.index(setup)
    draw = draw_rig(nominal_physical(nominal, setup), nominal_specimen(nominal), options.seed, stream, sample)
    plant = draw.plant()
    design = _nominal_design(setup)
    rows = []
    for compensator in COMPENSATORS:
        parameters = case_parameters_for(options, setup, case.name, case.scale, 'on', compensator)
        parameters = with_rig(parameters, draw, 'riac reproduce --monte-carlo')
        _, summary = rths_case(parameters, None)
        rows.append(
            {
                **run_row('monte_carlo', setup, case.name, case.scale, 'on', compensator, summary),
                'sample': sample,
                'numerator': plant[0],
                'denominator': plant[1],
                'bare_actuator_max_pole_radius': predicted_pole_radius(design, compensator, *plant),
            }
        )
    return rows
