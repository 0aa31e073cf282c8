#!/usr/bin/env python3
"""Build every FMU and the SSP archives into one output folder.

    python build_fmus.py [--out build] [--fmi 2|3|all] [--platforms linux64,win64]

writes ``build/fmus/*.fmu`` and ``build/ssp/heading.ssp`` and refreshes the SSD folders under
``ssp/`` (the system descriptions without the FMUs, kept in the repository for reading); the
FMI 3.0 FMUs and systems go to ``build/fmus3/`` and ``build/ssp3/`` (``src/auvcosim/build3.py``).
``--fmi`` chooses the FMI versions (default all).

Each FMU's binaries/<platform>/<id> library is a C checking layer compiled here (gcc for linux64,
MinGW-w64's x86_64-w64-mingw32-gcc for win64); the default is linux64 only, ``--platforms
linux64,win64`` adds the win64 binaries where MinGW-w64 is installed.

Two builds of the same source with the same compilers are byte-identical, under any supported
CPython; any problem stops the build with a message naming the FMU and the problem (exit status 1).
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))

from auvcosim import build3  # noqa: E402
from auvcosim.build import PLATFORMS, BuildError, build_all, build_systems  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="build", help="output folder (default: build)")
    build3.add_fmi_option(parser)
    parser.add_argument(
        "--platforms",
        default=None,
        help="comma-separated binaries to build: linux64, win64 (default: AUVCOSIM_FMU_PLATFORMS or linux64)",
    )
    args = parser.parse_args(argv)
    platforms = None
    if args.platforms is not None:
        platforms = tuple(p.strip() for p in args.platforms.split(",") if p.strip())
        bad = [p for p in platforms if p not in PLATFORMS] or ([] if platforms else ["(none)"])
        if bad:
            parser.error(f"--platforms {args.platforms!r}: {', '.join(bad)} is not one of {', '.join(PLATFORMS)}")
    try:
        if build3.wants(args, 2):
            build_all(Path(args.out) / "fmus", platforms=platforms)
            build_systems(Path(args.out) / "fmus", Path(args.out) / "ssp")
        build3.build_requested(args, args.out, ssd_folder=build3.SSD3_FOLDER)
    except BuildError as exc:
        print(f"build_fmus.py: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
