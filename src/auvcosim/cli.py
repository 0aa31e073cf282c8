"""Command line: ``auvcosim run | reproduce-paper | validate | build``.

    auvcosim run SSP [--parameter-set NAME] [--stop-time T] [--step H] [--algorithm ALG]
                     [--output results.csv] [--plot results.png] [--record NAME ...]
    auvcosim reproduce-paper [--out DIR] [--stop-time T] [--variants NAME ...] [--jobs N]
    auvcosim validate FMU|SSP ... [--parameter-set NAME] [--stop-time T] [--step H] [--algorithm ALG] ...
    auvcosim build [--out DIR] [--fmi 2|3|all]
    auvcosim campaign run SPEC --out DIR [--samples N] [--stop-time T] [--workers N | --scheduler ADDRESS]
    auvcosim campaign report DIR [--out REPORT_DIR]
    auvcosim campaign repair DIR

Every error is a message on stderr and a non-zero exit status (2 for bad arguments, 1 for a
system or run that fails); no traceback is shown for expected errors. Output paths are checked
before any work starts. ``run`` makes the master's whole pre-flight first (the same checks as
``validate`` without the schemas) and prints its warnings on stderr as ``auvcosim: warning: ...``.
The master's limits (extraction size, compression ratio, macro steps) are set through the
environment variables of :mod:`auvcosim.master.limits`.
"""

import argparse
import math
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import build3

EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_TIMEOUT = 124  # --timeout reached (as coreutils' timeout); the same when a native call hangs


class CliError(Exception):
    """An expected failure: printed as ``auvcosim: error: ...``."""

    def __init__(self, message, status=EXIT_FAILED):
        super().__init__(message)
        self.status = status


class ProgressBar:
    """A text progress bar on stderr (a terminal only), shown once a run has taken over a second."""

    def __init__(self, label, stream=None, delay=1.0, width=40):
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.delay = delay
        self.width = width
        self.start = time.monotonic()
        self.shown = False
        self.done = False

    def __call__(self, fraction):
        elapsed = time.monotonic() - self.start
        if not self.enabled or self.done or elapsed < self.delay:
            return
        self.shown = True
        n = int(round(self.width * min(max(fraction, 0.0), 1.0)))
        self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (self.width - n)}] {100 * fraction:5.1f}% {elapsed:6.1f}s")
        if fraction >= 1.0:
            self.stream.write("\n")
            self.done = True
        self.stream.flush()

    def close(self):
        if self.shown and not self.done:
            self.stream.write("\n")
            self.stream.flush()
        self.done = True


