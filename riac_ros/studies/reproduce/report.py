"""Writing the report of ``riac reproduce``: REPORT.md, PNG figures, results.csv and results.json."""

from __future__ import annotations

import csv
import json
import os
import platform
import time
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from actuator_sim.mr_damper import MRDamperConfig
from riac_msgs_py.paper import EQ20_ILLUSTRATIVE, FIG6_TRACKING_BANDS, NOISE_LINES
from riac_msgs_py.parameters import load_parameter_files
from riac_ros.control.config import Compensator
from riac_ros.run.jsonable import to_jsonable
from riac_ros.studies.acceptance import IDENTIFICATION_BAND
from riac_ros.studies.design_report import write_plots
from riac_ros.studies.lab_plots import plot_frf, plot_hysteresis, plot_noise_psd
from riac_ros.studies.reproduce.cases import COMPENSATORS, RECORDS, line_peak
from riac_ros.studies.reproduce.claims import Claim, find_run, noise_reductions
from riac_ros.studies.reproduce.figures import (
    comparison_figure,
    monte_carlo_figure,
    noise_figure,
    saturation_figure,
    tradeoff_figure,
)
from riac_ros.studies.reproduce.study import Reproduction, SetupStudy
from riac_ros.studies.uncertainty import PHYSICAL_RANGES, SPECIMEN_RANGES

#: Columns of results.csv, in order.
CSV_COLUMNS = (
    'study',
    'setup',
    'record',
    'scale',
    'damper',
    'compensator',
    'sample',
    'J1',
    'J2',
    'J3_mm',
    'delay_ms',
    'saturated_steps',
    'velocity_saturated_steps',
    'fault',
    'steps',
    'duration_s',
    'peak_floor_error_percent',
    'bare_actuator_max_pole_radius',
    'numerator',
    'denominator',
    'wall_s',
)


def machine_description() -> str:
    """CPU model, cores, OS and the versions of Python and the numerical libraries."""
    model = platform.processor() or platform.machine()
    cpuinfo = Path('/proc/cpuinfo')
    if cpuinfo.is_file():
        names = [
            line.split(':', 1)[1].strip() for line in cpuinfo.read_text().splitlines() if line.startswith('model name')
        ]
        model = names[0] if names else model
    versions = ', '.join(f'{name} {metadata.version(name)}' for name in ('numpy', 'scipy', 'control'))
    return (
        f'{model}, {os.cpu_count()} cores ({platform.system()} {platform.release()}, shared and noisy); '
        f'Python {platform.python_version()}, {versions}'
    )


def write_report(
    reproduction: Reproduction, claims: Sequence[Claim], paper: Sequence[dict[str, str]], out: Path, command: str
) -> list[Path]:
    """Write every file of the report into ``out``; return their paths (REPORT.md first)."""
    out.mkdir(parents=True, exist_ok=True)
    figures: dict[str, Path] = {'fig06': tradeoff_figure(reproduction, out / 'fig06_loop_shapes.png')}
    hysteresis: dict[str, dict[float, float]] = {}
    for name, study in reproduction.setups.items():
        folder = out / name
        for path in write_plots(study.design, folder):
            figures[f'{name}/{path.stem}'] = path
        for damper, result in study.identification.items():
            figures[f'{name}/frf_{damper}'] = plot_frf(
                result, folder / f'identify_frf_damper_{damper}.png', f'{name}: x_m / x_c, damper {damper}'
            )
        figures[f'{name}/lvdt'] = plot_noise_psd(
            study.identification['off'], folder / 'identify_noise_psd.png', f'{name}: LVDT noise, zero command'
        )
        figures[f'{name}/noise_psd'] = noise_figure(study, folder / 'noise_psd_hinf_riac.png')
        specimen = MRDamperConfig.from_parameters(load_parameter_files([name]))
        hysteresis[name] = plot_hysteresis(specimen, folder / 'mr_damper_hysteresis.png')
        figures[f'{name}/hysteresis'] = folder / 'mr_damper_hysteresis.png'
    figures['table3'] = comparison_figure(reproduction, out / 'compensators_j1.png')
    figures['monte_carlo'] = monte_carlo_figure(reproduction, out / 'monte_carlo_j1.png')
    if reproduction.saturation_histories:
        figures['saturation'] = saturation_figure(reproduction, out / 'setup_a' / 'saturation_passive_off.png')
    csv_path = _write_csv(reproduction, out / 'results.csv')
    json_path = out / 'results.json'
    json_path.write_text(json.dumps(to_jsonable(results_json(reproduction, claims, paper, command)), indent=1) + '\n')
    report = out / 'REPORT.md'
    report.write_text(
        markdown(reproduction, claims, paper, command, {k: p.relative_to(out) for k, p in figures.items()}, hysteresis)
    )
    return [report, csv_path, json_path, *figures.values()]


