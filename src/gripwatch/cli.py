"""The command line: ``gripwatch simulate | estimate | detect | report | demo | sweep | params``.

Parses arguments, calls the library, prints. No physics here: every subcommand is a thin
wrapper over a function of the Python API, so ``main(argv)`` is testable as a function and
returns the exit status (0 success, 1 bad input, 2 usage error).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path

from gripwatch import __version__

# gripwatch.scenarios.maneuvers.MANEUVERS' names, here so that the parser does not import the
# simulator (and numba) for --help; a test keeps the two equal
MANEUVER_NAMES = ("ramp-steer", "step-steer", "sine-dwell", "lane-change", "brake", "brake-turn",
                  "split-brake", "j-turn", "benign", "start-stop")


class CommandError(Exception):
    """A failure with a message for the user (bad input, unreadable file)."""


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C's KeyboardInterrupt would be, to take the same way out."""


def _raise_terminated(signum, frame):
    raise _Terminated()


def _number(text: str, *, positive: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or (positive and not value > 0.0):
        raise argparse.ArgumentTypeError(
            f"must be a finite number{' > 0' if positive else ''}, got {text!r}")
    return value


def _positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    return _number(text, positive=True)


def _finite(text: str) -> float:
    """An argparse type: a finite number."""
    return _number(text, positive=False)


def _count(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gripwatch",
        description="Tire forces, road friction and critical-situation warnings from a car's "
                    "standard sensors.")
    p.add_argument("--version", action="version", version=f"gripwatch {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a maneuver and write its sensor log")
    src = s.add_mutually_exclusive_group(required=True)
    src.add_argument("--maneuver", choices=MANEUVER_NAMES, help="a standard test maneuver")
    src.add_argument("--scenario", type=Path, help="a TOML scenario file")
    src.add_argument("--inputs", type=Path, help="a table (CSV/Parquet) of inputs to replay")
    s.add_argument("--mu", type=_positive, default=0.8, help="road peak friction (default 0.8)")
    s.add_argument("--grade", type=_finite, default=0.0,
                   help="road slope dz/dX, 0.04 = 4 %% uphill at the start (default 0)")
    s.add_argument("--vehicle", type=Path, help="vehicle TOML file (default: paper Table 1)")
    s.add_argument("--rate", type=_positive, default=100.0, help="log rate, Hz (default 100)")
    s.add_argument("--dt", type=_positive, default=0.001,
                   help="integration step, s (default 0.001)")
    s.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    s.add_argument("--noise", action=argparse.BooleanOptionalAction, default=True,
                   help="add realistic sensor noise and bias (default on)")
    s.add_argument("--out", type=Path, required=True, help="output log, .csv or .parquet")

    e = sub.add_parser("estimate", help="estimate states, forces and friction from a log")
    e.add_argument("log", nargs="+", help="sensor log(s): files, folders or glob patterns")
    e.add_argument("--vehicle", type=Path, help="vehicle TOML file (default: paper Table 1)")
    e.add_argument("--out", type=Path, required=True,
                   help="estimate log (.csv/.parquet); a folder when several logs are given")
    e.add_argument("--sensors", choices=("paper", "standard"), default="standard")
    e.add_argument("--metrics", type=Path, help="write metrics (JSON) where truth exists")
    e.add_argument("--events", type=Path, help="also detect events, .jsonl or .csv")
    e.add_argument("--thresholds", type=Path, help="detector thresholds TOML")
    e.add_argument("--mapping", type=Path, help="channel mapping TOML for MDF4 or renamed logs")
    e.add_argument("--workers", type=_count, default=None, help="processes for a batch of logs")

    d = sub.add_parser("detect", help="detect critical situations in an estimate log")
    d.add_argument("estimate", type=Path, help="estimate log (.csv/.parquet)")
    d.add_argument("--out", type=Path, required=True, help="event log, .jsonl or .csv")
    d.add_argument("--thresholds", type=Path, help="detector thresholds TOML")
    d.add_argument("--vehicle", type=Path, help="vehicle TOML file (for static loads)")
    d.add_argument("--log", type=Path, help="the sensor log with true_ columns, to score against")
    d.add_argument("--metrics", type=Path, help="write the event scores (JSON)")

    r = sub.add_parser("report", help="write a self-contained HTML report")
    r.add_argument("log", type=Path, help="sensor log")
    r.add_argument("estimate", type=Path, help="estimate log")
    r.add_argument("--events", type=Path, help="event log")
    r.add_argument("--vehicle", type=Path, help="vehicle TOML file")
    r.add_argument("--out", type=Path, required=True, help="report .html")

    m = sub.add_parser("demo", help="the paper's experiment end to end")
    m.add_argument("--out", type=Path, default=Path("demo-output"), help="output folder")

    w = sub.add_parser("sweep", help="a Monte Carlo study from a study file")
    w.add_argument("study", type=Path, help="study TOML file")
    w.add_argument("--out", type=Path, required=True, help="output folder")
    w.add_argument("--workers", type=_count, default=None, help="local processes (default: cores)")
    w.add_argument("--scheduler", help="address of a Dask scheduler, tcp://HOST:PORT")

    pa = sub.add_parser("params", help="vehicle parameter files")
    psub = pa.add_subparsers(dest="params_command", required=True)
    show = psub.add_parser("show", help="print every value with its unit and symbol")
    show.add_argument("file", type=Path, nargs="?", help="vehicle TOML (default: Table 1)")
    return p


def _cmd_simulate(args: argparse.Namespace) -> int:
    from gripwatch.api import simulate_to_file

    frame = simulate_to_file(
        out=args.out, maneuver=args.maneuver, scenario=args.scenario, inputs=args.inputs,
        mu=args.mu, vehicle=args.vehicle, rate=args.rate, dt=args.dt, seed=args.seed,
        noise=args.noise, progress=sys.stderr.isatty(), grade=args.grade)
    duration = frame["t"].iloc[-1] if len(frame) else 0.0
    print(f"wrote {args.out}: {len(frame)} samples, {duration:.2f} s")
    return 0


def _exit_status(command: str, summary, what: str) -> int:
    """Print a batch's or a study's summary; 1 if any of its logs or runs failed."""
    print(summary)
    failed = getattr(summary, "failed", 0)
    if failed:
        print(f"gripwatch {command}: error: {failed} {what}", file=sys.stderr)
        return 1
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    from gripwatch.model.params import describe, load_vehicle

    vehicle = load_vehicle(args.file)
    rows = describe(vehicle)
    width = max(len(r[0]) for r in rows)
    print(f"# {vehicle.source}")
    for key, value, unit, symbol, doc in rows:
        value_text = f"{value:g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {value_text:>12} {unit:<7} {symbol:<8} {doc}")
    return 0