def _positive(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number in seconds, got {text!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0 s and finite, got {text!r}")
        return value

    return parse


def _count(name):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {value}")
        return value

    return parse


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("auvcosim")
    except PackageNotFoundError:  # run from a source tree without installing
        return "unknown (not installed)"


def _existing(text):
    p = Path(text)
    if not p.exists():
        raise argparse.ArgumentTypeError(f"{text!r} does not exist")
    return p


def _out_file(suffixes):
    def parse(text):
        p = Path(text)
        if p.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"{text!r} must end in {' or '.join(suffixes)}")
        if p.exists() and p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a folder")
        return p

    return parse


def _nearest_existing(path):
    """The path itself or its nearest ancestor that exists (``.`` at the top of a relative path)."""
    p = Path(path)
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def _check_writable(path, option, folder=False):
    """Refuse, before any work, an output ``path`` (a file, or a folder if ``folder``) that cannot be written.

    A path whose parent (or any ancestor) is a file, a file given where a folder is wanted (or the
    reverse), or a place where no file can be created (probed with an anonymous temporary file,
    which leaves nothing behind) gives one line and exit status 2.
    """
    path = Path(path)
    if path.exists():
        if folder and not path.is_dir():
            raise CliError(f"{option} '{path}': is a file, not a folder", EXIT_USAGE)
        if not folder and path.is_dir():
            raise CliError(f"{option} '{path}': is a folder, not a file", EXIT_USAGE)
    existing = _nearest_existing(path if folder else path.parent)
    if not existing.is_dir():
        raise CliError(f"{option} '{path}': '{existing}' is a file, not a folder", EXIT_USAGE)
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise CliError(f"{option} '{path}': cannot write in '{existing}' ({exc.strerror or exc})", EXIT_USAGE) from None
    if not folder and path.exists() and not os.access(path, os.W_OK):
        raise CliError(f"{option} '{path}': the file exists and cannot be written", EXIT_USAGE)


def _limits():
    """The master's limits from the environment; a bad variable gives one line and exit status 2."""
    from .master.limits import Limits

    try:
        return Limits.from_env()
    except ValueError as exc:
        raise CliError(str(exc), EXIT_USAGE) from None


def _problems_text(path, problems, details=()):
    """One line per problem: the problem alone if there is one, else a count naming the system first.

    ``details`` (``--verbose``: e.g. every dependency pair of an algebraic loop) follow, indented.
    """
    text = problems[0] if len(problems) == 1 else f"{len(problems)} problems in {path}:\n  " + "\n  ".join(problems)
    if details:
        text += "\n  details:\n" + "\n".join(f"    {d}" for d in details)
    return text


def _run_options(args):
    return dict(
        parameter_set=args.parameter_set,
        stop_time=args.stop_time,
        step_size=args.step,
        output_interval=args.output_interval,
        record=args.record or None,
        algorithm=args.algorithm,
        strict=getattr(args, "strict", False),
    )


def cmd_run(args):
    """``auvcosim run``: rows stream to ``--output``; nothing per row is kept in memory.

    ``--plot`` draws from a bounded decimated copy (:class:`EnvelopeRecorder`: min and max of
    each bucket of rows, at most a few thousand buckets), so memory stays flat however long the
    run is.
    """
    from .master import EnvelopeRecorder, InvalidSystemError, SimulationError, Simulator
    from .master.result import sidecar_path
    from .master.system import validate_system

    limits = _limits()
    for option, path in (("--output", args.output), ("--plot", args.plot)):
        if path is not None:
            _check_writable(path, option)
    # the master's pre-flight (simulate makes it again): refuse before anything runs, say the warnings
    report = validate_system(args.system, limits=limits, **_run_options(args))
    if report.problems:
        raise CliError(_problems_text(args.system, report.problems, report.details if args.verbose else ()))
    for warning in report.warnings:
        print(f"auvcosim: warning: {warning}", file=sys.stderr)
    bar = ProgressBar(f"run {args.system.name}")
    options = dict(
        stop_time=args.stop_time,
        step_size=args.step,
        output_interval=args.output_interval,
        record=args.record or None,
        algorithm=args.algorithm,
        strict=args.strict,
    )
    try:
        with Simulator(args.system) as sim:
            plan = sim.plan(args.parameter_set, **options)
            names = [e.name for e in plan.columns]
            envelope = EnvelopeRecorder(names, max_buckets=PLOT_BUCKETS) if args.plot else None
            result = sim.run(
                args.parameter_set,
                **options,
                output_csv=args.output,
                keep=False,
                observers=[envelope] if envelope is not None else [],
                progress=bar,
                timeout=args.timeout,
            )
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (Terminated)
        bar.close()
        signum = getattr(exc, "signum", signal.SIGINT)
        where = _partial_note(args.output)
        raise CliError(f"interrupted ({signal.Signals(signum).name}){where}", status=128 + signum) from None
    except InvalidSystemError as exc:
        bar.close()
        raise CliError(_problems_text(args.system, exc.problems, exc.details if args.verbose else ())) from None
    except SimulationError as exc:
        bar.close()
        where = _partial_note(args.output)
        status = EXIT_TIMEOUT if exc.status == "timeout" else EXIT_FAILED
        raise CliError(f"{exc}{where}", status=status) from None
    bar.close()
    meta = result.meta
    for warning in meta.get("warnings", []):
        if warning not in report.warnings:  # those were said before the run
            print(f"auvcosim: warning: {warning}", file=sys.stderr)
    rows = meta["steps"] // plan.record_every + 1
    end = meta["start_time"] + meta["steps"] * meta["base_step"]
    print(
        f"{args.system}: {rows} rows, t = {meta['start_time']:g} .. {end:g} s, "
        f"{len(names)} variables, algorithm {meta.get('algorithm')}, "
        f"parameter set {meta.get('parameter_set')}"
    )
    if args.output:
        print(f"wrote {args.output} and {sidecar_path(args.output)}")
    if args.plot:
        try:
            args.plot.parent.mkdir(parents=True, exist_ok=True)  # as the results CSV does; checked writable
            plot_envelope(envelope, result.units, args.plot, args.record)
        except OSError as exc:
            raise CliError(f"--plot '{args.plot}': cannot be written ({exc.strerror or exc})") from None
        print(f"wrote {args.plot}")
    return 0


def _partial_note(output):
    """``; partial results in X.partial.csv (sidecar X.partial.json)`` if the run had an output."""
    if not output:
        return ""
    from .master.result import partial_path, sidecar_path

    partial = partial_path(output)
    if not partial.exists():
        return ""
    return f"; partial results in {partial} (sidecar {sidecar_path(partial)})"


PLOT_BUCKETS = 4000  # buckets of rows kept for --plot (min and max each): a few px per bucket at 110 dpi


def _degrees(y, unit):
    if unit.startswith("rad"):
        return y * 180.0 / math.pi, unit.replace("rad", "deg", 1)
    return y, unit


def plot_envelope(envelope, units, path, names=None):
    """Plot an :class:`EnvelopeRecorder`'s copy: one subplot per variable (angles in degrees), PNG.

    Where a bucket holds one row the curve is the signal itself; where it holds more, the curve
    goes through each bucket's min and max, so the band drawn is what the signal spans.
    """
    t, lo, hi = envelope.envelope()
    if not names:  # the first eight recorded variables that change (constants say nothing)
        names = [n for n in envelope.variables if len(t) and lo[n].min() != hi[n].max()][:8]
    names = names or list(envelope.variables)[:1]
    x = np.repeat(t, 2)
    series = {n: np.column_stack((lo[n], hi[n])).ravel() for n in names}
    _plot(x, series, units, path)


def plot_result(result, path, names=None):
    """One subplot per recorded variable of a :class:`Result` (angles in degrees), written as PNG."""
    if not names:  # the first eight recorded variables that change (constants say nothing)
        names = [n for n in result.names if n != "time" and len(result[n]) and result[n].min() != result[n].max()][:8]
    names = names or [n for n in result.names if n != "time"][:1]
    _plot(result.time, {n: result[n] for n in names}, result.units, path)


def _plot(x, series, units, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 1.8 * len(series) + 0.6))
    FigureCanvasAgg(fig)
    for i, (name, y) in enumerate(series.items()):
        ax = fig.add_subplot(len(series), 1, i + 1)
        y, unit = _degrees(np.asarray(y, dtype=float), units.get(name, ""))
        ax.plot(x, y, lw=0.8)
        ax.set_ylabel(f"{name}\n[{unit}]" if unit else name, fontsize=8)
        ax.grid(True, lw=0.3)
    fig.axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})


