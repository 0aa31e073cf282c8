"""Command line: ``auvcosim run | reproduce-paper | validate | build``.

    auvcosim run SSP [--parameter-set NAME] [--stop-time T] [--step H] [--algorithm ALG]
                     [--output results.csv] [--plot results.png] [--record NAME ...]
    auvcosim reproduce-paper [--out DIR] [--stop-time T] [--variants NAME ...] [--jobs N]
    auvcosim validate FMU|SSP ...
    auvcosim build [--out DIR]
    auvcosim campaign run SPEC --out DIR [--samples N] [--stop-time T] [--workers N | --scheduler ADDRESS]
    auvcosim campaign report DIR [--out REPORT_DIR]

Every error is a message on stderr and a non-zero exit status (2 for bad arguments, 1 for a
system or run that fails); no traceback is shown for expected errors.
"""

import argparse
import math
import os
import sys
import time
from pathlib import Path

EXIT_FAILED = 1
EXIT_USAGE = 2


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


def cmd_run(args):
    from .master import InvalidSystemError, SimulationError, simulate

    bar = ProgressBar(f"run {args.system.name}")
    try:
        result = simulate(
            args.system,
            parameter_set=args.parameter_set,
            stop_time=args.stop_time,
            step_size=args.step,
            output_interval=args.output_interval,
            record=args.record or None,
            algorithm=args.algorithm,
            output_csv=args.output,
            progress=bar,
        )
    except InvalidSystemError as exc:
        bar.close()
        raise CliError("the system is invalid:\n  " + "\n  ".join(exc.problems)) from None
    except SimulationError as exc:
        bar.close()
        where = f" (partial results in {args.output})" if args.output else ""
        raise CliError(f"{exc}{where}") from None
    bar.close()
    names = [n for n in result.names if n != "time"]
    print(
        f"{args.system}: {len(result)} rows, t = {result.time[0]:g} .. {result.time[-1]:g} s, "
        f"{len(names)} variables, algorithm {result.meta.get('algorithm')}, "
        f"parameter set {result.meta.get('parameter_set')}"
    )
    if args.output:
        print(f"wrote {args.output}")
    if args.plot:
        plot_result(result, args.plot, args.record)
        print(f"wrote {args.plot}")
    return 0


