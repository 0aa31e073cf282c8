"""The shipped study data (docs/studies/): every table and every number of its README recomputed
from its result table, and the data tied to the shipped spec."""

import json

import pandas as pd
import pytest

from auvcosim.build import ROOT
from auvcosim.campaign import load_spec, sample_table, table_sha256
from auvcosim.campaign.ship import csv_text, key_numbers, read_csv_text, tables, unit_samples
from auvcosim.campaign.spec import run_samples

STUDIES = ROOT / "docs" / "studies"
SHIPPED = sorted(p for p in STUDIES.iterdir() if (p / "study.json").exists()) if STUDIES.exists() else []


@pytest.mark.parametrize("study", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_tables_and_readme_are_recomputed_from_the_result_table(study):
    meta = json.loads((study / "study.json").read_text("utf-8"))
    df = pd.read_parquet(study / "results.parquet")
    manifest = meta["manifest"]
    variants = manifest["variants"]
    if manifest["spec"]["design"]["method"] == "optimize":  # the candidates evaluated: whole generations, in order
        o = manifest["spec"]["optimize"]
        k = df["variant"].nunique()
        assert k % o["population"] == 0 and (k == o["budget"] or o.get("stop") == "converged"), k
        variants = variants[:k]
    ran = run_samples(manifest)  # design.only's samples of the table, else all of them
    assert len(df) == meta["runs"] == len(ran) * len(variants)
    assert sorted(zip(df["sample"], df["variant"])) == sorted((s, v) for s in ran for v in variants)
    # the data belong to the shipped spec of the same name (same spec hash: same samples, laws, metrics)
    spec = load_spec(ROOT / "campaigns" / f"{meta['spec_name']}.toml")
    assert spec.sha256() == meta["spec_sha256"]
    assert set(meta["fmu_kinds"].values()) <= {"native", "pythonfmu"}
    # the sample table regenerated from the spec is the one the campaign ran (its parameter columns may
    # be left out of the shipped table: they are these values, bit for bit)
    assert table_sha256(sample_table(spec)) == meta["samples_sha256"]
    assert not set(meta.get("columns_left_out", [])) & set(df.columns)
    if meta.get("parameters_in_table", True):
        assert set(manifest["parameters"]) <= set(df.columns)
    if manifest["spec"]["design"]["method"] == "optimize":  # candidates: history, tuned gains, README
        from auvcosim.campaign.ship import optimize_texts

        texts = optimize_texts(df, meta)
        assert {p.name for p in study.glob("*.csv")} | {"README.md", "tuned.toml"} == set(texts) | {"README.md"}
        for name, text in texts.items():
            assert (study / name).read_text("utf-8") == text, name
        return
    # study.json is written with sorted keys: the parameters in the spec's order again, the order of
    # the design's columns (a Saltelli design's cross rows AB_j belong to the j-th parameter)
    manifest["parameters"] = {p: manifest["parameters"][p] for p in spec.parameter_names()}
    samples = unit_samples(spec)
    options = {"pairwise": meta.get("pairwise", True), "given": meta.get("given_data", ())}
    recomputed = {name: csv_text(rows) for name, rows in tables(df, manifest, samples, **options).items()}
    assert {p.name for p in study.glob("*.csv")} == set(recomputed)
    for name, text in recomputed.items():
        if name == "sensitivity.csv" and _salib() != meta["versions"].get("SALib"):
            _given_data_agree(read_csv_text((study / name).read_text("utf-8")), read_csv_text(text))
            continue
        assert (study / name).read_text("utf-8") == text, name
    readme = key_numbers({k: read_csv_text(t) for k, t in recomputed.items()}, meta)
    assert (study / "README.md").read_text("utf-8") == readme


def _salib() -> str:
    from importlib.metadata import version

    return version("SALib")


def _given_data_agree(shipped: list[dict], recomputed: list[dict]) -> None:
    """The given-data indices (SALib's delta with its bootstrap, RBD-FAST) are recomputed bit for bit
    only with the SALib release that wrote them (``study.json``): the estimators changed between
    releases (SALib 1.5.1 reports no S1 beside delta, and its delta of plant.c3 for the robust ASMC
    of heading-sobol is 0.099 where 1.6.0 gives 0.042, outside both bootstrap intervals). With
    another release the table must have the same delta rows, and every value must be an index in
    [0, 1] with a finite half-width; the values themselves are only checked with the recording
    release (docs/robustness.md quotes them with it)."""

    def key(r):
        return (r["variant"], r["metric"], r["method"], r["parameter"], r["index"])

    a, b = {key(r) for r in shipped}, {key(r): r for r in recomputed}
    delta = {k for k in a if k[4] == "delta"}
    assert delta and delta <= set(b), sorted(delta - set(b))[:3]
    for r in b.values():
        assert -0.1 <= float(r["value"]) <= 1.1 and float(r["conf"] or 0) >= 0, r


def test_the_quick_check_study_is_shipped_on_the_native_fmus():
    meta = json.loads((STUDIES / "quick-check" / "study.json").read_text("utf-8"))
    assert set(meta["fmu_kinds"].values()) == {"native"}
    assert "native" in load_spec(ROOT / "campaigns" / "quick-check.toml").description


def test_shipped_studies_stay_small():
    """A study ships its data in a few hundred kB at most (the repository is not a data store)."""
    for study in SHIPPED:
        size = sum(p.stat().st_size for p in study.iterdir())
        assert size < 800_000, (study.name, size)
