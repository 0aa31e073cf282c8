"""SSP files: schema-valid, portable profile, committed SSD folders in sync with the code, parameter sets.

Every shipped system binds one parameter set per component (its canonical variant), so every SSP 1.0
importer reads the same values; the other variants are files of their own that our master applies by
name. Here: the merged-bindings reading of SSP 1.0 gives exactly the canonical variant, and every
variant applied by our master gives exactly the parameters that the models define for it.
"""

import zipfile

import pytest
from fmpy.ssp.ssd import read_ssd
from lxml import etree

from auvcosim.build import ROOT, systems
from auvcosim.master import Simulator, simulate
from auvcosim.master.archive import Workspace
from auvcosim.master.ssd import parse_ssd
from auvcosim.master.system import validate_path
from auvcosim.models import params as P
from auvcosim.systems import climb as C
from auvcosim.systems import heading as H
from auvcosim.systems.fmi3 import systems3
from auvcosim.systems.sspwriter import rebind_ssp, system_files

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
FOLDERS = {name: ROOT / "ssp" / name for name in ("heading", "climb")}
FOLDERS.update({name: ROOT / "ssp3" / name for name in ("heading3", "climb3", "heading-mixed", "climb-mixed")})
HEADING_LIKE = ("heading", "heading3", "heading-mixed")
CANONICAL = {"heading": "C-asmc-do-aw-robust-bl", "climb": "asmc-do-aw-robust-bl-clip"}


def model_variants(system):
    """{variant: {component: {parameter: value}}} from the model definitions (params.py, systems/)."""
    if system in HEADING_LIKE:
        return H.parameter_sets()
    return {name: C.variant_parameters(name) for name in [*C.VARIANTS, *C.TUNED]}


def canonical(system):
    return CANONICAL["heading" if system in HEADING_LIKE else "climb"]


def typed(value):
    """A model value as (SSV type, value), the way the writer stores it."""
    if isinstance(value, bool):
        return ("Boolean", value)
    if isinstance(value, int):
        return ("Integer", value)
    return ("Real", float(value))


def ssv_values(path):
    """{parameter: (SSV type, value)} of one .ssv file, read with lxml alone."""
    out = {}
    for p in etree.parse(str(path)).getroot().find(f"{SSV}Parameters"):
        node = p[0]
        kind = etree.QName(node).localname
        text = node.get("value")
        value = {"Real": float, "Integer": int, "Boolean": lambda t: t in ("true", "1"), "String": str}[kind](text)
        out[p.get("name")] = (kind, value)
    return out


def merged_bindings(folder):
    """What a conforming SSP 1.0 importer applies: per component, all bindings in order, later values win."""
    root = etree.parse(str(folder / "SystemStructure.ssd")).getroot()
    result, counts = {}, {}
    for comp in root.iter(f"{SSD}Component"):
        bindings = comp.findall(f"{SSD}ParameterBindings/{SSD}ParameterBinding")
        counts[comp.get("name")] = len(bindings)
        for b in bindings:
            result.setdefault(comp.get("name"), {}).update(ssv_values(folder / b.get("source")))
    return result, counts


def test_committed_ssd_folders_are_up_to_date():
    for name, spec in systems().items():
        for rel, text in system_files(spec).items():
            path = ROOT / "ssp" / name / rel
            assert path.is_file() and path.read_text("utf-8") == text, f"run python build_fmus.py ({path})"
        written = {p.relative_to(ROOT / "ssp" / name).as_posix() for p in (ROOT / "ssp" / name).rglob("*.s*")}
        assert written == set(system_files(spec)), f"stale files in ssp/{name}: run python build_fmus.py"


@pytest.mark.parametrize("system", ["heading", "climb"])
def test_auvcosim_validate_finds_no_problem_in_the_shipped_systems(ssp_dir, system):
    report = validate_path(ssp_dir / f"{system}.ssp")  # with the SSP 1.0 schema of every file and fmpy's FMU checks
    assert report.problems == []
    assert not [w for w in report.warnings if "ParameterBindings" in w]  # nothing another importer reads differently
    for name in model_variants(system):
        assert validate_path(ssp_dir / f"{system}.ssp", schema=False, parameter_set=name).problems == [], name