def results_json(
    reproduction: Reproduction, claims: Sequence[Claim], paper: Sequence[dict[str, str]], command: str
) -> dict[str, Any]:
    """Every number of the report as one JSON-ready mapping."""
    options = reproduction.options
    return {
        'command': command,
        'machine': machine_description(),
        'wall_s': reproduction.wall_s,
        'options': {k: v for k, v in vars(options).items() if k != 'records'} | {'records': dict(options.records)},
        'claims': [vars(c) for c in claims],
        'paper': list(paper),
        'loop_shapes': [
            {
                'design': s.design.name,
                'numerator': s.numerator,
                'denominator': s.denominator,
                'gamma_min': s.gamma_min,
                'bandwidth_hz': s.bandwidth_hz,
                'attenuation_db': {f'{f:g}': a for f, a in s.attenuation_db.items()},
            }
            for s in reproduction.loop_shapes
        ],
        'setups': {name: _setup_json(study) for name, study in reproduction.setups.items()},
        'runs': reproduction.runs,
        'monte_carlo': reproduction.monte_carlo,
    }


def _setup_json(study: SetupStudy) -> dict[str, Any]:
    noise = {
        c.value: {f'{line:g}': line_peak(r.frequency, r.piston, line) for line in NOISE_LINES}
        for c, r in study.noise.items()
    }
    return {
        'design': study.summary,
        'identification': {d: r.summary() for d, r in study.identification.items()},
        'identification_vs_true_plant': {
            d: {'magnitude': m, 'phase_deg': p} for d, (m, p) in study.identification_errors.items()
        },
        'piston_noise_psd_peaks': noise,
        'poles': {
            name: [[float(p.real), float(p.imag)] for p in values]
            for name, values in (
                ('hinf', study.poles.hinf),
                ('feedforward', study.poles.feedforward),
                ('riac', study.poles.riac),
            )
        },
        'feedforward_pole_shift': study.poles.feedforward_shift,
        'riac_pole_shift': study.poles.riac_shift,
        'modal_frequencies_hz': study.modal_frequencies,
        'bare_actuator_max_pole_radius': {c.value: r for c, r in study.bare_actuator_radius.items()},
    }


def _write_csv(reproduction: Reproduction, path: Path) -> Path:
    with path.open('w', newline='') as stream:
        writer = csv.DictWriter(stream, CSV_COLUMNS, extrasaction='ignore')
        writer.writeheader()
        for row in [*reproduction.runs, *reproduction.monte_carlo]:
            writer.writerow({k: ' '.join(f'{c:.6g}' for c in v) if isinstance(v, tuple) else v for k, v in row.items()})
    return path


def monte_carlo_spread(rows: Sequence[dict[str, Any]], setup: str, compensator: str) -> dict[str, Any]:
    """Median, 5 and 95 % quantiles of J1 over the completed samples, and the counts of the others."""
    mine = [r for r in rows if r['setup'] == setup and r['compensator'] == compensator]
    done = np.array([r['J1'] for r in mine if not r['fault']])
    return {
        'samples': len(mine),
        'completed': int(done.size),
        'stopped': sum(1 for r in mine if r['fault']),
        'unstable_bare': sum(1 for r in mine if r.get('bare_actuator_max_pole_radius', 0.0) >= 1.0),
        'median': float(np.median(done)) if done.size else float('nan'),
        'q05': float(np.quantile(done, 0.05)) if done.size else float('nan'),
        'q95': float(np.quantile(done, 0.95)) if done.size else float('nan'),
    }


