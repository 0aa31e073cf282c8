#!/usr/bin/env python3
"""Build every FMU and the SSP archives into one output folder.

    python build_fmus.py [--out build]

writes ``build/fmus/*.fmu`` and ``build/ssp/heading.ssp`` and refreshes the SSD folders under
``ssp/`` (the system descriptions without the FMUs, kept in the repository for reading).

Two builds of the same source are byte-identical; any problem stops the build with a message
naming the FMU and the problem (exit status 1).
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))

from auvcosim.build import BuildError, build_all, build_systems  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="build", help="output folder (default: build)")
    args = parser.parse_args(argv)
    try:
        build_all(Path(args.out) / "fmus")
        build_systems(Path(args.out) / "fmus", Path(args.out) / "ssp")
    except BuildError as exc:
        print(f"build_fmus.py: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