def test_heading_ssp_is_valid_and_portable(heading_ssp):
    ssd = read_ssd(str(heading_ssp), validate=True)
    assert [c.name for c in ssd.system.elements] == ["plant", "actuator", "controller"]
    with zipfile.ZipFile(heading_ssp) as z:
        names = z.namelist()
    assert "SystemStructure.ssd" in names
    assert all(n == "SystemStructure.ssd" or n.startswith("resources/") for n in names)
    text = (ROOT / "ssp/heading/SystemStructure.ssd").read_text("utf-8")
    assert 'version="1.0"' in text and "<ssd:" in text and "<osp:FixedStepAlgorithm" in text
    assert len(systems()["heading"].parameter_sets) == len(P.variants()) + len(H.TUNED)


@pytest.mark.parametrize("system", list(FOLDERS))
def test_the_merged_bindings_of_ssp_1_0_are_exactly_the_canonical_variant(system):
    merged, counts = merged_bindings(FOLDERS[system])
    expected = model_variants(system)[canonical(system)]
    # one binding per component that has parameters, none for the others (the climb's plant)
    assert counts == {c: (1 if c in expected else 0) for c in counts}
    assert merged == {comp: {k: typed(v) for k, v in values.items()} for comp, values in expected.items()}
    # and every bound .ssv names that one set
    root = etree.parse(str(FOLDERS[system] / "SystemStructure.ssd")).getroot()
    for b in root.iter(f"{SSD}ParameterBinding"):
        assert etree.parse(str(FOLDERS[system] / b.get("source"))).getroot().get("name") == canonical(system)


@pytest.mark.parametrize("system", list(FOLDERS))
def test_every_variant_read_by_our_master_is_the_model_definition(system):
    problems = []
    with Workspace() as ws:
        files = ws.open_system(FOLDERS[system], problems)
        parsed = parse_ssd(files, problems, schema=True)
    assert problems == []
    defined = model_variants(system)
    assert list(parsed.parameter_sets)[0] == canonical(system)  # the default: the bound set
    assert set(parsed.parameter_sets) == set(defined)
    for name, ps in parsed.parameter_sets.items():
        assert ps.bound == (name == canonical(system)), name
        got = {comp: {k: (v.type, v.value) for k, v in vals.items()} for comp, vals in ps.values.items()}
        assert got == {comp: {k: typed(v) for k, v in vals.items()} for comp, vals in defined[name].items()}, name


def test_fmi3_systems_carry_the_same_parameter_files():
    for name, spec in systems3().items():
        base = systems()["heading" if name.startswith("heading") else "climb"]
        ours, theirs = system_files(spec), system_files(base)
        assert set(ours) == set(theirs)
        assert all(ours[rel] == theirs[rel] for rel in ours if rel.endswith(".ssv")), name


def _start_values(sim, variant):
    plan = sim.plan(variant, stop_time=0.1, record=[])
    return {c: {var.name: value for var, value in cp.start_values} for c, cp in plan.components.items()}


@pytest.mark.parametrize("system", ["heading", "climb"])
def test_the_master_applies_each_variant_by_name_as_the_models_define_it(ssp_dir, system):
    defined = model_variants(system)
    with Simulator(ssp_dir / f"{system}.ssp") as sim:
        assert sim.plan(None, stop_time=0.1, record=[]).parameter_set == canonical(system)
        for name, values in defined.items():
            got = _start_values(sim, name)
            want = {c: {} for c in got}
            for comp, vals in values.items():
                want[comp] = {k: typed(v)[1] for k, v in vals.items()}
            assert got == want, name
            assert all(type(got[c][k]) is type(want[c][k]) for c in got for k in got[c]), name


