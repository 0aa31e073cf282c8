"""Command line: ``auvcosim run | reproduce-paper | validate | build``.

    auvcosim run SSP [--parameter-set NAME] [--stop-time T] [--step H] [--algorithm ALG]
                     [--output results.csv] [--plot results.png] [--record NAME ...]
    auvcosim reproduce-paper [--out DIR] [--stop-time T] [--variants NAME ...] [--jobs N]
    auvcosim validate FMU|SSP ... [--parameter-set NAME] [--stop-time T] [--step H] [--algorithm ALG] ...
    auvcosim build [--out DIR] [--fmi 2|3|all]
    auvcosim campaign run SPEC --out DIR [--samples N] [--stop-time T] [--workers N | --scheduler ADDRESS]
    auvcosim campaign report DIR [--out REPORT_DIR]
    auvcosim campaign repair DIR

Every error is a message on stderr and a non-zero exit status: 2 for bad arguments and for a
system or options refused before anything runs, 1 for a run or build that fails (and for
``validate`` finding problems), 124 for ``--timeout``, 130/143 for SIGINT/SIGTERM; no traceback
is shown for expected errors. Output paths are checked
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


#: optional parts of the install (pyproject.toml's extras) and a module each one brings
EXTRAS = {"campaign": ("dask", "distributed", "pyarrow", "pandas", "scipy", "SALib", "tqdm"), "plot": ("matplotlib",)}


def _require_extras(what, *extras):
    """Refuse, before any work, a command whose optional dependencies are not installed; name the extra."""
    import importlib.util

    def absent(module):
        try:
            return importlib.util.find_spec(module) is None
        except (ImportError, ValueError):
            return True

    missing = [m for e in extras for m in EXTRAS[e] if absent(m)]
    if missing:
        spec = f"auvcosim[{','.join(extras)}]"
        raise CliError(f"{what} needs the optional dependencies of {spec} (missing: {', '.join(missing)}); "
                       f"install them with: pip install '{spec}'")  # fmt: skip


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
    from .master.signals import taking_signals
    from .master.system import validate_system

    if args.plot is not None:
        _require_extras("--plot", "plot")
    if args.fmus is not None:
        args.system = twin_system(args.system, args.fmus)
    limits = _limits()
    for option, path in (("--output", args.output), ("--plot", args.plot)):
        if path is not None:
            _check_writable(path, option)
    # the master's pre-flight (simulate makes it again): refuse before anything runs, say the warnings
    report = validate_system(args.system, limits=limits, **_run_options(args))
    if report.problems:  # refused before anything runs (the system or the options): a bad argument
        raise CliError(_problems_text(args.system, report.problems, report.details if args.verbose else ()), EXIT_USAGE)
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
        # from here on SIGINT and SIGTERM are only recorded: the master takes them between FMU calls,
        # so an interruption is always reported as one (exit 130, 143), never as an FMU failure
        with taking_signals(), Simulator(args.system) as sim:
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
    except KeyboardInterrupt as exc:  # Interrupted: SIGINT (Ctrl-C) or SIGTERM, with its number
        bar.close()
        signum = getattr(exc, "signum", signal.SIGINT)
        where = _partial_note(args.output)
        raise CliError(f"interrupted ({signal.Signals(signum).name}){where}", status=128 + signum) from None
    except InvalidSystemError as exc:
        bar.close()
        problems = _problems_text(args.system, exc.problems, exc.details if args.verbose else ())
        raise CliError(problems, EXIT_USAGE) from None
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
    kinds = fmu_summary(args.system)
    print(
        f"{args.system}: {rows} rows, t = {meta['start_time']:g} .. {end:g} s, "
        f"{len(names)} variables, algorithm {meta.get('algorithm')}, "
        f"parameter set {meta.get('parameter_set')}" + (f", FMUs {kinds}" if kinds else "")
    )
    if args.output:
        print(f"wrote {args.output} and {sidecar_path(args.output)}")
    if args.plot:
        try:
            args.plot.parent.mkdir(parents=True, exist_ok=True)  # as the results CSV does; checked writable
            title = f"{args.system.name}, parameter set {meta.get('parameter_set') or '(none)'}"
            plot_envelope(envelope, result.units, args.plot, args.record, title=title, limits=plot_limits(plan))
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


#: suffixes that mark a reference (command, set point) of the variable named without them
REFERENCE_SUFFIXES = ("_d", "_ref", "_setpoint", "_cmd")


def _panels(names):
    """Group recorded names into panels: a reference (``psi_d``, ``theta_setpoint``, ...) joins the
    panel of the response of the same base name (``psi``) recorded from any component."""
    base = {n: n.rsplit(".", 1)[-1] for n in names}
    panels: dict[str, list[str]] = {}
    for n in names:
        key = base[n]
        for suffix in REFERENCE_SUFFIXES:
            stem = key[: -len(suffix)]
            if key.endswith(suffix) and any(base[m] == stem for m in names if m != n):
                key = stem
                break
        panels.setdefault(key, []).append(n)
    return list(panels.values())


def _robust_range(values, limits):
    """y range: the 0.5 to 99.5 percentiles (so a spike at t = 0 does not flatten the rest), widened to
    the limit lines and to everything when nothing is clipped away but spikes; None if there is no data."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    lo, hi = np.percentile(finite, [0.5, 99.5])
    full_lo, full_hi = float(finite.min()), float(finite.max())
    span = hi - lo
    if span == 0 or (full_hi - full_lo) <= 4 * span:
        lo, hi = full_lo, full_hi  # no outliers worth hiding
    for a, b in limits:
        lo, hi = min(lo, a), max(hi, b)
    pad = 0.05 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
    return lo - pad, hi + pad


