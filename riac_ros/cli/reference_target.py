"""``riac-reference-target``: the simulated real-time target of the bridge, as a program of its own.

The target itself is :class:`actuator_sim.bridge.target.ReferenceTarget`; this module only parses
the command line, builds it, serves, and prints its summary. SIGINT, SIGTERM and SIGHUP end the
serving cleanly (also where SIGINT was ignored, as under ``nohup`` or ``&``). The log is written
as the steps are applied: after SIGKILL it lacks at most the last
:data:`actuator_sim.bridge.target.LOG_FLUSH_INTERVAL` s.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from types import FrameType

from actuator_sim.bridge.predictor import PredictorConfig
from actuator_sim.bridge.protocol import key_file_exposure, load_key, parse_address
from actuator_sim.bridge.target import LOG_FLUSH_INTERVAL, MODES, Fault, ReferenceTarget
from actuator_sim.rig import SimulatedRig
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.parameters import load_parameter_files

#: The program's name, in its messages.
PROG = 'riac-reference-target'
#: The signals that end the serving cleanly.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def build_parser() -> argparse.ArgumentParser:
    """The options of ``riac-reference-target``."""
    defaults = PredictorConfig()
    parser = argparse.ArgumentParser(
        prog=PROG,
        description=ReferenceTarget.__doc__.split('\n\n')[0] if ReferenceTarget.__doc__ else None,
    )
    parser.add_argument('--params', nargs='+', default=[], metavar='FILE', help='parameter files (actuator, mr_damper)')
    parser.add_argument('--bind', default='127.0.0.1:25000', help='HOST:PORT to listen on (port 0: any)')
    parser.add_argument('--peer', required=True, help='HOST:PORT of the host (numeric): nothing else is accepted')
    parser.add_argument('--key-file', required=True, metavar='FILE', help="the run's key, hexadecimal digits")
    parser.add_argument('--mode', choices=MODES, default='lockstep')
    parser.add_argument('--no-damper', action='store_true', help='no specimen: the load cell reads zero force')
    parser.add_argument('--fault', action='append', default=[], metavar='KIND:AFTER[:COUNT]', help='inject a fault')
    parser.add_argument('--max-steps', type=int, default=1_000_000)
    parser.add_argument('--idle-timeout', type=float, default=10.0, help='s without a command before exiting')
    parser.add_argument('--predict-order', type=int, default=defaults.order, help='realtime: polynomial degree')
    parser.add_argument('--predict-ticks', type=int, default=defaults.predict_ticks, help='realtime: ticks predicted')
    parser.add_argument('--hold-ticks', type=int, default=defaults.hold_ticks, help='realtime: then ticks held')
    parser.add_argument('--correct-ticks', type=int, default=defaults.correct_ticks, help='realtime: blend ticks')
    parser.add_argument('--safe-rate', type=float, default=0.01, help='own safe-stop rate, m/s')
    parser.add_argument('--command-rate', type=float, default=1.0, help='largest command rate accepted, m/s')
    parser.add_argument(
        '--log', default=None, metavar='FILE', help=f'write every step as CSV, flushed every {LOG_FLUSH_INTERVAL:g} s'
    )
    return parser


def main(args: Sequence[str] | None = None) -> int:
    """``riac-reference-target --params FILE... --bind HOST:PORT --peer HOST:PORT --key-file FILE [--mode M]``.

    Returns 0 after a clean serving, 1 when the target's own interlock tripped, 2 for bad options.
    """
    options = build_parser().parse_args(list(sys.argv[1:] if args is None else args))
    try:
        bind = parse_address(options.bind, key='--bind')
        peer = parse_address(options.peer, key='--peer')
        key = load_key(options.key_file, key='--key-file')
        exposure = key_file_exposure(options.key_file, key='--key-file')
        if exposure is not None:
            print(f'{PROG}: warning: {exposure}', file=sys.stderr)
        faults = [Fault.parse(text) for text in options.fault]
        predictor = PredictorConfig(
            options.predict_order, options.predict_ticks, options.hold_ticks, options.correct_ticks
        )
        rig = SimulatedRig.from_parameters(load_parameter_files(options.params), damper=not options.no_damper)
    except (ParameterError, ValueError, OSError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    try:
        target = ReferenceTarget(
            rig,
            key=key,
            peer=peer,
            bind=bind,
            mode=options.mode,
            predictor=predictor,
            faults=faults,
            max_steps=options.max_steps,
            idle_timeout=options.idle_timeout,
            safe_rate=options.safe_rate,
            command_rate=options.command_rate,
            log_path=options.log,
        )
    except OSError as exc:
        # Binding the socket fails without a file name; opening the log (--log) fails with one.
        where = f'--bind {bind[0]}:{bind[1]}: cannot bind' if exc.filename is None else '--log'
        print(f'{PROG}: error: {where}: {exc}', file=sys.stderr)
        return 2
    except (ParameterError, ValueError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2

    def stop(_signum: int, _frame: FrameType | None) -> None:
        target.stop()

    for signum in STOP_SIGNALS:
        signal.signal(signum, stop)
    host, port = target.address
    print(f'riac-reference-target: listening on {host}:{port} ({options.mode}, {rig.sample_rate:g} Hz)', flush=True)
    try:
        summary = target.serve()
    finally:
        target.close()
    print(f'riac-reference-target: {summary.line()}', flush=True)
    return 1 if summary.tripped else 0


if __name__ == '__main__':
    sys.exit(main())