def cmd_validate(args):
    limits = _limits()
    problems = 0
    for path in args.paths:
        report = validate_path(path, limits=limits, **_run_options(args))
        problems += len(report.problems)
        warned = len(report.warnings)
        warnings = f"; {warned} warning{'s' if warned > 1 else ''}" if warned else ""
        if report.problems:
            print(f"{path}: {len(report.problems)} problem{'s' if len(report.problems) > 1 else ''}{warnings}")
        else:
            print(f"{path}: no problems{warnings}")
        for p in report.problems:
            print(f"  {p}")
        for w in report.warnings:
            print(f"  warning: {w}")
    return EXIT_FAILED if problems else 0


def validate_path(path, limits=None, **options):
    """The problems and warnings of an FMU or an SSP/SSD folder/.ssd, as :func:`auvcosim.master.system.validate_path`.

    For a system: every check ``run`` makes before instantiating (with the same options), plus the
    SSP 1.0 schema of the SSD and .ssv files and fmpy's checks of each FMU; for an FMU: the master's
    checks of a component's FMU plus fmpy's ``validate_fmu``. One line per problem.
    """
    from .master.system import validate_path as check

    return check(path, schema=True, limits=limits, **options)


def cmd_build(args):
    from .build import BuildError, build_all, build_systems

    _check_writable(args.out, "--out", folder=True)
    try:
        if build3.wants(args, 2):
            build_all(Path(args.out) / "fmus")
            build_systems(Path(args.out) / "fmus", Path(args.out) / "ssp", ssd_folder=None)
        build3.build_requested(args, args.out)
    except BuildError as exc:
        raise CliError(str(exc)) from None
    return 0


def cmd_reproduce(args):
    from .paper import reproduce

    _check_writable(args.out, "--out", folder=True)
    try:
        reproduce(
            args.out,
            stop_time=args.stop_time,
            variants=args.variants,
            jobs=args.jobs,
            engine=args.engine,
            log=print,
            climb=not args.no_climb,
        )
    except (ValueError, RuntimeError) as exc:
        raise CliError(str(exc)) from None
    return 0