def plot_limits(plan):
    """Limit lines of the recorded variables of a plan: +-delta_max of an actuator, else declared min/max.

    A component with a ``delta_max`` parameter (the rudder actuator) limits its ``delta_*`` and ``fin*``
    outputs to +-delta_max (its value in the run: parameter set, else the FMU's start value).
    """
    limits = {}
    for e in plan.record:
        comp = plan.components[e.component]
        v = e.variable
        bounds = [b for b in (v.min, v.max) if b is not None and math.isfinite(b)]
        found = []
        if len(bounds) == 2:
            found.append((float(v.min), float(v.max)))
        dmax = comp.fmu.variables.get("delta_max")
        if dmax is not None and v.name.startswith(("delta_", "fin")) and v.causality == "output":
            value = next((val for var, val in comp.start_values if var.name == "delta_max"), dmax.start)
            try:
                d = float(value)
                if math.isfinite(d) and d > 0:
                    found.append((-d, d))
            except (TypeError, ValueError):
                pass
        if found:  # the innermost pair: the actuator's stops rather than a declared sanity bound
            limits[e.name] = [min(found, key=lambda ab: ab[1] - ab[0])]
    return limits


def plot_envelope(envelope, units, path, names=None, title="", limits=None):
    """Plot an :class:`EnvelopeRecorder`'s copy (angles in degrees) as PNG; see :func:`_plot`.

    Where a bucket holds one row the curve is the signal itself; where it holds more, the curve
    goes through each bucket's min and max, so the band drawn is what the signal spans.
    """
    t, lo, hi = envelope.envelope()
    if not names:  # the first eight recorded variables that change (constants say nothing)
        names = [n for n in envelope.variables if len(t) and lo[n].min() != hi[n].max()][:8]
    names = names or list(envelope.variables)[:1]
    x = np.repeat(t, 2)
    series = {n: np.column_stack((lo[n], hi[n])).ravel() for n in names}
    _plot(x, series, units, path, title=title, limits=limits)


def plot_result(result, path, names=None, title="", limits=None):
    """Plot the recorded variables of a :class:`Result` (angles in degrees) as PNG; see :func:`_plot`."""
    if not names:  # the first eight recorded variables that change (constants say nothing)
        names = [n for n in result.names if n != "time" and len(result[n]) and result[n].min() != result[n].max()][:8]
    names = names or [n for n in result.names if n != "time"][:1]
    _plot(result.time, {n: result[n] for n in names}, result.units, path, title=title, limits=limits)


