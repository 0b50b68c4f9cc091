"""The reference target over loopback UDP, driven by the bridge's link (no ROS).

Every socket is on 127.0.0.1; every wait has a timeout; every target stops by itself.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from actuator_sim.bridge.link import BridgeLink, BridgeLinkConfig, Plausibility
from actuator_sim.bridge.predictor import PredictorConfig
from actuator_sim.bridge.protocol import (
    CommandFlag,
    DropReason,
    TargetStatus,
    encode_command,
    free_port,
    generate_key,
    parse_address,
    write_key,
)
from actuator_sim.bridge.target import LOG_FLUSH_INTERVAL, LOG_HEADER, Fault, ReferenceTarget, target_interlock
from actuator_sim.interlocks import Interlock
from actuator_sim.rig import SimulatedRig
from riac_msgs_py.parameters import load_parameter_files
from riac_ros.cli.reference_target import main

#: Real time over UDP on this host's clock: run alone, not beside other tests (scripts/test).
pytestmark = pytest.mark.serial

LOOPBACK = '127.0.0.1'
FS = 1024.0
KEY = generate_key()
PLAUSIBLE = Plausibility(0.125, 1.0e4, 0.5, FS)


def link_config(
    target: tuple[str, int], port: int, realtime: bool = False, timeout: float = 2.0, lost_limit: int = 8
) -> BridgeLinkConfig:
    """The host's link settings as a bridge node's file gives them, with the module's key in a file."""
    key_file = Path(tempfile.gettempdir()) / f'riac-test-{os.getpid()}.key'
    if not key_file.exists():
        write_key(key_file, KEY)
    return BridgeLinkConfig.from_values(
        {
            'sample_rate': FS,
            'timing.mode': 'realtime' if realtime else 'lockstep',
            'bridge.target_host': target[0],
            'bridge.target_port': target[1],
            'bridge.bind_host': LOOPBACK,
            'bridge.bind_port': port,
            'bridge.link_timeout': timeout,
            'bridge.key_file': str(key_file),
            'bridge.lost_limit': lost_limit,
            'bridge.plausible.displacement': PLAUSIBLE.displacement,
            'bridge.plausible.force': PLAUSIBLE.force,
            'bridge.plausible.rate': PLAUSIBLE.rate,
        }
    )


def make_rig() -> SimulatedRig:
    return SimulatedRig.from_parameters(load_parameter_files(['setup_a']))


def sine(steps: int, amplitude: float = 0.002, frequency: float = 2.0) -> np.ndarray:
    return amplitude * np.sin(2 * np.pi * frequency * np.arange(steps) / FS)


