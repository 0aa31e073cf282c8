#!/usr/bin/env python3
"""Build every FMU and the SSP archives into one output folder.

    python build_fmus.py [--out build] [--fmi 2|3|all] [--platforms linux64,win64]

writes ``build/fmus/*.fmu`` and ``build/ssp/{heading,climb}.ssp``, the FMI 3.0 FMUs and systems
into ``build/fmus3/`` and ``build/ssp3/``, and refreshes the SSD folders kept in the repository
under ``ssp/`` and ``ssp3/`` (the system descriptions without the FMUs, for reading). It is
``auvcosim build`` plus that refresh; ``--fmi`` chooses the FMI versions (default all).

Each FMU's binaries/<platform>/<id> library is the project's C FMI layer, compiled here (``$CC``,
gcc or cc for linux64, MinGW-w64's x86_64-w64-mingw32-gcc for win64); the default is linux64 only,
``--platforms linux64,win64`` adds the win64 binaries.

Two builds of the same source with the same compilers are byte-identical, under any supported
CPython; any problem stops the build with one line naming the FMU and the problem (exit status 1;
2 for a bad option or an output folder that cannot be written).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))

from auvcosim.cli import main as cli_main  # noqa: E402


def main(argv=None):
    args = sys.argv[1:] if argv is None else list(argv)
    if any(a in ("-h", "--help") for a in args):
        print(__doc__)
        return 0
    return cli_main(["build", "--refresh-ssd-folders", *args])


if __name__ == "__main__":
    sys.exit(main())