def markdown(
    reproduction: Reproduction,
    claims: Sequence[Claim],
    paper: Sequence[dict[str, str]],
    command: str,
    figures: dict[str, Path],
    hysteresis: Mapping[str, Mapping[float, float]] | None = None,
) -> str:
    """REPORT.md (``hysteresis``: setup -> voltage -> peak damper force, N, of the Spencer test)."""
    options = reproduction.options
    held = sum(c.passed for c in claims)
    mode = f'quick: the first {options.duration:g} s of each record' if options.quick else 'full'
    lines = [
        '# riac against the paper: RIAC (Ou, Ozdagli, Dyke and Wu 2015) and the other compensators',
        '',
        f'- command: `{command}` ({mode})',
        f'- machine: {machine_description()}',
        f'- written {time.strftime("%Y-%m-%d %H:%M")}, wall time {reproduction.wall_s / 60.0:.1f} min',
        '- records: ' + ', '.join(f'{c.scale:g} x {c.title} (`{options.records[c.name]}`)' for c in RECORDS),
        '- every run is the offline engine (`riac run --engine offline`), simulated actuator, damper and LVDT noise;'
        ' the numbers are in `results.csv` and `results.json`.',
        '',
        f'## Claims checked: {held} of {len(claims)} hold',
        '',
        '| claim | holds | numbers |',
        '|---|---|---|',
        *(f'| {c.statement} | {"yes" if c.passed else "**NO**"} | {c.detail} |' for c in claims),
        '',
        "## The paper's numbers beside ours (NUMBERS.md)",
        '',
        '| quantity | paper | status | ours | why they differ |',
        '|---|---|---|---|---|',
        *(f'| {r["quantity"]} | {r["paper"]} | {r["status"]} | {r["ours"]} | {r["note"]} |' for r in paper),
        '',
        *_tradeoff_section(reproduction, figures),
        *_setup_sections(reproduction, figures),
        *_damper_section(hysteresis or {}, figures),
        *_table3_section(reproduction, figures),
        *_comparison_section(reproduction, figures),
        *_monte_carlo_section(reproduction, figures),
        *_differences_section(reproduction),
    ]
    return '\n'.join(lines) + '\n'


def _tradeoff_section(reproduction: Reproduction, figures: dict[str, Path]) -> list[str]:
    return [
        '## Fig. 6: three loop shapes on the illustrative plant (Eq. 20)',
        '',
        f'G = {EQ20_ILLUSTRATIVE.formula()} ({EQ20_ILLUSTRATIVE.status}). The paper does '
        'not give W_A, W_B, W_C; ours are CHOSEN as W = w_c / s (w_r / (s + w_r))^3, set so that A tracks to about '
        f'{FIG6_TRACKING_BANDS[0].value:g} Hz and C to about {FIG6_TRACKING_BANDS[1].value:g} Hz as the text says. '
        'T = L / (1 + L) of the continuous loop L = -W Gd (Eq. 13-19) '
        'is both the tracking transfer and, up to sign, the one from LVDT noise to the piston.',
        '',
        '| design | crossover / roll-off (Hz) | gamma_min | -3 dB bandwidth (Hz) | '
        + ' | '.join(f'attenuation at {f:g} Hz (dB)' for f in next(iter(reproduction.loop_shapes)).attenuation_db)
        + ' |',
        '|---|---|---|---|' + '---|' * len(next(iter(reproduction.loop_shapes)).attenuation_db),
        *(
            f'| {s.design.name} | {s.design.crossover_hz:g} / {s.design.rolloff_hz:g} | {s.gamma_min:.3f} | '
            f'{s.bandwidth_hz:.2f} | ' + ' | '.join(f'{a:.1f}' for a in s.attenuation_db.values()) + ' |'
            for s in reproduction.loop_shapes
        ),
        '',
        f'![Fig. 6]({figures["fig06"]})',
        '',
    ]