def test_rebind_ssp_binds_another_variant_for_importers_that_read_only_bindings(ssp_dir, tmp_path):
    source = ssp_dir / "heading.ssp"
    out = rebind_ssp(source, "C-pid", tmp_path / "heading-C-pid.ssp")
    read_ssd(str(out), validate=True)
    with zipfile.ZipFile(source) as a, zipfile.ZipFile(out) as b:
        assert sorted(a.namelist()) == sorted(b.namelist())
        changed = [n for n in a.namelist() if a.read(n) != b.read(n)]
    assert changed == ["SystemStructure.ssd"]
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(out) as z:
        z.extractall(folder)
    merged, counts = merged_bindings(folder)
    assert set(counts.values()) == {1}
    pid = model_variants("heading")["C-pid"]
    assert merged == {c: {k: typed(v) for k, v in vals.items()} for c, vals in pid.items()}
    # our master sees the same variants, now with C-pid bound and first
    with Simulator(out) as sim:
        assert list(sim.system.parameter_sets)[0] == "C-pid"
        assert set(sim.system.parameter_sets) == set(H.parameter_sets())
        with Simulator(source) as ref:
            for name in ("C-pid", "C-asmc-do-aw-robust-bl", "U1-asmc-do-aw-robust-bl"):
                assert _start_values(sim, name) == _start_values(ref, name), name
    with pytest.raises(ValueError, match="no variant 'nope'; known: C-asmc-do-aw-robust-bl, "):
        rebind_ssp(source, "nope", tmp_path / "nope.ssp")
    assert not (tmp_path / "nope.ssp").exists()


def test_rebind_ssp_names_what_is_wrong_with_its_input(ssp_dir, tmp_path):
    (tmp_path / "text.ssp").write_text("not a zip")
    with pytest.raises(ValueError, match="text.ssp: cannot be read as an .ssp archive"):
        rebind_ssp(tmp_path / "text.ssp", "C-pid", tmp_path / "o.ssp")
    with zipfile.ZipFile(ssp_dir / "heading.ssp") as z, zipfile.ZipFile(tmp_path / "cut.ssp", "w") as cut:
        for name in z.namelist():
            if name != "resources/variants/C-pid/plant.ssv":
                cut.writestr(name, z.read(name))
    with pytest.raises(ValueError, match="cut.ssp: has no entry 'resources/variants/C-pid/plant.ssv'"):
        rebind_ssp(tmp_path / "cut.ssp", "C-pid", tmp_path / "o.ssp")
    assert not (tmp_path / "o.ssp").exists() and not (tmp_path / "o.ssp.partial").exists()


_ECOS = """
import os, sys
from ecospy import EcosSimulation
with EcosSimulation(ssp_path=sys.argv[1], step_size=1e-3) as sim:
    sim.init(parameter_set=None if sys.argv[2] == "-" else sys.argv[2])
    sim.step(int(sys.argv[3]))
    print("psi", repr(sim.get_real("plant::psi")))
    sim.terminate()
sys.stdout.flush()
os._exit(0)
"""


def test_ecos_applies_the_bound_variant_by_name_and_a_rebound_one(ssp_dir, tmp_path):
    """Ecos (a subprocess each: ecos prints to stdout, and a host failure must not end the session)."""
    import subprocess
    import sys

    probe = subprocess.run([sys.executable, "-c", "import ecospy"], capture_output=True, text=True, timeout=120)
    if probe.returncode != 0:
        pytest.skip(f"ecospy cannot be loaded: {(probe.stderr.strip().splitlines() or ['?'])[-1]}")
    script = tmp_path / "ecos_run.py"
    script.write_text(_ECOS)
    heading = ssp_dir / "heading.ssp"
    pid = rebind_ssp(heading, "C-pid", tmp_path / "heading-C-pid.ssp")

    def ecos(ssp, name):
        r = subprocess.run(
            [sys.executable, str(script), str(ssp), name, "2000"], capture_output=True, text=True, timeout=300
        )
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
        return float([line for line in r.stdout.splitlines() if line.startswith("psi ")][-1].split()[1])

    def ours(name):
        r = simulate(heading, name, stop_time=2.0, algorithm="jacobi", record=["plant.psi"])  # ecos is Jacobi
        return float(r["plant.psi"][-1])

    canonical = ecos(heading, "C-asmc-do-aw-robust-bl")
    assert canonical == pytest.approx(ours("C-asmc-do-aw-robust-bl"), rel=0, abs=1e-12)
    rebound = ecos(pid, "C-pid")
    assert rebound == pytest.approx(ours("C-pid"), rel=0, abs=1e-12)
    assert abs(rebound - canonical) > 1e-3  # the two variants differ: the name reached the FMUs
    # Ecos sees only bound sets: an unbound variant's name applies nothing, as no name does
    assert ecos(heading, "C-pid") == ecos(heading, "-")