class Served:
    """A reference target serving in a thread, and a link to it."""

    def __init__(self, target: ReferenceTarget, link_timeout: float = 2.0) -> None:
        self.target = target
        self.link = BridgeLink(link_config(target.address, target.receiver.peer[1], timeout=link_timeout))
        self.thread = threading.Thread(target=target.serve, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.target.stop()
        self.thread.join(timeout=5.0)
        self.link.close()
        self.target.close()
        assert not self.thread.is_alive()


@pytest.fixture
def serve() -> Iterator[type[Served]]:
    started: list[Served] = []

    class Tracked(Served):
        def __init__(self, target: ReferenceTarget, link_timeout: float = 2.0) -> None:
            super().__init__(target, link_timeout)
            started.append(self)

    yield Tracked
    for served in started:
        served.close()


def new_target(**options: Any) -> ReferenceTarget:
    options.setdefault('idle_timeout', 5.0)
    return ReferenceTarget(make_rig(), key=KEY, peer=(LOOPBACK, free_port()), bind=(LOOPBACK, 0), **options)


def test_lockstep_answers_each_command_with_the_rig_of_that_step(serve: type[Served]) -> None:
    served = serve(new_target(record=True))
    x_c = sine(400)
    reference = make_rig()  # the same rig, stepped directly: the bridge path must not change a bit
    for step, value in enumerate(x_c):
        assert served.link.exchange(step, float(value)), served.link.failure
        m = served.link.measurement
        assert m.step == step
        assert (m.x_m, m.f_e) == reference.step(float(value))
        assert m.status & TargetStatus.RUNNING
        assert not m.status & TargetStatus.CLOCK_MASTER
    assert served.link.stats.dropped == 0
    assert served.link.stats.accepted == 400
    assert [row[2] for row in served.target.log] == x_c.tolist()


# Each extra-datagram fault and the reason the host must drop it for.
EXTRA = {
    'garbage': DropReason.MAGIC,
    'corrupt': DropReason.TAG,
    'forged': DropReason.TAG,
    'short': DropReason.SHORT,
    'long': DropReason.LONG,
    'duplicate': DropReason.DUPLICATE,
    'replay': DropReason.OUT_OF_ORDER,
    'future_step': DropReason.STEP,
    'spoof': DropReason.ADDRESS,
}


@pytest.mark.parametrize('kind', sorted(EXTRA))
def test_malformed_and_spoofed_answers_are_counted_and_never_applied(serve: type[Served], kind: str) -> None:
    served = serve(new_target(faults=[Fault(kind, 10, 20)]))
    x_c = sine(60)
    reference = make_rig()
    for step, value in enumerate(x_c):
        assert served.link.exchange(step, float(value)), served.link.failure
        assert (served.link.measurement.x_m, served.link.measurement.f_e) == reference.step(float(value))
    drops = served.link.stats.drops
    assert drops[EXTRA[kind]] == 20
    assert served.link.stats.dropped == 20
    assert served.link.stats.accepted == 60


def test_target_going_silent_is_a_link_timeout(serve: type[Served]) -> None:
    served = serve(new_target(faults=[Fault('silent', 50)]), link_timeout=0.2)
    for step in range(50):
        assert served.link.exchange(step, 0.0)
    started = time.perf_counter()
    assert not served.link.exchange(50, 0.0)
    assert time.perf_counter() - started >= 0.2
    assert 'link timeout' in served.link.failure
    assert 'step 50' in served.link.failure


def test_nan_from_the_target_arrives_as_nan(serve: type[Served]) -> None:
    served = serve(new_target(faults=[Fault('nan', 5, 1)]))
    values = []
    for step in range(7):
        assert served.link.exchange(step, 0.0)
        values.append(served.link.measurement.x_m)
    assert math.isnan(values[5])
    assert all(math.isfinite(v) for i, v in enumerate(values) if i != 5)


def test_commands_from_another_address_are_dropped_by_the_target(serve: type[Served]) -> None:
    target = new_target(record=True)
    served = serve(target)
    assert served.link.exchange(0, 0.001)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as intruder:
        intruder.bind((LOOPBACK, 0))
        intruder.sendto(encode_command(KEY, 100, 1, 0.09), target.address)
        time.sleep(0.05)
    assert served.link.exchange(1, 0.0015)
    assert [row[2] for row in target.log] == [0.001, 0.0015]
    assert target.receiver.stats.drops[DropReason.ADDRESS] == 1


def test_abort_flag_makes_the_target_ramp_by_itself(serve: type[Served]) -> None:
    target = new_target(record=True, safe_rate=0.005)
    served = serve(target)
    steps = 0
    for value in np.linspace(0.0, 0.004, 200):
        assert served.link.exchange(steps, float(value))
        steps += 1
    assert served.link.exchange(steps, 0.004, CommandFlag.ABORT)
    for _ in range(2000):
        steps += 1
        assert served.link.exchange(steps, 0.05)  # ignored: the target ramps on its own
        if target.interlock.ramp_done:
            break
    status = served.link.measurement.status
    assert status & TargetStatus.INTERLOCK
    assert status & TargetStatus.RAMPING
    ramp = np.array([row[2] for row in target.log[200:]])
    assert ramp[-1] == 0.0
    assert np.max(np.abs(np.diff(ramp))) * FS <= 0.005 * (1 + 1e-9)


def test_bridge_ramp_reaches_the_safe_position_within_its_rate(serve: type[Served]) -> None:
    target = new_target(record=True)
    served = serve(target)
    interlock = Interlock(target_interlock(make_rig(), 0.02).config)  # a 20 mm/s ramp to zero
    for step, value in enumerate(np.linspace(0.0, 0.003, 300)):
        assert served.link.exchange(step, interlock.filter(float(value)))
    interlock.trip('test')
    sent = served.link.run_ramp(interlock, 300)
    assert interlock.ramp_done
    served.thread.join(timeout=5.0)
    assert target.summary.exit_reason == 'end of run'
    applied = np.array([row[2] for row in target.log])
    assert len(applied) == 300 + sent + 1
    assert applied[-1] == 0.0
    assert np.max(np.abs(np.diff(applied[299:]))) * FS <= 0.02 * (1 + 1e-9)
    assert target.log[-1][3] & CommandFlag.END


def test_idle_target_stops_by_itself() -> None:
    target = new_target(idle_timeout=0.2)
    started = time.perf_counter()
    summary = target.serve()
    target.close()
    assert 'idle' in summary.exit_reason
    assert time.perf_counter() - started < 5.0


# --- the program -------------------------------------------------------------------------------------
@contextmanager
def program(
    *options: str, realtime: bool = False, tmp: Path, lost_limit: int = 8, relay_to: bool = False
) -> Iterator[tuple[subprocess.Popen[str], BridgeLink]]:
    """``riac-reference-target`` in a process of its own, and a link to it; both ended on exit."""
    key_file = tmp / 'run.key'
    if not key_file.exists():
        write_key(key_file, KEY)
    port = free_port()
    command = [sys.executable, '-m', 'riac_ros.cli.reference_target', '--params', 'setup_a', '--bind', f'{LOOPBACK}:0']
    command += ['--peer', f'{LOOPBACK}:{port}', '--key-file', str(key_file)]
    process = subprocess.Popen([*command, *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    link: BridgeLink | None = None
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        assert 'listening on' in line, process.stderr.read() if process.stderr else line
        address = parse_address(line.split('listening on ')[1].split()[0])
        link = BridgeLink(link_config(address, port, realtime, lost_limit=lost_limit))
        yield process, link
    finally:
        if link is not None:
            link.close()
        if process.poll() is None:
            process.kill()
        process.communicate(timeout=5)


def test_program_realtime_is_the_clock_master(tmp_path: Path) -> None:
    # a hold horizon of 100 s: this test is about the clock, not about a loaded machine's stalls
    options = ('--mode', 'realtime', '--idle-timeout', '5', '--hold-ticks', '100000')
    with program(*options, realtime=True, tmp=tmp_path) as (process, link):
        for step, value in enumerate(sine(300)):
            assert link.exchange(step, float(value)), link.failure
            assert link.measurement.status & TargetStatus.CLOCK_MASTER
            assert link.measurement.step == step
        link.end(300, float(sine(301)[-1]))
        out, _ = process.communicate(timeout=20)
    assert process.returncode == 0, out
    assert 'end of run' in out
    assert link.stats.dropped == 0
    counters = link.latest.counters
    assert counters.fresh + counters.predicted + counters.held >= 300


def test_program_realtime_target_faults_by_itself_past_its_horizon(tmp_path: Path) -> None:
    options = ('--mode', 'realtime', '--predict-ticks', '8', '--hold-ticks', '8', '--idle-timeout', '1.0')
    with program(*options, '--log', str(tmp_path / 'log.csv'), realtime=True, tmp=tmp_path) as (process, link):
        for step, value in enumerate(np.linspace(0.0, 0.004, 200)):
            assert link.exchange(step, float(value))
        deadline = time.perf_counter() + 10.0
        while not link.last_status & TargetStatus.INTERLOCK and time.perf_counter() < deadline:
            link.poll(0.05)
        assert link.last_status & TargetStatus.INTERLOCK
        assert link.last_status & TargetStatus.HELD
        out, _ = process.communicate(timeout=20)
    assert process.returncode == 1
    assert 'no command for 17 ticks' in out
    assert 'idle' in out
    applied = np.array([float(row.split(',')[2]) for row in (tmp_path / 'log.csv').read_text().splitlines()[1:]])
    assert np.max(np.abs(np.diff(applied))) * FS <= 0.09  # the ramp (and the hold) within the actuator's velocity
    assert applied[-1] == 0.0


def test_program_writes_its_log(tmp_path: Path) -> None:
    log = tmp_path / 'target.csv'
    with program('--log', str(log), '--idle-timeout', '5', tmp=tmp_path) as (process, link):
        for step in range(5):
            assert link.exchange(step, 0.0001 * step)
        link.end(5, 0.0004)
        process.communicate(timeout=20)
    rows = log.read_text().splitlines()
    assert rows[0] == 'sequence,step,x_c,flags,x_m,f_e,status'
    assert len(rows) == 1 + 6


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_program_writes_its_log_on_a_signal_even_with_sigint_ignored(tmp_path: Path, signum: int) -> None:
    log = tmp_path / 'target.csv'
    ignore = lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)  # noqa: E731  (as under nohup or &)
    key_file = tmp_path / 'run.key'
    write_key(key_file, KEY)
    port = free_port()
    command = [sys.executable, '-m', 'riac_ros.cli.reference_target', '--params', 'setup_a', '--bind', f'{LOOPBACK}:0']
    command += ['--peer', f'{LOOPBACK}:{port}', '--key-file', str(key_file), '--log', str(log)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, preexec_fn=ignore)
    assert process.stdout is not None
    address = parse_address(process.stdout.readline().split('listening on ')[1].split()[0])
    link = BridgeLink(link_config(address, port))
    try:
        for step in range(5):
            assert link.exchange(step, 0.0001 * step)
        process.send_signal(signum)
        out, _ = process.communicate(timeout=10)
    finally:
        link.close()
        if process.poll() is None:
            process.kill()
    assert 'stopped' in out
    assert len(log.read_text().splitlines()) == 1 + 5


def test_program_killed_by_sigkill_leaves_its_log_but_the_last_flush_interval(tmp_path: Path) -> None:
    log = tmp_path / 'target.csv'
    steps = 400
    with program('--log', str(log), '--idle-timeout', '5', tmp=tmp_path) as (process, link):
        for step, value in enumerate(sine(steps)):
            assert link.exchange(step, float(value)), link.failure
        time.sleep(2.0 * LOG_FLUSH_INTERVAL)  # the target waits for the next command: its log is flushed
        process.kill()
        process.wait(timeout=10)
    assert process.returncode == -signal.SIGKILL
    rows = log.read_text().splitlines()
    assert rows[0] == LOG_HEADER
    applied = [float(row.split(',')[2]) for row in rows[1:]]
    assert applied == sine(steps).tolist()


def test_program_refuses_nan_and_absurd_commands_and_keeps_serving(tmp_path: Path) -> None:
    with program('--log', str(tmp_path / 'log.csv'), '--idle-timeout', '5', tmp=tmp_path) as (process, link):
        assert link.exchange(0, 0.001)
        for step, bad in enumerate((math.nan, math.inf, -math.inf, 0.5, 0.01), start=1):  # 0.01 m in one step: 10 m/s
            assert link.exchange(step, bad)
            assert link.measurement.status & TargetStatus.REFUSED
            assert link.measurement.x_m == link.measurement.x_m  # the last measurement, never NaN
        assert link.exchange(6, 0.0011)
        assert not link.measurement.status & TargetStatus.REFUSED
        assert link.latest.counters.refused == 5
        link.end(7, 0.0011)
        out, _ = process.communicate(timeout=20)
    assert process.returncode == 0
    assert '5 refused' in out
    applied = [float(row.split(',')[2]) for row in (tmp_path / 'log.csv').read_text().splitlines()[1:]]
    assert applied == [0.001, 0.0011, 0.0011]


def test_program_survives_a_flood_of_junk_and_forgeries(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    other = generate_key()
    with program('--idle-timeout', '5', tmp=tmp_path) as (process, link):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as intruder:
            intruder.bind((LOOPBACK, 0))
            for step, value in enumerate(sine(400)):
                for size in (0, 1, 39, 40, 41, 68, 1500):  # random bytes of every size, from another port
                    intruder.sendto(rng.bytes(size), link.config.target)
                # from the peer's own address: random bytes, another key, a valid-tag replay
                link._socket.sendto(rng.bytes(40), link.config.target)
                link._socket.sendto(encode_command(other, 10**6 + step, step, 0.09), link.config.target)
                assert link.exchange(step, float(value)), link.failure
        link.end(400, float(sine(400)[-1]))
        out, _ = process.communicate(timeout=20)
    assert process.returncode == 0, out
    assert 'end of run' in out
    assert 'address 2800' in out
    assert 'tag 400' in out


class Relay:
    """A UDP relay between the link and the target that drops every ``every``-th datagram each way."""

    def __init__(self, host_port: int, every: int) -> None:
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind((LOOPBACK, 0))
        self.socket.settimeout(0.05)
        self.address: tuple[str, int] = self.socket.getsockname()
        self.target = self.address
        self.host = (LOOPBACK, host_port)
        self.every = every
        self.dropped = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)

    def start(self, target: tuple[str, int]) -> None:
        self.target = target
        self.thread.start()

    def run(self) -> None:
        count = 0
        while not self.stop.is_set():
            try:
                data, address = self.socket.recvfrom(2048)
            except TimeoutError:
                continue
            count += 1
            if count % self.every == 0:
                self.dropped += 1
                continue
            self.socket.sendto(data, self.target if address == self.host else self.host)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2.0)
        self.socket.close()


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_lost_datagrams_are_tolerated_and_counted(mode: str) -> None:
    rig_reference = make_rig()
    host_port = free_port()
    relay = Relay(host_port, every=17)
    horizon = PredictorConfig(hold_ticks=4096)  # about the losses, not about a loaded machine's stalls
    target = ReferenceTarget(
        make_rig(), key=KEY, peer=relay.address, mode=mode, predictor=horizon, idle_timeout=5.0, record=True
    )
    relay.start(target.address)
    link = BridgeLink(link_config(relay.address, host_port, mode == 'realtime', timeout=1.0))
    thread = threading.Thread(target=target.serve, daemon=True)
    thread.start()
    try:
        x_c = sine(600)
        for step, value in enumerate(x_c):
            assert link.exchange(step, float(value)), link.failure
            if mode == 'lockstep':  # resent commands are answered again, never stepped twice
                assert (link.measurement.x_m, link.measurement.f_e) == rig_reference.step(float(value))
        for extra in range(3):  # the relay may drop the end too; at the last command, so nothing moves after it
            link.end(600 + extra, float(x_c[-1]))
        thread.join(timeout=10.0)
    finally:
        relay.close()
        link.close()
        target.close()
    assert relay.dropped > 30
    assert target.summary.exit_reason == 'end of run'
    if mode == 'lockstep':
        assert link.resent >= relay.dropped - 1
        assert target.summary.steps == 601
    else:
        assert link.stats.lost + target.receiver.stats.lost >= relay.dropped - 2
        assert target.summary.ticks['fault'] == 0


@pytest.mark.parametrize(
    ('options', 'named'),
    [
        (['--bind', 'nowhere', '--peer', '127.0.0.1:1'], '--bind'),
        (['--peer', '127.0.0.1:99999'], '--peer'),
        (['--peer', '127.0.0.1:1', '--fault', 'melt:3'], '--fault'),
        (['--peer', '127.0.0.1:1', '--params', '/nonexistent/setup.yaml'], 'setup.yaml'),
        (['--peer', '127.0.0.1:1', '--predict-order', '7'], 'order'),
    ],
)
def test_bad_options_are_refused_naming_them(
    options: list[str], named: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    key_file = write_key(tmp_path / 'run.key', KEY)
    assert main([*options, '--key-file', str(key_file)]) == 2
    assert named in capsys.readouterr().err


def test_a_bad_key_file_is_refused_without_showing_it(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    secret = tmp_path / 'secret.key'
    secret.write_text('s3cr3t-but-not-hex')
    assert main(['--peer', '127.0.0.1:1', '--key-file', str(secret)]) == 2
    err = capsys.readouterr().err
    assert '--key-file' in err
    assert 's3cr3t' not in err


@pytest.mark.parametrize('mode', [0o600, 0o400, 0o640, 0o644, 0o606])
def test_a_key_file_open_to_others_is_warned_of_naming_its_mode(
    mode: int, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    key_file = write_key(tmp_path / 'run.key', KEY)
    key_file.chmod(mode)
    # a bad --fault ends the program after the key is read, before it serves
    assert main(['--peer', '127.0.0.1:1', '--key-file', str(key_file), '--fault', 'melt:3']) == 2
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if 'warning' in line]
    if mode & 0o077:
        assert warnings == [
            f'riac-reference-target: warning: --key-file: {str(key_file)!r} is open to others than its owner '
            f'(mode {mode:04o}): chmod 600 {key_file}'
        ]
    else:
        assert warnings == []
    assert KEY.hex() not in err