def _plot(x, series, units, path, title="", limits=None):
    """One panel per quantity: a reference drawn dashed over its response, limits as dotted lines,
    a y range that a start-up spike does not set, the title naming the system and parameter set."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    limits = limits or {}
    panels = _panels(list(series))
    fig = Figure(figsize=(8, 1.9 * len(panels) + 0.8))
    FigureCanvasAgg(fig)
    for i, names in enumerate(panels):
        ax = fig.add_subplot(len(panels), 1, i + 1)
        shown, lines, unit = [], set(), ""
        for j, name in enumerate(names):
            y, unit = _degrees(np.asarray(series[name], dtype=float), units.get(name, ""))
            ax.plot(x, y, lw=0.8 if j == 0 else 1.0, ls="-" if j == 0 else "--", label=name)
            shown.append(y)
            for a, b in limits.get(name, ()):
                (a, b), _ = _degrees(np.array([a, b]), units.get(name, ""))
                lines.add((float(a), float(b)))
        for a, b in sorted(lines):
            for level in (a, b):
                ax.axhline(level, color="0.35", lw=0.7, ls=":")
            ax.text(1.0, b, f" {b:g}", transform=ax.get_yaxis_transform(), fontsize=7, va="center", color="0.35")
            ax.text(1.0, a, f" {a:g}", transform=ax.get_yaxis_transform(), fontsize=7, va="center", color="0.35")
        yr = _robust_range(np.concatenate(shown), sorted(lines))
        if yr is not None and yr[1] > yr[0]:
            ax.set_ylim(*yr)
        label = names[0].rsplit(".", 1)[-1] if len(names) > 1 else names[0]
        ax.set_ylabel(f"{label}\n[{unit}]" if unit else label, fontsize=8)
        if len(names) > 1:
            ax.legend(fontsize=7, loc="best")
        ax.grid(True, lw=0.3)
        ax.tick_params(labelsize=7)
    fig.axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=9)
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
    """``auvcosim build`` (and ``build_fmus.py``, which also refreshes the SSD folders kept in the repository)."""
    from .build import PLATFORMS, SSD_FOLDER, BuildError, build_all, build_systems
    from .native import NativeBuildError

    platforms = None
    if args.platforms is not None:
        platforms = tuple(p.strip() for p in args.platforms.split(",") if p.strip())
        bad = [p for p in platforms if p not in PLATFORMS] or ([] if platforms else ["(none)"])
        if bad:
            raise CliError(f"--platforms {args.platforms!r}: {', '.join(bad)} is not one of {', '.join(PLATFORMS)}",
                           EXIT_USAGE)  # fmt: skip
    _check_writable(args.out, "--out", folder=True)
    out = Path(args.out)
    refresh = getattr(args, "refresh_ssd_folders", False)
    try:
        if build3.wants(args, 2):
            build_all(out / "fmus", platforms=platforms)
            build_systems(out / "fmus", out / "ssp", ssd_folder=SSD_FOLDER if refresh else None)
        build3.build_requested(args, out, ssd_folder=build3.SSD3_FOLDER if refresh else None, platforms=platforms)
        from .native.build import build_native  # native/fmus, native/fmus3, native/ssp beside them

        build_native(out, platforms=platforms, versions=[v for v in (2, 3) if build3.wants(args, v)])
    except (BuildError, NativeBuildError) as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"--out '{out}': cannot be written ({exc.strerror or exc})") from None
    return 0


def cmd_reproduce(args):
    _require_extras("reproduce-paper", "campaign", "plot")
    from .paper import reproduce

    _check_writable(args.out, "--out", folder=True)
    wall0, cpu0 = time.monotonic(), _cpu_seconds()
    try:
        reproduce(
            args.out,
            stop_time=args.stop_time,
            variants=args.variants,
            jobs=args.jobs,
            engine=args.engine,
            log=print,
            climb=not args.no_climb,
            fmus=args.fmus,
        )
    except (ValueError, RuntimeError) as exc:
        raise CliError(str(exc)) from None
    wall, cpu = time.monotonic() - wall0, _cpu_seconds() - cpu0
    print(f"reproduce-paper: {wall:.1f} s of wall time, {cpu:.1f} s of CPU (this process and its workers)")
    return 0


def _cpu_seconds():
    """User + system CPU of this process and of its finished child processes (the Dask workers) [s]."""
    import resource

    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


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
    _require_extras("campaign run", "campaign")
    from .campaign import run_campaign

    system = None
    if args.fmus is not None:
        from .campaign.engine import load_checked_spec

        try:
            spec = load_checked_spec(args.spec)
        except Exception as exc:
            err = _campaign_errors(exc, args.out)
            if err is None:
                raise
            raise err from None
        system = twin_system(spec.system, args.fmus, option=f"--fmus (system.path of {args.spec})")
        print(f"system: {system} ({args.fmus} FMUs)")
    previous = _sigterm_as_interrupt()
    try:
        summary = run_campaign(
            args.spec,
            args.out,
            samples=args.samples,
            stop_time=args.stop_time,
            system=system,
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
    _require_extras("campaign report", "campaign", "plot")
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
    _require_extras("campaign repair", "campaign")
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


def add_build_options(p):
    """The options of ``auvcosim build`` and ``build_fmus.py``."""
    p.add_argument("--out", default="build", help="output folder (default: build)")
    build3.add_fmi_option(p)
    p.add_argument(
        "--platforms",
        default=None,
        help="comma-separated binaries of the FMI 2.0 FMUs: linux64, win64 (default: AUVCOSIM_FMU_PLATFORMS or "
        "linux64; win64 needs MinGW-w64)",
    )
    p.add_argument("--refresh-ssd-folders", action="store_true", help=argparse.SUPPRESS)  # build_fmus.py's


SYSTEM_SUFFIXES = (".ssp", ".ssd", ".fmu")


class RecordAction(argparse.Action):
    """``--record NAME ...``, repeatable; a trailing system path it took is handed back to the positional.

    ``auvcosim run --record plant.psi build/ssp/heading.ssp`` would otherwise read the system as one
    more variable (``nargs="+"`` is greedy) and then say the system is missing.
    """

    def __call__(self, parser, namespace, values, option_string=None):
        names = list(values)
        taken = list(getattr(namespace, "systems_after_record", None) or [])
        while len(names) > 1 and (names[-1].lower().endswith(SYSTEM_SUFFIXES) or os.path.isdir(names[-1])):
            taken.insert(0, names.pop())
        namespace.systems_after_record = taken
        setattr(namespace, self.dest, (getattr(namespace, self.dest, None) or []) + names)


def _systems_given(parser, args):
    """Give ``run``/``validate`` the system paths ``--record`` took; refuse a missing or absent one."""
    parser = getattr(parser, "commands", {}).get(args.command, parser)  # the command's usage line
    taken = getattr(args, "systems_after_record", None) or []
    try:
        if args.command == "run":
            if args.system is None and taken:
                args.system, taken = taken[0], taken[1:]
            if args.system is None:
                parser.error("the following argument is required: system")
            args.system = _existing(args.system)
        elif args.command == "validate":
            args.paths = [_existing(p) for p in [*(args.paths or []), *taken]]
            taken = []
            if not args.paths:
                parser.error("the following arguments are required: FMU|SSP")
    except argparse.ArgumentTypeError as exc:
        parser.error(str(exc))
    if taken:
        parser.error(f"unexpected argument(s) {' '.join(map(str, taken))}")


FMU_KINDS = ("pythonfmu", "native")
FMUS_HELP = (
    "run the system's twin of this kind built beside it (python build_fmus.py --out DIR writes DIR/ssp/NAME.ssp "
    "with the pythonfmu FMUs and DIR/native/ssp/NAME.ssp with the native C ones; the same results); default: the "
    "system as given"
)


def twin_system(path, kind, option="--fmus"):
    """The system of ``kind`` FMUs ("pythonfmu" or "native") built beside the SSP archive ``path``.

    ``python build_fmus.py --out DIR`` writes the two twins as ``DIR/ssp/NAME.ssp`` and
    ``DIR/native/ssp/NAME.ssp``; ``path`` may be either. Raises :class:`CliError` naming what is wrong
    when ``path`` is not in such a folder, its twin is missing, or the twin's FMUs are of another kind.
    """
    p = Path(path)
    if p.suffix.lower() != ".ssp" or not p.is_file():
        raise CliError(f"{option} {kind}: {p} is not an .ssp archive (give the system's own path instead)", EXIT_USAGE)
    folder = p.resolve().parent
    if folder.name == "ssp" and folder.parent.name == "native":
        build = folder.parent.parent
    elif folder.name == "ssp":
        build = folder.parent
    else:
        raise CliError(
            f"{option} {kind}: {p} is not in the ssp/ or native/ssp/ folder of a build (python build_fmus.py "
            f"--out DIR writes DIR/ssp/{p.name} and DIR/native/ssp/{p.name}); give the system's own path instead",
            EXIT_USAGE,
        )
    twin = build / ("native/ssp" if kind == "native" else "ssp") / p.name
    if not twin.is_file():
        raise CliError(f"{option} {kind}: there is no {twin} beside {p} (python build_fmus.py --out {build})",
                       EXIT_USAGE)  # fmt: skip
    kinds = fmu_summary(twin)
    if kinds != kind:
        raise CliError(f"{option} {kind}: the FMUs of {twin} are {kinds}, not {kind}", EXIT_USAGE)
    return twin


def fmu_summary(system):
    """The kind of the FMUs of an SSP archive ("native", "pythonfmu", or each FMU's kind when they
    differ); None for an SSD folder or a file that is not a readable archive."""
    import zipfile

    from .campaign.ship import fmu_kinds

    try:
        kinds = fmu_kinds(Path(system))
    except (OSError, KeyError, zipfile.BadZipFile):
        return None
    if not kinds:
        return None
    if len(set(kinds.values())) == 1:
        return next(iter(kinds.values()))
    return ", ".join(f"{name} {kind}" for name, kind in kinds.items())


def make_parser():
    from .master.plan import ALGORITHMS

    parser = argparse.ArgumentParser(prog="auvcosim", description="AUV attitude-control co-simulation")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("run", help="run an SSP system with the project's master")
    p.add_argument("system", nargs="?", help=".ssp archive, SSD folder or .ssd file")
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
    p.add_argument("--record", nargs="+", action=RecordAction, metavar="COMPONENT.VARIABLE", help="variables to record")
    p.add_argument("--output", type=_out_file((".csv",)), help="results CSV")
    p.add_argument("--plot", type=_out_file((".png",)), help="plot of the recorded variables (PNG)")
    p.add_argument(
        "--timeout",
        type=_positive("--timeout"),
        metavar="S",
        help="wall-time limit [s]: stop the run (partial results kept), exit status 124",
    )
    p.add_argument("--fmus", choices=FMU_KINDS, help=FMUS_HELP)
    p.set_defaults(func=cmd_run)
    commands = {"run": p}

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
    p.add_argument(
        "--fmus",
        choices=("pythonfmu", "native"),
        default="pythonfmu",
        help="co-simulate the pythonfmu FMUs (default) or their native C twins (the same numbers, faster)",
    )
    p.add_argument("--no-climb", action="store_true", help="skip the Section 6 climb")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser(
        "validate", help="check FMUs and SSP systems (every check run makes, plus the schemas); lists every problem"
    )
    p.add_argument("paths", nargs="*", metavar="FMU|SSP", help=".fmu, .ssp, SSD folder or .ssd")
    p.add_argument("--parameter-set", help="variant to check, as for run; default: the first")
    p.add_argument("--stop-time", type=_positive("--stop-time"), help="[s], as for run")
    p.add_argument("--step", type=_positive("--step"), help="base step [s], as for run")
    p.add_argument("--output-interval", type=_positive("--output-interval"), help="[s], as for run")
    p.add_argument(
        "--algorithm", choices=sorted(ALGORITHMS), default="gauss-seidel", help="communication scheme, as for run"
    )
    p.add_argument(
        "--record", nargs="+", action=RecordAction, metavar="COMPONENT.VARIABLE", help="variables to record, as for run"
    )
    p.add_argument("--strict", action="store_true", help="refuse cycles of direct feedthrough, as for run")
    p.set_defaults(func=cmd_validate)
    commands["validate"] = p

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
    c.add_argument(
        "--fmus",
        choices=FMU_KINDS,
        help="run on the twin of the spec's system.path with FMUs of this kind (DIR/ssp/NAME.ssp: pythonfmu, "
        "DIR/native/ssp/NAME.ssp: native, as python build_fmus.py --out DIR writes them); default: system.path",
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
    add_build_options(p)
    p.set_defaults(func=cmd_build)
    parser.commands = commands
    return parser


def main(argv=None):
    """Run the command line; returns the exit status (see :func:`entry` for the process exit)."""
    parser = make_parser()
    args = parser.parse_args(argv)
    _systems_given(parser, args)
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
