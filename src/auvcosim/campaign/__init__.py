"""Campaigns: thousands of co-simulations of one SSP system for robustness, sensitivity and convergence studies.

A campaign is a TOML spec (schema in ``docs/campaigns.md``): the system and the variants to
compare, uncertain parameters with their distributions, a design (Monte Carlo, Latin hypercube,
Saltelli, Morris, full-factorial grid), the run settings and the metrics. Every variant runs on
the same samples (common random numbers).

- :func:`load_spec` reads and checks a spec (:mod:`.spec`);
- :func:`sample_table` computes its samples (:mod:`.design`);
- :func:`run_campaign` runs it on Dask, resuming what a folder already holds (:mod:`.engine`,
  :mod:`.runhost`, :mod:`.worker`);
- :func:`read_results` reads the rows back, verified, as a DataFrame; :func:`repair` quarantines
  damaged files (:mod:`.store`);
- :func:`write_report` writes ``report.md``, CSV summaries and figures (:mod:`.report`).

Examples
--------
>>> from auvcosim.campaign import load_spec, run_campaign, write_report   # doctest: +SKIP
>>> # in a script, under if __name__ == "__main__": (the embedded cluster's workers import it)
>>> run_campaign("campaigns/heading-robustness.toml", "out/robustness", workers=2)  # doctest: +SKIP
>>> write_report("out/robustness")                                        # doctest: +SKIP
"""

import importlib

_EXPORTS = {
    "SampleTable": ".design",
    "sample_table": ".design",
    "table_sha256": ".design",
    "run_campaign": ".engine",
    "Spec": ".spec",
    "SpecError": ".spec",
    "check_against_system": ".spec",
    "load_spec": ".spec",
    "ResultStore": ".store",
    "StoreError": ".store",
    "DamagedStore": ".store",
    "repair": ".store",
    "read_manifest": ".store",
    "read_results": ".store",
    "read_samples": ".store",
    "write_report": ".report",
}


def __getattr__(name):
    # imported on first use, so that a worker's run host (python -m auvcosim.campaign.runhost)
    # starts without loading Dask, pyarrow and SALib
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Spec",
    "SpecError",
    "StoreError",
    "DamagedStore",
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
    "repair",
    "write_report",
]
