"""The fault campaign (riac_ros/studies/fault_campaign.py): every scenario's outcome, and the checks themselves.

The quick campaign (ten short lockstep ROS runs, two of them one process per node) runs once per
module; each scenario's test then asserts its outcome. The checks are also fed records that break
them, so that a passing campaign means something.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip('rclpy')

from actuator_sim.bridge.protocol import CommandFlag
from riac_msgs_py.status import PACING_NODE, NodeName
from riac_ros.cli.faults import BAD_INPUT, SUPERVISION, markdown
from riac_ros.studies.fault_campaign import (
    RATE_TOLERANCE,
    SCENARIOS,
    Outcome,
    campaign_parameters,
    check_target_log,
    gap_free_length,
    interlock_settings,
    run_campaign,
)

#: Watchdogs of 0.5 s: run alone, not beside other tests (scripts/test).
pytestmark = [pytest.mark.ros, pytest.mark.serial]

BY_NAME = {scenario.name: scenario for scenario in SCENARIOS}


@pytest.fixture(scope='module')
def campaign(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Outcome]:
    out = tmp_path_factory.mktemp('faults')
    return {outcome.scenario.name: outcome for outcome in run_campaign(quick=True, out=out)}


@pytest.mark.parametrize('name', list(BY_NAME))
def test_scenario_outcome(campaign: dict[str, Outcome], name: str) -> None:
    outcome = campaign[name]
    assert outcome.passed, outcome.failures
    interlock = interlock_settings(campaign_parameters(['setup_a'], 1.0), NodeName.ACTUATOR)
    assert outcome.max_x_c <= interlock.stroke
    if outcome.scenario.expect is None:
        assert outcome.fault is None
        assert outcome.reporters == []
    else:
        assert outcome.fault is not None
        # the ramp went somewhere: the fault comes where the record has moved the actuator by ~2 mm,
        # except a signal to the riac process, which stops the run where the signal's wall-clock latency
        # lets it (anywhere along the record)
        assert outcome.ramp_steps > (0 if outcome.scenario.signal_run else 50)
        assert outcome.max_ramp_rate <= interlock.safe_rate * (1 + RATE_TOLERANCE)
        assert outcome.complete_to >= outcome.at
        assert PACING_NODE in outcome.reporters


def test_bridge_swap_gives_the_same_j1_bit_for_bit(campaign: dict[str, Outcome]) -> None:
    assert math.isfinite(campaign['clean_sim'].J1)
    assert campaign['clean_bridge'].J1 == campaign['clean_sim'].J1
    assert campaign['bridge_malformed'].J1 == campaign['clean_sim'].J1  # dropped, never applied
    assert campaign['bridge_spoofed'].J1 == campaign['clean_sim'].J1


def test_killed_node_cannot_report_but_every_other_does(campaign: dict[str, Outcome]) -> None:
    assert NodeName.MR_DAMPER not in campaign['damper_killed'].reporters
    assert set(campaign['controller_stalled'].reporters) >= {
        NodeName.RIAC_CONTROLLER,
        NodeName.ACTUATOR,
        NodeName.RECORDER,
    }


def test_stroke_step_never_reaches_the_actuator(campaign: dict[str, Outcome]) -> None:
    outcome = campaign['stroke_step']
    assert outcome.fault is not None
    assert 'stroke 0.2 m' in outcome.fault
    assert outcome.max_x_c < 0.01  # the 0.2 m command was refused; the test never moved past a few mm


def test_table_has_a_row_per_scenario(campaign: dict[str, Outcome]) -> None:
    table = markdown([o.row() for o in campaign.values()], command='riac faults --quick', files=['setup_a'])
    campaign_table = table.split(BAD_INPUT[0])[0]
    assert BAD_INPUT[0] in table
    assert SUPERVISION[0] in table
    rows = [line for line in campaign_table.splitlines() if line.startswith('| ') and 'how injected' not in line]
    assert len(rows) == len(SCENARIOS)
    assert f'{len(SCENARIOS)} of {len(SCENARIOS)} scenarios pass' in table


def test_gap_free_length_sees_gaps_and_repeats() -> None:
    assert gap_free_length(np.array([2, 0, 1])) == 3
    assert gap_free_length(np.array([0, 1, 3])) == -1
    assert gap_free_length(np.array([0, 1, 1, 2])) == -1
    assert gap_free_length(np.array([], dtype=np.int64)) == 0


def test_target_log_check_catches_a_fast_ramp_and_the_stroke(tmp_path: Path) -> None:
    interlock = interlock_settings(campaign_parameters(['setup_a'], 1.0), NodeName.ACTUATOR)
    step = interlock.safe_rate / interlock.sample_rate
    ramp = [max(0.0, 2e-3 - k * step) for k in range(round(2e-3 / step) + 3)]  # down to the safe position, 0

    def judged(x_c: list[float]) -> list[str]:
        log = tmp_path / 'target.csv'
        lines = ['sequence,step,x_c,flags,x_m,f_e,status']
        flags = [0] * 5 + [int(CommandFlag.RAMP)] * (len(x_c) - 5)
        lines += [f'{i},{i},{x!r},{f},0.0,0.0,1' for i, (x, f) in enumerate(zip(x_c, flags, strict=True))]
        log.write_text('\n'.join(lines) + '\n')
        outcome = Outcome(BY_NAME['target_silent'], 0)
        check_target_log(outcome, interlock, log)
        return outcome.failures

    assert judged([2e-3] * 5 + ramp[1:]) == []
    assert any('ramped at' in f for f in judged([2e-3] * 5 + [x - 5 * step for x in ramp[1:]]))
    assert any('past the stroke' in f for f in judged([2e-3] * 4 + [0.2] + ramp[1:]))
    assert any('not at the safe position' in f for f in judged([2e-3] * 5 + ramp[1:10]))


def test_cli_parser_knows_the_campaign_options() -> None:
    from riac_ros.cli import build_parser

    args = build_parser(['faults']).parse_args(['faults', '--quick', '--json', '--scenario', 'nan_force'])
    assert isinstance(args, argparse.Namespace)
    assert args.quick
    assert args.json
    assert args.scenario == ['nan_force']
