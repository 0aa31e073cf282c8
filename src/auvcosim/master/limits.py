"""Resource limits of the master's pre-flight: archive extraction and run length.

Archives (an ``.ssp`` and every FMU, also the FMUs of an SSD folder) are checked
against these limits *before* anything is extracted, and all archives opened for
one load share one budget, so an FMU inside an SSP counts against the same total
as the SSP itself. A run whose number of macro steps exceeds :attr:`Limits.max_steps`
is refused before any FMU is instantiated.

Configuration
-------------
Through the API, pass a :class:`Limits` (``limits=`` of
:func:`auvcosim.master.system.preflight`, :func:`auvcosim.master.load_system`,
:class:`auvcosim.master.archive.Workspace`; ``max_steps=`` of
:func:`auvcosim.master.plan.build_plan`). Wherever none is passed, the defaults
below apply, each overridden by an environment variable (read at every load,
so the ``auvcosim`` command and every API call honour it):

=================================  ==========================  =========================
environment variable               attribute                   default
=================================  ==========================  =========================
``AUVCOSIM_MAX_EXTRACT_BYTES``     ``max_extract_bytes``       268435456 (256 MiB)
``AUVCOSIM_MAX_COMPRESSION_RATIO`` ``max_compression_ratio``   100
``AUVCOSIM_MAX_ARCHIVE_ENTRIES``   ``max_entries``             10000
``AUVCOSIM_MAX_STEPS``             ``max_steps``               100000000 (10^8)
=================================  ==========================  =========================

Examples
--------
>>> Limits().max_steps
100000000
>>> Limits.from_env({"AUVCOSIM_MAX_STEPS": "1000"}).max_steps
1000
>>> Limits.from_env({"AUVCOSIM_MAX_STEPS": "many"})
Traceback (most recent call last):
...
ValueError: environment variable AUVCOSIM_MAX_STEPS='many' is not a positive integer
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields

__all__ = [
    "Limits",
    "MIB",
    "ENV_MAX_EXTRACT_BYTES",
    "ENV_MAX_COMPRESSION_RATIO",
    "ENV_MAX_ENTRIES",
    "ENV_MAX_STEPS",
    "RATIO_MIN_BYTES",
]

MIB = 1024**2

ENV_MAX_EXTRACT_BYTES = "AUVCOSIM_MAX_EXTRACT_BYTES"
ENV_MAX_COMPRESSION_RATIO = "AUVCOSIM_MAX_COMPRESSION_RATIO"
ENV_MAX_ENTRIES = "AUVCOSIM_MAX_ARCHIVE_ENTRIES"
ENV_MAX_STEPS = "AUVCOSIM_MAX_STEPS"

RATIO_MIN_BYTES = 1 * MIB
"""Entries smaller than this [bytes] are exempt from the ratio limit (assumed: a small file that
compresses well, e.g. an XML file or a table of zeros, cannot fill a disk; our largest entry
ratio is 8.5:1 for a 9 kB SSD)."""


@dataclass(frozen=True)
class Limits:
    """Limits applied before extracting archives and before running.

    Attributes
    ----------
    max_extract_bytes : int
        Total uncompressed size [bytes] that one load may extract: the ``.ssp`` and every
        FMU together (nested archives count again when they are extracted). Default
        256 MiB (assumed: our largest system, the climb, extracts 4.3 MB; the audit's
        zip bomb expanded 1.8 MB into 1 GiB).
    max_compression_ratio : float
        Largest uncompressed/compressed size ratio of one archive entry of at least
        :data:`RATIO_MIN_BYTES`. Default 100 (assumed: FMU and SSP content compresses by
        at most about 10:1, ours by 8.5:1 at most; zip bombs reach 1000:1 and more).
    max_entries : int
        Entries per archive. Default 10000 (assumed: our SSPs have 64 entries, our FMUs
        34; a million empty entries would exhaust the temporary folder's inodes).
    max_steps : int
        Macro steps per run. Default 10^8 (assumed: the Section 5 system runs about
        16 000 macro steps per second of CPU time, so 10^8 take about 2 hours; far more is
        a typo such as ``--step 1e-300``).
    """

    max_extract_bytes: int = 256 * MIB
    max_compression_ratio: float = 100.0
    max_entries: int = 10_000
    max_steps: int = 100_000_000

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "max_compression_ratio":
                ok = isinstance(value, int | float) and math.isfinite(value) and value >= 1.0
                need = "a finite number >= 1"
            else:
                ok = isinstance(value, int) and not isinstance(value, bool) and value > 0
                need = "a positive integer"
            if not ok:
                raise ValueError(f"Limits.{f.name} = {value!r} is not allowed: it must be {need}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> Limits:
        """The defaults, overridden by the environment variables of the module docstring.

        Parameters
        ----------
        environ : mapping, optional
            Default :data:`os.environ`.

        Raises
        ------
        ValueError
            Naming the variable and its value if a value is not a positive integer (a
            finite number >= 1 for the ratio).
        """
        env = os.environ if environ is None else environ
        values: dict[str, int | float] = {}
        for name, attr in (
            (ENV_MAX_EXTRACT_BYTES, "max_extract_bytes"),
            (ENV_MAX_ENTRIES, "max_entries"),
            (ENV_MAX_STEPS, "max_steps"),
        ):
            text = env.get(name)
            if text is None or not text.strip():
                continue
            try:
                value = int(text.strip().replace("_", ""))
            except ValueError:
                value = 0
            if value <= 0:
                raise ValueError(f"environment variable {name}={text!r} is not a positive integer")
            values[attr] = value
        text = env.get(ENV_MAX_COMPRESSION_RATIO)
        if text is not None and text.strip():
            try:
                ratio = float(text)
            except ValueError:
                ratio = math.nan
            if not (math.isfinite(ratio) and ratio >= 1.0):
                raise ValueError(f"environment variable {ENV_MAX_COMPRESSION_RATIO}={text!r} is not a number >= 1")
            values["max_compression_ratio"] = ratio
        return cls(**values)  # type: ignore[arg-type]