def _setup_sections(reproduction: Reproduction, figures: dict[str, Path]) -> list[str]:
    lines = []
    for name, study in reproduction.setups.items():
        s = study.summary
        ident = '; '.join(
            f'damper {d}: denominator {", ".join(f"{c:.4g}" for c in r.fit.denominator)}, numerator '
            f'{r.fit.numerator[0]:.4g}, within {100 * study.identification_errors[d][0]:.2f} % and '
            f"{study.identification_errors[d][1]:.2f} deg of the simulator's bare actuator "
            f'to {IDENTIFICATION_BAND:g} Hz'
            for d, r in study.identification.items()
        )
        reductions = noise_reductions(reproduction, name)
        peaks = {
            c: {line: line_peak(r.frequency, r.piston, line) for line in NOISE_LINES} for c, r in study.noise.items()
        }
        hinf_peaks, riac_peaks = peaks[Compensator.HINF], peaks[Compensator.RIAC]
        unstable_bare = max(study.bare_actuator_radius.values()) >= 1.0
        bare = ', '.join(f'{c.value} {r:.4f}' for c, r in study.bare_actuator_radius.items())
        lines += [
            f'## {name}: identification (Fig. {"11" if name == "setup_a" else "15"}), the designed loop, '
            f'Fig. 7 poles, output noise (Fig. {"12" if name == "setup_a" else "16"})',
            '',
            f'Identified (BLWN, Welch H1, fourth-order fit): {ident}.',
            '',
            f'![FRF]({figures[f"{name}/frf_off"]}) ![LVDT noise]({figures[f"{name}/lvdt"]})',
            *([f'![FRF damper on]({figures[f"{name}/frf_on"]})'] if f'{name}/frf_on' in figures else []),
            '',
            f'Design (`riac design --params {name}`): gamma_min {s["gamma_min"]:.3f}, gamma {s["gamma"]:.3f}; '
            f'margins {s["gain_margin_db"]:.1f} dB, {s["phase_margin_deg"]:.1f} deg at '
            f'{s["gain_crossover_hz"]:.1f} Hz; '
            f'bandwidth {s["bandwidth_hz"]:.1f} Hz; delay at 5 Hz {s["delay_ms_without_feedforward"]:.2f} ms without '
            f'and {s["delay_ms"]:.3f} ms with the feed-forward (alpha {s["alpha"]:.3f}); '
            f'max |pole| {s["max_pole_radius"]:.4f}.',
            '',
            f'Fig. 7: with the feed-forward the poles are the H-infinity ones plus z = 0, largest shift '
            f"{study.poles.feedforward_shift:.1e}; RIAC's loop ({study.poles.riac.size} poles) keeps every one of the "
            f"{study.poles.hinf.size} H-infinity poles to {study.poles.riac_shift:.1e} and adds the Kalman filter's.",
            '',
            f"The nominal controllers closed around the bare actuator (the simulator's plant without the damper), "
            f'largest |pole|: {bare}'
            + (' (>= 1: unstable without the specimen; see the notes at the end).' if unstable_bare else '.'),
            '',
            f'![loop]({figures[f"{name}/loop_shape"]}) ![closed loop]({figures[f"{name}/closed_loop"]})',
            f'![poles]({figures[f"{name}/poles"]}) ![noise transfer]({figures[f"{name}/noise"]})',
            '',
            "Output noise, x_d = 0, the rig's own LVDT noise in the loop (damper attached): peak of the piston "
            'displacement PSD near each line.',
            '',
            '| line (Hz) | H-infinity (m^2/Hz) | RIAC (m^2/Hz) | RIAC lower by (dB) |',
            '|---|---|---|---|',
            *(
                f'| {line:g} | {hinf_peaks[line]:.3g} | {riac_peaks[line]:.3g} | {reductions[line]:.1f} |'
                for line in NOISE_LINES
            ),
            '',
            f'![noise PSD]({figures[f"{name}/noise_psd"]})',
            '',
        ]
    return lines


def _damper_section(hysteresis: Mapping[str, Mapping[float, float]], figures: dict[str, Path]) -> list[str]:
    lines = []
    for name, peaks in hysteresis.items():
        forces = ', '.join(f'{voltage:g} V {peak / 1e3:.2f} kN' for voltage, peak in peaks.items())
        lines += [
            f'## {name}: the MR damper specimen (modified Bouc-Wen, Spencer et al. 1997)',
            '',
            f'Force against displacement and velocity in a 1.5 cm, 2.5 Hz sine, passive off to passive on; peak '
            f'forces {forces} (NUMBERS.md: the RD-1005-3 gives about 2.2 kN at 1 A).',
            '',
            f'![hysteresis]({figures[f"{name}/hysteresis"]})',
            '',
        ]
    return lines


