"""``riac identify``: the paper's design stage 1 on the rig (Fig. 8, 10, 11).

Drives the rig (simulated: the ``actuator`` and ``mr_damper`` sections) with band-limited white
noise per the ``identification`` section, at an amplitude a probe has found safe (within
``identification.limit_fraction`` of the actuator's limits), fits the plant, writes the measured
FRF (``frf.csv``, for ``riac design --frf``) and plots measured vs fitted and the noise PSD (with
``--out``), and prints the controller's ``plant.numerator`` / ``plant.denominator`` as
``riac_controller`` parameter YAML (or, with ``--json``, the numbers). Where the measurement
departs from the fit by more than 3 dB (a mode the fit misses) it says so (``residual_peaks``).
"""

from __future__ import annotations

import argparse
import sys

from actuator_sim.identification import IdentificationConfig, IdentificationLimitError, identify, response_errors
from actuator_sim.interlocks import InterlockConfig
from actuator_sim.rig import SimulatedRig
from riac_msgs_py.frf import MeasuredFrf, write_frf
from riac_msgs_py.parameters import format_yaml_section
from riac_ros.cli.common import add_json_argument, add_out_argument, add_params_argument, emit, parameter_set, progress
from riac_ros.studies.acceptance import IDENTIFICATION_BAND

HELP = 'identify the actuator plant: BLWN in, Welch H1 FRF, fourth-order fit, controller YAML out'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--params``, ``--json``, ``--out``."""
    add_params_argument(parser)
    add_json_argument(parser)
    add_out_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Identify, plot, print; 0 on success, 1 when the test cannot stay within the actuator's limits."""
    parameters = parameter_set(args)
    config = IdentificationConfig.from_parameters(parameters)
    rig = SimulatedRig.from_parameters(parameters, damper=config.damper)
    InterlockConfig.from_parameters(parameters)  # the file's interlock values are checked before the rig moves
    progress(
        f'riac identify: BLWN {1e3 * config.amplitude:g} mm RMS to {config.bandwidth:g} Hz for '
        f'{config.duration:g} s, damper {"on" if config.damper else "off"}'
    )
    try:
        result = identify(rig, config)
    except IdentificationLimitError as exc:
        print(f'riac identify: {exc}', file=sys.stderr)
        return 1
    if result.amplitude < config.amplitude:
        progress(
            f'riac identify: the probe predicts the limits at {1e3 * config.amplitude:g} mm; ran at '
            f'{1e3 * result.amplitude:.4g} mm RMS (identification.limit_fraction {config.limit_fraction:g})'
        )
    summary = result.summary(IDENTIFICATION_BAND)
    true_plant = rig.actuator.config.plant
    magnitude, phase = response_errors(
        result.fit.frequency_response(result.frequency),
        true_plant.frequency_response(result.frequency),
        result.frequency,
        IDENTIFICATION_BAND,
    )
    summary['max_magnitude_error_vs_true_plant'] = magnitude
    summary['max_phase_error_deg_vs_true_plant'] = phase
    controller_yaml = format_yaml_section(
        'riac_controller',
        {'plant.numerator': result.fit.numerator, 'plant.denominator': result.fit.denominator},
        ['plant.numerator', 'plant.denominator'],
    )
    summary['yaml'] = controller_yaml
    if args.out is not None:
        from riac_ros.studies.lab_plots import plot_frf, plot_noise_psd

        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'identified_plant.yaml').write_text(controller_yaml, encoding='utf-8')
        measured = MeasuredFrf(result.frequency, result.response, result.coherence, 'riac identify')
        summary['frf'] = str(write_frf(args.out / 'frf.csv', measured))
        summary['plots'] = [str(plot_frf(result, args.out / 'identify_frf.png'))]
        if len(result.noise_psd):
            summary['plots'].append(str(plot_noise_psd(result, args.out / 'identify_noise_psd.png')))
    lines = [
        f'# riac identify: fit error {result.fit.fit_error:.4g}; to {IDENTIFICATION_BAND:g} Hz the fit is within '
        f'{100 * summary["max_magnitude_error_vs_measured"]:.2f} % and '
        f'{summary["max_phase_error_deg_vs_measured"]:.2f} deg of the measured FRF',
        f"# and within {100 * magnitude:.2f} % and {phase:.2f} deg of the simulator's damper-off plant "
        '(actuator plant.numerator / plant.denominator)',
    ]
    for peak in summary['residual_peaks']:
        lines.append(
            f'# WARNING: at {peak["frequency_hz"]:.4g} Hz the measured FRF is {peak["ratio"]:.3g} x the fit '
            '(a mode the fit misses: raise fit.denominator_order, or check the design with riac design --frf)'
        )
    emit(args, summary, '\n'.join(lines) + '\n' + controller_yaml.rstrip())
    return 0