def plot_result(result, path, names=None):
    """One subplot per recorded variable (angles in degrees), written as PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not names:  # the first eight recorded variables that change (constants say nothing)
        names = [n for n in result.names if n != "time" and len(result[n]) and result[n].min() != result[n].max()][:8]
    names = names or [n for n in result.names if n != "time"][:1]
    fig = Figure(figsize=(8, 1.8 * len(names) + 0.6))
    FigureCanvasAgg(fig)
    for i, name in enumerate(names):
        ax = fig.add_subplot(len(names), 1, i + 1)
        unit = result.units.get(name, "")
        y = result[name]
        if unit.startswith("rad"):
            y, unit = y * 180.0 / math.pi, unit.replace("rad", "deg", 1)
        ax.plot(result.time, y, lw=0.8)
        ax.set_ylabel(f"{name}\n[{unit}]" if unit else name, fontsize=8)
        ax.grid(True, lw=0.3)
    fig.axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})


def cmd_validate(args):
    problems = 0
    for path in args.paths:
        found = validate_path(path)
        problems += len(found)
        if found:
            print(f"{path}: {len(found)} problem(s)")
            for p in found:
                print(f"  {p}")
        else:
            print(f"{path}: no problems")
    return EXIT_FAILED if problems else 0


def validate_path(path):
    """Problems of an FMU (fmpy validate_fmu) or an SSP/SSD (schema + the master's checks)."""
    path = Path(path)
    if path.suffix.lower() == ".fmu":
        from fmpy.validation import validate_fmu

        try:
            return [str(p) for p in validate_fmu(str(path))]
        except Exception as exc:  # fmpy raises on unreadable archives
            return [f"cannot read FMU: {type(exc).__name__}: {exc}"]
    from .master import InvalidSystemError, load_system

    found = []
    if path.suffix.lower() == ".ssp" or path.suffix.lower() == ".ssd":
        from fmpy.ssp.ssd import read_ssd

        try:
            read_ssd(str(path), validate=True)
        except Exception as exc:
            found.append(f"SSP schema: {type(exc).__name__}: {exc}")
    try:
        load_system(path)
    except InvalidSystemError as exc:
        found.extend(exc.problems)
    return found


def cmd_build(args):
    from .build import BuildError, build_all, build_systems

    try:
        build_all(Path(args.out) / "fmus")
        build_systems(Path(args.out) / "fmus", Path(args.out) / "ssp", ssd_folder=None)
    except BuildError as exc:
        raise CliError(str(exc)) from None
    return 0


def cmd_reproduce(args):
    from .paper import reproduce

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


def _count(name):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {text!r}")
        return value

    return parse


def cmd_campaign_run(args):
    from .campaign import SpecError, StoreError, run_campaign

    try:
        summary = run_campaign(
            args.spec,
            args.out,
            samples=args.samples,
            stop_time=args.stop_time,
            workers=args.workers,
            scheduler=args.scheduler,
            log=print,
        )
    except SpecError as exc:
        raise CliError("the campaign spec is invalid:\n  " + "\n  ".join(exc.problems), EXIT_USAGE) from None
    except StoreError as exc:
        raise CliError(str(exc), EXIT_USAGE) from None
    except KeyboardInterrupt:
        print(f"auvcosim: interrupted; the finished runs are in {args.out}; the same command resumes", file=sys.stderr)
        return 130
    except OSError as exc:
        raise CliError(f"cannot reach the Dask cluster or write the results: {exc}") from None
    return 0 if summary["ran"] or summary["already"] else EXIT_FAILED


def cmd_campaign_report(args):
    from .campaign import StoreError, write_report

    try:
        write_report(args.folder, out=args.out, log=print)
    except StoreError as exc:
        raise CliError(str(exc), EXIT_USAGE) from None
    return 0


def make_parser():
    from .master.plan import ALGORITHMS

    parser = argparse.ArgumentParser(prog="auvcosim", description="AUV attitude-control co-simulation")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("run", help="run an SSP system with the project's master")
    p.add_argument("system", type=_existing, help=".ssp archive, SSD folder or .ssd file")
    p.add_argument("--parameter-set", help="variant (ssv:ParameterSet name); default: the first")
    p.add_argument("--stop-time", type=_positive("--stop-time"), help="[s], default: the SSD's")
    p.add_argument("--step", type=_positive("--step"), help="base step [s], default: the SSD's")
    p.add_argument("--output-interval", type=_positive("--output-interval"), help="[s], default: the step")
    p.add_argument("--algorithm", choices=sorted(ALGORITHMS), default="gauss-seidel")
    p.add_argument("--record", nargs="+", metavar="COMPONENT.VARIABLE", help="variables to record")
    p.add_argument("--output", type=_out_file((".csv",)), help="results CSV")
    p.add_argument("--plot", type=_out_file((".png",)), help="plot of the recorded variables (PNG)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("reproduce-paper", help="Sections 5 and 6 of the paper: figures and metrics tables")
    p.add_argument("--out", default="paper-results", type=Path, help="output folder (default: paper-results)")
    p.add_argument("--stop-time", type=_positive("--stop-time"), default=None, help="[s], default 200")
    p.add_argument("--variants", nargs="+", help="variant names (default: all)")
    p.add_argument(
        "--jobs", type=int, default=min(2, os.cpu_count() or 1), help="process workers of the embedded Dask cluster"
    )
    p.add_argument(
        "--engine",
        choices=("cosim", "monolithic"),
        default="cosim",
        help="co-simulate the FMUs (default) or run the pure models without FMI",
    )
    p.add_argument("--no-climb", action="store_true", help="skip the Section 6 climb")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("validate", help="check FMUs and SSP systems; lists every problem")
    p.add_argument("paths", nargs="+", type=_existing, metavar="FMU|SSP")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("campaign", help="many runs of one system on Dask: robustness, sensitivity, convergence")
    csub = p.add_subparsers(dest="campaign_command", metavar="ACTION")
    csub.required = True
    c = csub.add_parser("run", help="run (or resume) a campaign spec into a folder")
    c.add_argument("spec", type=_existing, help="campaign spec (.toml); schema in docs/campaigns.md")
    c.add_argument("--out", required=True, type=Path, help="output folder (the same folder resumes)")
    c.add_argument("--samples", type=_count("--samples"), help="override design.samples")
    c.add_argument("--stop-time", type=_positive("--stop-time"), help="override run.stop_time [s]")
    where = c.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_count("--workers"), help="process workers of the embedded cluster")
    where.add_argument("--scheduler", metavar="ADDRESS", help="join an existing Dask cluster, e.g. tcp://host:8786")
    c.set_defaults(func=cmd_campaign_run)
    c = csub.add_parser("report", help="report.md, CSV summaries and figures of a campaign folder")
    c.add_argument("folder", type=_existing, metavar="DIR", help="campaign folder")
    c.add_argument("--out", type=Path, help="report folder (default DIR/report)")
    c.set_defaults(func=cmd_campaign_report)

    p = sub.add_parser("build", help="build the FMUs and SSP archives (like build_fmus.py)")
    p.add_argument("--out", default="build", help="output folder (default: build)")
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
    except KeyboardInterrupt:
        print("auvcosim: interrupted", file=sys.stderr)
        return 130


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