def _campaign_errors(exc, folder):
    """The CLI error of an expected failure of a campaign command (None: not one of them)."""
    from .campaign import SpecError, StoreError
    from .campaign.engine import ClusterError, EnvironmentFault
    from .campaign.lock import FolderLocked
    from .campaign.store import DamagedStore

    if isinstance(exc, SpecError):
        return CliError("the campaign spec is invalid:\n  " + "\n  ".join(exc.problems), EXIT_USAGE)
    if isinstance(exc, DamagedStore | EnvironmentFault | ClusterError):
        return CliError(str(exc), EXIT_FAILED)
    if isinstance(exc, StoreError | FolderLocked):
        return CliError(str(exc), EXIT_USAGE)
    if isinstance(exc, OSError):
        where = f" ({exc.filename})" if exc.filename else ""
        return CliError(f"{folder}: {exc.strerror or exc}{where}", EXIT_FAILED)
    if isinstance(exc, ValueError):
        return CliError(str(exc), EXIT_USAGE)
    return None


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread to stop a campaign exactly as Ctrl-C does (a KeyboardInterrupt:
    code that handles other exceptions lets it through)."""


def _sigterm_as_interrupt():
    def handler(signum, frame):
        raise _Terminated()

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        return None


def cmd_campaign_run(args):
    from .campaign import run_campaign

    previous = _sigterm_as_interrupt()
    try:
        summary = run_campaign(
            args.spec,
            args.out,
            samples=args.samples,
            stop_time=args.stop_time,
            workers=args.workers,
            scheduler=args.scheduler,
            max_runs=args.max_runs,
            log=print,
        )
    except KeyboardInterrupt as exc:
        status = 143 if isinstance(exc, _Terminated) else 130
        print(f"auvcosim: interrupted; the finished runs are in {args.out}; the same command resumes", file=sys.stderr)
        return status
    except Exception as exc:
        err = _campaign_errors(exc, args.out)
        if err is None:
            raise
        raise err from None
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return 0 if summary["ran"] or summary["already"] else EXIT_FAILED


def cmd_campaign_report(args):
    from .campaign import write_report

    try:
        write_report(args.folder, out=args.out, log=print)
    except Exception as exc:
        err = _campaign_errors(exc, args.out or args.folder)
        if err is None:
            raise
        raise err from None
    return 0


def cmd_campaign_repair(args):
    from .campaign.lock import FolderLock
    from .campaign.store import repair

    try:
        with FolderLock(args.folder, "campaign repair"):
            repair(args.folder, log=print)
    except Exception as exc:
        err = _campaign_errors(exc, args.folder)
        if err is None:
            raise
        raise err from None
    return 0


def make_parser():
    from .master.plan import ALGORITHMS

    parser = argparse.ArgumentParser(prog="auvcosim", description="AUV attitude-control co-simulation")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("run", help="run an SSP system with the project's master")
    p.add_argument("system", type=_existing, help=".ssp archive, SSD folder or .ssd file")
    p.add_argument("--parameter-set", help="variant (ssv:ParameterSet name); default: the first")
    p.add_argument("--stop-time", type=_positive("--stop-time"), help="[s], default: the SSD's")
    p.add_argument("--step", type=_positive("--step"), help="base step [s], default: the SSD's")
    p.add_argument("--output-interval", type=_positive("--output-interval"), help="[s], default: the step")
    p.add_argument(
        "--algorithm",
        choices=sorted(ALGORITHMS),
        default="gauss-seidel",
        help="communication scheme: gauss-seidel (default; no delay on acyclic systems) or jacobi "
        "(libcosim's: one step of delay per feedthrough component)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="Gauss-Seidel: refuse cycles of direct feedthrough instead of delaying connections to break them",
    )
    p.add_argument("--verbose", action="store_true", help="print the details of refusals (e.g. dependency pairs)")
    p.add_argument("--record", nargs="+", metavar="COMPONENT.VARIABLE", help="variables to record")
    p.add_argument("--output", type=_out_file((".csv",)), help="results CSV")
    p.add_argument("--plot", type=_out_file((".png",)), help="plot of the recorded variables (PNG)")
    p.add_argument(
        "--timeout",
        type=_positive("--timeout"),
        metavar="S",
        help="wall-time limit [s]: stop the run (partial results kept), exit status 124",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("reproduce-paper", help="Sections 5 and 6 of the paper: figures and metrics tables")
    p.add_argument("--out", default="paper-results", type=Path, help="output folder (default: paper-results)")
    p.add_argument("--stop-time", type=_positive("--stop-time"), default=None, help="[s], default 200")
    p.add_argument("--variants", nargs="+", help="variant names (default: all)")
    p.add_argument(
        "--jobs",
        type=_count("--jobs"),
        default=min(2, os.cpu_count() or 1),
        help="process workers of the embedded Dask cluster (default: min(2, cores))",
    )
    p.add_argument(
        "--engine",
        choices=("cosim", "monolithic"),
        default="cosim",
        help="co-simulate the FMUs (default) or run the pure models without FMI",
    )
    p.add_argument("--no-climb", action="store_true", help="skip the Section 6 climb")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser(
        "validate", help="check FMUs and SSP systems (every check run makes, plus the schemas); lists every problem"
    )
    p.add_argument("paths", nargs="+", type=_existing, metavar="FMU|SSP", help=".fmu, .ssp, SSD folder or .ssd")
    p.add_argument("--parameter-set", help="variant to check, as for run; default: the first")
    p.add_argument("--stop-time", type=_positive("--stop-time"), help="[s], as for run")
    p.add_argument("--step", type=_positive("--step"), help="base step [s], as for run")
    p.add_argument("--output-interval", type=_positive("--output-interval"), help="[s], as for run")
    p.add_argument(
        "--algorithm", choices=sorted(ALGORITHMS), default="gauss-seidel", help="communication scheme, as for run"
    )
    p.add_argument("--record", nargs="+", metavar="COMPONENT.VARIABLE", help="variables to record, as for run")
    p.add_argument("--strict", action="store_true", help="refuse cycles of direct feedthrough, as for run")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("campaign", help="many runs of one system on Dask: robustness, sensitivity, convergence")
    csub = p.add_subparsers(dest="campaign_command", metavar="ACTION", help="run, report or repair")
    csub.required = True
    c = csub.add_parser("run", help="run (or resume) a campaign spec into a folder")
    c.add_argument("spec", type=_existing, help="campaign spec (.toml); schema in docs/campaigns.md")
    c.add_argument("--out", required=True, type=Path, help="output folder (the same folder resumes)")
    c.add_argument("--samples", type=_count("--samples"), help="override design.samples")
    c.add_argument("--stop-time", type=_positive("--stop-time"), help="override run.stop_time [s]")
    where = c.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_count("--workers"), help="process workers of the embedded cluster")
    where.add_argument("--scheduler", metavar="ADDRESS", help="join an existing Dask cluster, e.g. tcp://host:8786")
    c.add_argument(
        "--max-runs",
        type=_count("--max-runs"),
        help="refuse a campaign of more runs (samples x variants) than this (default 1000000)",
    )
    c.set_defaults(func=cmd_campaign_run)
    c = csub.add_parser("report", help="report.md, CSV summaries and figures of a campaign folder")
    c.add_argument("folder", type=_existing, metavar="DIR", help="campaign folder")
    c.add_argument("--out", type=Path, help="report folder (default DIR/report)")
    c.set_defaults(func=cmd_campaign_report)
    c = csub.add_parser("repair", help="move damaged results files into DIR/quarantine so their runs are redone")
    c.add_argument("folder", type=_existing, metavar="DIR", help="campaign folder")
    c.set_defaults(func=cmd_campaign_repair)

    p = sub.add_parser("build", help="build the FMUs and SSP archives (like build_fmus.py)")
    p.add_argument("--out", default="build", help="output folder (default: build)")
    build3.add_fmi_option(p)
    p.set_defaults(func=cmd_build)
    return parser


def main(argv=None):
    """Run the command line; returns the exit status (see :func:`entry` for the process exit)."""
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CliError as exc:
        print(f"auvcosim: error: {exc}", file=sys.stderr)
        return exc.status
    except KeyboardInterrupt as exc:
        print("auvcosim: interrupted", file=sys.stderr)
        return 128 + getattr(exc, "signum", signal.SIGINT)


def entry():
    """Console-script entry point: run, flush, and leave the process with ``os._exit``.

    pythonfmu 0.7's shared library runs an exit handler (``finalizePythonInterpreter``) that
    reads freed memory (valgrind: invalid read at exit); now and then the heap corruption aborts
    the process ("corrupted double-linked list") after all work is done, turning a successful
    run into exit status -6. Skipping the C exit handlers once our files are closed avoids it.
    """
    try:
        status = main()
    except SystemExit as exc:  # argparse errors and --help
        status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    entry()