def _table3_section(reproduction: Reproduction, figures: dict[str, Path]) -> list[str]:
    lines = [
        '## Table III: J1, J2, J3 (Eq. 40-42) with RIAC',
        '',
        "The paper's values were not extracted (NUMBERS.md), so only ours are listed. J3 in mm; sat: steps at the "
        "actuator's velocity limit; a run stopped by an interlock is marked and its indices cover the steps it ran.",
        '',
        '| record | damper | A: J1 | J2 | J3 | sat | B: J1 | J2 | J3 | sat |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for case in RECORDS:
        for damper in ('on', 'off'):
            cells = []
            for setup in reproduction.setups:
                row = find_run(reproduction.runs, setup=setup, record=case.name, damper=damper, compensator='riac')
                stopped = f' (stopped at {row["duration_s"]:.1f} s)' if row['fault'] else ''
                indices = f'{row["J1"]:.4f}{stopped} | {row["J2"]:.4f} | {row["J3_mm"]:.4f}'
                cells.append(f'{indices} | {row["velocity_saturated_steps"]}')
            lines.append(f'| {case.scale:g} x {case.title} | passive {damper} | ' + ' | '.join(cells) + ' |')
    if 'saturation' in figures:
        lines += ['', f'![velocity saturation]({figures["saturation"]})']
    return [*lines, '']


def _comparison_section(reproduction: Reproduction, figures: dict[str, Path]) -> list[str]:
    names = [c.value for c in COMPENSATORS]
    lines = [
        '## Every compensator on the same runs: J1 (delay in ms by cross-correlation)',
        '',
        '`*`: stopped by an interlock (the fault is in results.csv).',
        '',
        '| setup | record | damper | ' + ' | '.join(names) + ' |',
        '|---|---|---|' + '---|' * len(names),
    ]
    for setup in reproduction.setups:
        for case in RECORDS:
            for damper in ('on', 'off'):
                cells = []
                for name in names:
                    row = find_run(reproduction.runs, setup=setup, record=case.name, damper=damper, compensator=name)
                    cells.append(f'{row["J1"]:.4f} ({row["delay_ms"]:.1f}){"*" if row["fault"] else ""}')
                lines.append(f'| {setup} | {case.name} | {damper} | ' + ' | '.join(cells) + ' |')
    lines += [
        '',
        "Each compensator's tuning, by its own procedure (`riac tune --compensator NAME`), beside its J1 on "
        '0.5 x El Centro, damper on:',
        '',
        '| setup | compensator | tuning | J1 |',
        '|---|---|---|---|',
    ]
    for setup, study in reproduction.setups.items():
        values = study.design.config.values()
        for compensator in COMPENSATORS:
            name = compensator.value
            row = find_run(reproduction.runs, setup=setup, record='elcentro', damper='on', compensator=name)
            keys = ', '.join(f'{key} {values[key]:g}' for key in TUNING_KEYS[compensator])
            lines.append(f'| {setup} | {compensator.value} | {keys} | {row["J1"]:.4f} |')
    return [*lines, '', f'![J1 of every compensator]({figures["table3"]})', '']


#: The keys that tune each compensator (the riac_controller section), shown beside its J1.
TUNING_KEYS: Mapping[Compensator, tuple[str, ...]] = {
    Compensator.RIAC: ('hinf.gamma_factor', 'lqe.process_noise', 'feedforward.delay'),
    Compensator.HINF: ('hinf.gamma_factor',),
    Compensator.HINF_LQE: ('hinf.gamma_factor', 'lqe.process_noise'),
    Compensator.INVERSE_COMPENSATION: ('inverse_compensation.delay',),
    Compensator.POLYNOMIAL_EXTRAPOLATION: ('polynomial_extrapolation.delay', 'polynomial_extrapolation.order'),
    Compensator.ATS: ('ats.delay', 'ats.amplitude', 'ats.window'),
    Compensator.MODEL_BASED: ('model_based.filter_frequency', 'model_based.feedback_gain'),
    Compensator.NONE: (),
}


def _ranges() -> str:
    """The Monte Carlo's ranges in words: ``physical.mass x0.9-1.1, ...``."""
    return ', '.join(f'{key} x{low:g}-{high:g}' for key, (low, high) in {**PHYSICAL_RANGES, **SPECIMEN_RANGES}.items())


def _monte_carlo_section(reproduction: Reproduction, figures: dict[str, Path]) -> list[str]:
    options = reproduction.options
    lines = [
        '## Monte Carlo over plant uncertainty: the spread of J1',
        '',
        f'{options.monte_carlo_samples} drawn rigs per setup, 0.5 x El Centro, damper passive on. Each sample '
        "multiplies every physical parameter of the setup's actuator (Eq. 2-9, its physical form) and the "
        'stiffness and damping parameters of its MR damper by a factor drawn log-uniformly in its range '
        f'(CHOSEN, seed {options.seed}): {_ranges()}. Every drawn rig is run; the controllers keep the nominal '
        'design and tuning. "unstable bare": the nominal controller around the bare drawn actuator (linear, no '
        'damper) has a pole outside the unit circle; the run still has the damper attached.',
        '',
        '| setup | compensator | completed / samples | stopped by an interlock | '
        'unstable bare | J1 median | J1 5 % | J1 95 % |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for setup in reproduction.setups:
        for compensator in COMPENSATORS:
            s = monte_carlo_spread(reproduction.monte_carlo, setup, compensator.value)
            lines.append(
                f'| {setup} | {compensator.value} | {s["completed"]} / {s["samples"]} | '
                f'{s["stopped"]} | '
                f'{s["unstable_bare"]} | {s["median"]:.4f} | {s["q05"]:.4f} | {s["q95"]:.4f} |'
            )
    return [*lines, '', f'![Monte Carlo]({figures["monte_carlo"]})', '']


def _differences_section(reproduction: Reproduction) -> list[str]:
    demanded = [
        float(np.max(np.abs(np.gradient(h.x_d, 1.0 / h.sample_rate))))
        for h in reproduction.saturation_histories.values()
    ]
    stopped = [
        f'{row["setup"]} {row["record"]} {row["damper"]} {row["compensator"]}'
        for row in reproduction.runs
        if row.get('fault') and row['compensator'] in {'riac', 'hinf', 'hinf_lqe'}
    ]
    lines = [
        '## Where ours differ from the paper, and why',
        '',
        "- Table III: the paper's values did not survive extraction, so there is nothing to put beside ours; its "
        'statements are checked instead (passive on better than off in setup A, velocity saturation there).',
        f"- Setup A passive off: the desired velocity x_d' reaches {1e3 * max(demanded, default=0.0):.0f} mm/s, "
        'the valve gives 90 mm/s (INFERRED). The paper saw the saturation and ran through it; here the '
        "controller's anti-windup (antiwindup.rate_limit, riac_ros/control/anti_windup.py) carries the integrating "
        'loops through it. '
        + (
            f'{len(stopped)} feedback run(s) still ran into an interlock and are left out of the RIAC-below-'
            f'H-infinity claim: {", ".join(stopped)}.'
            if stopped
            else 'Every run finished; the error while the valve saturates is in J1.'
        ),
        "- Setup A's loop shape was redesigned (params/setup_a.yaml: the reconstructed Eq. 34 had a 6.9 % static "
        "error), so its residual delay is 5.7 ms, not the 1.5 ms inferred for the paper's W.",
        '- Setup B damper on: the simulator puts a passive damper on the Eq. 35 actuator; identified, that plant '
        "differs from the paper's Eq. 36 (a passive load cannot speed an actuator up).",
        "- Fig. 6: the paper's three W are not given; ours are chosen to meet the tracking bands its text names.",
    ]
    study = reproduction.setups.get('setup_b')
    if study is not None and max(study.bare_actuator_radius.values()) >= 1.0:
        lines.append(
            f'- Setup B: the nominal design on the average plant Eq. 37, closed around the bare Eq. 35 actuator '
            f'without the damper, has |z| up to {max(study.bare_actuator_radius.values()):.3f}: unstable. On the '
            'simulated rig without the damper it settles into a limit cycle near 99 Hz at the velocity limit. With '
            'the damper attached (every RTHS and the noise runs here) the loop is stable. The paper designed on '
            'Eq. 37 for both the damper-off and the damper-on plants; here the damper is part of what keeps it stable.'
        )
    return [*lines, '']
