#!/usr/bin/env python3
"""Benchmark: resident memory per FMU instance behind the C FMI layer, native and python backend.

    python benchmarks/bench_instances.py [--build build] [--count 200] [--rounds 3]

For the heading plant's native FMU (``build/native/fmus/AuvHeadingPlantNative.fmu``) and its
pythonfmu FMU (``build/fmus/AuvHeadingPlant.fmu``), FMI 2.0, in this process through raw ctypes:
each round runs each FMU in a fresh process (interleaved rounds), where one instance is made and
freed first (the library, and for the python backend the interpreter and the FMU's module, are then
loaded), then ``--count`` instances are instantiated, set up and initialized and the resident size
(``VmRSS``) is read: (RSS with them - RSS before) / count, median over the rounds. They are then
freed (and ``gc.collect()``), another ``--count`` made and freed one by one, and what the RSS kept of
those is printed per instance too (0: freeing returns what instantiation took). Prints figures only
(KiB); asserts nothing.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def rss_kib() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status (Linux only)")


class Library:
    """One FMU's linux64 library, FMI 2.0 calls through ctypes."""

    def __init__(self, fmu: Path, tmp: Path):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        unzip = Path(extract(str(fmu), unzipdir=str(tmp / fmu.stem)))
        md = read_model_description(str(unzip))
        self.name = md.coSimulation.modelIdentifier
        self.guid = md.guid.encode()
        self.resources = (unzip / "resources").as_uri().encode()
        self.lib = ctypes.CDLL(str(unzip / "binaries" / "linux64" / f"{self.name}.so"))
        self.lib.fmi2Instantiate.restype = ctypes.c_void_p
        callbacks = ctypes.POINTER(fmi2CallbackFunctions)
        self.lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                             callbacks, ctypes.c_int, ctypes.c_int]  # fmt: skip
        for fn in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2FreeInstance"):
            getattr(self.lib, fn).argtypes = [ctypes.c_void_p]
        self.lib.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                                                 ctypes.c_int, ctypes.c_double]  # fmt: skip
        self.logger = fmi2CallbackLoggerTYPE(lambda *args: None)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self.logger

    def make(self, i: int) -> int:
        c = self.lib.fmi2Instantiate(f"i{i}".encode(), 1, self.guid, self.resources, ctypes.byref(self.callbacks), 0, 0)
        if not c:
            raise RuntimeError(f"{self.name}: fmi2Instantiate failed")
        for status in (
            self.lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            self.lib.fmi2EnterInitializationMode(c),
            self.lib.fmi2ExitInitializationMode(c),
        ):
            if status != 0:
                raise RuntimeError(f"{self.name}: initialization returned {status}")
        return c

    def free(self, c: int) -> None:
        self.lib.fmi2FreeInstance(c)


def measure(fmu: Path, count: int) -> tuple[float, float]:
    """In this (fresh) process: KiB per live instance, and KiB kept per instance made and freed again."""
    with tempfile.TemporaryDirectory() as tmp:
        lib = Library(fmu, Path(tmp))
        lib.free(lib.make(0))  # load everything a first instance loads
        gc.collect()
        before = rss_kib()
        handles = [lib.make(i) for i in range(count)]
        held = rss_kib()
        for c in handles:
            lib.free(c)
        gc.collect()  # the slaves' reference cycles, as a long-running host's collector would
        freed = rss_kib()
        for i in range(count):  # made and freed again: the allocator reuses what was freed
            lib.free(lib.make(i))
        gc.collect()
        return (held - before) / count, (rss_kib() - freed) / count


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", type=Path, default=ROOT / "build", help="the build_fmus.py output folder")
    ap.add_argument("--count", type=int, default=2000, help="instances per round and FMU")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--one", type=Path, help=argparse.SUPPRESS)  # a child process: one FMU, one round
    args = ap.parse_args(argv)
    if args.one:
        print(*measure(args.one, args.count))
        return 0
    fmus = {
        "native (AuvHeadingPlantNative)": args.build / "native" / "fmus" / "AuvHeadingPlantNative.fmu",
        "python (AuvHeadingPlant)": args.build / "fmus" / "AuvHeadingPlant.fmu",
    }
    missing = [str(p) for p in fmus.values() if not p.is_file()]
    if missing:
        print(f"missing {', '.join(missing)}: run python build_fmus.py --out {args.build}", file=sys.stderr)
        return 2
    live: dict[str, list[float]] = {label: [] for label in fmus}
    kept: dict[str, list[float]] = {label: [] for label in fmus}
    for _ in range(args.rounds):  # interleaved: each round runs every FMU, each in a fresh process
        for label, path in fmus.items():
            cmd = [sys.executable, __file__, "--one", str(path), "--count", str(args.count)]
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.split()
            live[label].append(float(out[0]))
            kept[label].append(float(out[1]))
    print(f"resident memory (VmRSS) per initialized FMI 2.0 instance, {args.count} instances, median of "
          f"{args.rounds} rounds, each in a fresh process")  # fmt: skip
    for label in fmus:
        print(f"  {label:32s} {statistics.median(live[label]):6.2f} KiB per live instance "
              f"(rounds: {', '.join(f'{x:.2f}' for x in live[label])}); kept after a further {args.count} made "
              f"and freed: {statistics.median(kept[label]):.2f} KiB per instance")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