def _cmd_estimate(args: argparse.Namespace) -> int:
    from gripwatch.api import estimate_files

    summary = estimate_files(args.log, out=args.out, vehicle=args.vehicle, sensors=args.sensors,
                             metrics=args.metrics, events=args.events,
                             thresholds=args.thresholds, mapping=args.mapping,
                             workers=args.workers)
    return _exit_status("estimate", summary, "log(s) could not be estimated (see above)")


def _cmd_detect(args: argparse.Namespace) -> int:
    from gripwatch.api import detect_file

    print(detect_file(args.estimate, out=args.out, thresholds=args.thresholds,
                      vehicle=args.vehicle, log=args.log, metrics=args.metrics))
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from gripwatch.api import report_files

    path = report_files(args.log, args.estimate, events=args.events, vehicle=args.vehicle,
                        out=args.out)
    print(f"wrote {path}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from gripwatch.demo import run_demo

    print(run_demo(args.out))
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from gripwatch.study import run_study

    summary = run_study(args.study, out=args.out, workers=args.workers,
                        scheduler=args.scheduler)
    return _exit_status("sweep", summary,
                        "run(s) failed (see the summary and the results' error column)")


COMMANDS = {
    "simulate": _cmd_simulate,
    "estimate": _cmd_estimate,
    "detect": _cmd_detect,
    "report": _cmd_report,
    "demo": _cmd_demo,
    "sweep": _cmd_sweep,
    "params": _cmd_params,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return int(exc.code or 0)
    # SIGTERM (timeout, CI, a scheduler) shuts down as Ctrl-C does: worker pools, temporary
    # files and half-written outputs are cleaned up on the way out
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    def show_warning(message, category, filename, lineno, file=None, line=None):
        # a user's warning names the file and what is wrong, not gripwatch's source line
        print(f"gripwatch {args.command}: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = show_warning
            return COMMANDS[args.command](args)
    except (CommandError, ValueError, FileNotFoundError, ImportError, OSError) as exc:
        # ValueError covers the library's file errors (vehicle, log, scenario, thresholds).
        print(f"gripwatch {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except _Terminated:
        print(f"gripwatch {args.command}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"gripwatch {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
