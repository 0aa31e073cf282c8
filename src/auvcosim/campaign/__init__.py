"""Campaigns: thousands of co-simulations of one SSP system for robustness, sensitivity and convergence studies.

A campaign is a TOML spec (schema in ``docs/campaigns.md``): the system and the variants to
compare, uncertain parameters with their distributions, a design (Monte Carlo, Latin hypercube,
Saltelli, Morris, full-factorial grid), the run settings and the metrics. Every variant runs on
the same samples (common random numbers).

- :func:`load_spec` reads and checks a spec (:mod:`.spec`);
- :func:`sample_table` computes its samples (:mod:`.design`);
- :func:`run_campaign` runs it on Dask, resuming what a folder already holds (:mod:`.engine`,
  :mod:`.runhost`, :mod:`.worker`);
- :func:`read_results` reads the rows back as a DataFrame (:mod:`.store`);
- :func:`write_report` writes ``report.md``, CSV summaries and figures (:mod:`.report`).

Examples
--------
>>> from auvcosim.campaign import load_spec, run_campaign, write_report   # doctest: +SKIP
>>> run_campaign("campaigns/heading-robustness.toml", "out/robustness", workers=2)  # doctest: +SKIP
>>> write_report("out/robustness")                                        # doctest: +SKIP
"""

from .design import SampleTable, sample_table, table_sha256
from .engine import run_campaign
from .spec import Spec, SpecError, check_against_system, load_spec
from .store import ResultStore, StoreError, read_manifest, read_results, read_samples


def write_report(folder, out=None, log=print):
    """Write the report of a campaign folder (see :func:`auvcosim.campaign.report.write_report`)."""
    from .report import write_report as _write

    return _write(folder, out=out, log=log)


__all__ = [
    "Spec",
    "SpecError",
    "StoreError",
    "SampleTable",
    "ResultStore",
    "load_spec",
    "check_against_system",
    "sample_table",
    "table_sha256",
    "run_campaign",
    "read_results",
    "read_samples",
    "read_manifest",
    "write_report",
]
