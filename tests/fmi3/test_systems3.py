"""Systems with FMI 3.0 components: the specs, the SSP versions the writer picks, packing mixed systems."""

import dataclasses
import zipfile
from pathlib import Path

import pytest
from fmpy.ssp.ssd import read_ssd

from auvcosim.systems.climb import climb_system
from auvcosim.systems.fmi3 import systems3, with_fmi3
from auvcosim.systems.heading import heading_system
from auvcosim.systems.sspwriter import (
    ComponentSpec,
    ConnectionSpec,
    Connector,
    SystemSpec,
    pack_ssp,
    ssd_text,
    ssp_version,
    system_files,
)

ROOT = Path(__file__).resolve().parents[2]


def test_fmi3_systems_are_the_fmi2_systems_with_fmi3_components():
    s3 = systems3()
    assert list(s3) == ["heading3", "climb3", "heading-mixed", "climb-mixed"]
    base = {"heading3": heading_system(), "climb3": climb_system()}
    base["heading-mixed"], base["climb-mixed"] = base["heading3"], base["climb3"]
    fmi3 = {
        "heading3": {"plant", "actuator", "controller"},
        "climb3": {"plant", "actuator", "yaw", "pitch", "guidance"},
        "heading-mixed": {"plant", "controller"},
        "climb-mixed": {"plant", "guidance"},
    }
    for name, spec in s3.items():
        ref = base[name]
        assert spec.connections == ref.connections and spec.parameter_sets == ref.parameter_sets, name
        assert (spec.default_variant, spec.base_step, spec.stop_time) == (
            ref.default_variant,
            ref.base_step,
            ref.stop_time,
        )
        for c, r in zip(spec.components, ref.components):
            assert (c.name, c.connectors, c.step_size) == (r.name, r.connectors, r.step_size)
            if c.name in fmi3[name]:
                assert (c.fmi, c.fmu) == (3, "fmi3/" + r.fmu)
            else:
                assert (c.fmi, c.fmu) == (2, r.fmu)
        assert ssp_version(spec) == "1.0", name  # scalar connectors only: fmpy's SSP 1.0 reader takes it


def test_fmi2_systems_are_written_exactly_as_before():
    # the writer's FMI 3.0 extensions leave SSP 1.0 systems byte for byte as committed under ssp/
    for name, spec in {"heading": heading_system(), "climb": climb_system()}.items():
        for rel, text in system_files(spec).items():
            assert (ROOT / "ssp" / name / rel).read_text("utf-8") == text, f"{name}/{rel}"


def test_unknown_component_is_named():
    with pytest.raises(ValueError, match="system heading: no component rudder"):
        with_fmi3(heading_system(), "x", ("plant", "rudder"))


def _array_system():
    f64 = "Float64"
    return SystemSpec(
        "arrays",
        [
            ComponentSpec(
                "a",
                "fmi3/ArrayProbe3.fmu",
                [Connector("fin", "output", f64, "rad", dims=(4,)), Connector("cmd", "input", f64, "rad", dims=(3,))],
                fmi=3,
            ),
            ComponentSpec("b", "fmi3/ArrayProbe3.fmu", [Connector("cmd", "input", f64, "rad", dims=(3,))], fmi=3),
            ComponentSpec("e", "fmi3/EmptyController3.fmu", [Connector("in0", "input", f64, "rad")], fmi=3),
        ],
        [
            ConnectionSpec("a.fin", "b.cmd", start_indices=(1, 2, 3)),
            ConnectionSpec("a.fin", "e.in0", start_indices=(4,)),
        ],
        {"v": {"a": {"k": 2.0}}},
        {"rad": {"rad": 1}},
    )


def test_array_connectors_make_an_ssp_2_0_document():
    spec = _array_system()
    assert ssp_version(spec) == "2.0"
    text = ssd_text(spec)
    assert ' version="2.0" name="arrays"' in text
    assert (
        '<ssd:Connector name="fin" kind="output"><ssc:Float64 unit="rad"/><ssc:Dimension size="4"/></ssd:Connector>'
        in text
    )
    assert 'startConnector="fin" startIndices="1 2 3" endElement="b" endConnector="cmd"/>' in text
    assert 'startConnector="fin" startIndices="4" endElement="e" endConnector="in0"/>' in text
    assert 'version="2.0" name="v"' in system_files(spec)["resources/a.ssv"]
    # one scalar FMI 3.0 type name is enough to need SSP 2.0 as well
    scalar = dataclasses.replace(spec, components=spec.components[2:], connections=[])
    assert ssp_version(scalar) == "2.0"
    assert (
        ssp_version(dataclasses.replace(scalar, components=[ComponentSpec("e", "x.fmu", [Connector("in0", "input")])]))
        == "1.0"
    )


def test_mixed_system_packs_fmi2_and_fmi3_fmus_and_reads_in_fmpy(fmu_dir, fmi3_dir, tmp_path):
    spec = SystemSpec(
        "mixed",
        [
            ComponentSpec(
                "plant",
                "AuvHeadingPlant.fmu",
                [Connector("delta_r", "input", unit="rad"), Connector("psi", "output", unit="rad")],
            ),
            ComponentSpec(
                "probe",
                "fmi3/ArrayProbe3.fmu",
                [Connector("total", "output", unit="rad")],
                fmi=3,
            ),
            ComponentSpec("empty", "fmi3/EmptyController3.fmu", [Connector("in0", "input", unit="rad")], fmi=3),
        ],
        [ConnectionSpec("probe.total", "plant.delta_r"), ConnectionSpec("plant.psi", "empty.in0")],
        {"v": {"probe": {"k": 3.0}}},
        {"rad": {"rad": 1}},
    )
    path = pack_ssp(spec, {2: fmu_dir, 3: fmi3_dir}, tmp_path / "mixed.ssp")
    ssd = read_ssd(str(path), validate=True)  # fmpy's SSP 1.0 schema check
    assert ssd.version == "1.0"
    assert [(c.name, c.source) for c in ssd.system.elements] == [
        ("plant", "resources/AuvHeadingPlant.fmu"),
        ("probe", "resources/fmi3/ArrayProbe3.fmu"),
        ("empty", "resources/fmi3/EmptyController3.fmu"),
    ]
    with zipfile.ZipFile(path) as z:
        assert z.read("resources/AuvHeadingPlant.fmu") == (fmu_dir / "AuvHeadingPlant.fmu").read_bytes()
        assert z.read("resources/fmi3/ArrayProbe3.fmu") == (fmi3_dir / "ArrayProbe3.fmu").read_bytes()
    with pytest.raises(FileNotFoundError, match="component probe is an FMI 3 FMU; no folder given for it"):
        pack_ssp(spec, {2: fmu_dir}, tmp_path / "no.ssp")
    assert not (tmp_path / "no.ssp").exists()


def test_committed_ssd3_folders_are_up_to_date():
    """ssp3/<name>/ is what build_fmus.py writes (the FMI 3.0 and mixed systems without their FMUs)."""
    for name, spec in systems3().items():
        for rel, text in system_files(spec).items():
            path = ROOT / "ssp3" / name / rel
            assert path.is_file() and path.read_text("utf-8") == text, f"run python build_fmus.py ({path})"
