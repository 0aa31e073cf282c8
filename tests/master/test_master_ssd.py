"""SSD/SSV parsing: variants, inline values, prefixes, OSP annotations, load_system."""

import numpy as np
import pytest
from master_support import GAIN, RAMP, SSC, SSD, SSV, chain_system, write_system

from auvcosim.master import InvalidSystemError, load_system, simulate
from auvcosim.master.system import validate_system


def test_load_system_reads_components_connections_and_fmus(fixture_fmus, tmp_path, temp_root):
    ssp = chain_system(tmp_path / "c", fixture_fmus, ssp=True)
    system = load_system(ssp, temp_dir=temp_root)
    assert [c.name for c in system.components] == ["src", "gain", "int"]
    assert [c.label for c in system.connections] == ["src.y -> gain.u", "gain.y -> int.u"]
    assert system.base_step == 0.1 and system.default_experiment.stop == 1.0
    assert system.parameter_sets["base"].values["gain"]["k"].value == 3.0
    assert system.fmus["gain"].depends_on("y") == {"u"}
    assert system.fmus["int"].depends_on("x") == frozenset()
    assert list(temp_root.iterdir()) == []
    # a loaded System can be simulated as it is
    r = simulate(system)
    assert r["int.x"][-1] == pytest.approx(3 * 0.01 * 45)


def test_variants_are_selected_by_parameter_set_name(fixture_fmus, tmp_path):
    comps = [
        dict(
            name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("slow", {"slope": 1.0}), ("fast", {"slope": 4.0})]
        ),
        dict(name="g", fmu="mfx_gain", connectors=GAIN, bindings=[("slow", {"k": 1.0}), ("fast", {"k": 2.0})]),
    ]
    folder = write_system(tmp_path / "v", fixture_fmus, comps, [("src.y", "g.u")])
    default = simulate(folder)
    fast = simulate(folder, parameter_set="fast")
    assert default.meta["parameter_set"] == "slow"  # the first variant by default
    assert fast.meta["parameter_set"] == "fast"
    assert default["g.y"][-1] == pytest.approx(1.0)
    assert fast["g.y"][-1] == pytest.approx(8.0)
    # other importers read these bindings differently: the run says so
    merged = [w for w in fast.meta["warnings"] if "ParameterBindings of different parameter sets" in w]
    assert len(merged) == 1 and merged[0].startswith("components 'src', 'g': ")


def test_listed_variants_are_applied_by_name_in_place_of_the_bound_set(fixture_fmus, tmp_path):
    comps = [
        dict(
            name="src",
            fmu="mfx_ramp",
            connectors=RAMP,
            bindings=[("slow", {"slope": 1.0})],
            variants=[("fast", {"slope": 4.0}), ("offset", {"slope": 1.0, "offset": 0.5})],
        ),
        dict(
            name="g", fmu="mfx_gain", connectors=GAIN, bindings=[("slow", {"k": 1.0})], variants=[("fast", {"k": 3.0})]
        ),
    ]
    folder = write_system(tmp_path / "v", fixture_fmus, comps, [("src.y", "g.u")])
    report = validate_system(folder, schema=True)  # the annotation passes the SSP 1.0 schema
    assert report.problems == [] and not [w for w in report.warnings if "ParameterBindings" in w]
    system = load_system(folder)
    assert list(system.parameter_sets) == ["slow", "fast", "offset"]
    assert [ps.bound for ps in system.parameter_sets.values()] == [True, False, False]
    assert [b.source for b in system.component("src").variant_bindings] == [
        "resources/variants/fast/src.ssv",
        "resources/variants/offset/src.ssv",
    ]
    default, fast = simulate(folder), simulate(folder, parameter_set="fast")
    assert default.meta["parameter_set"] == "slow" and fast.meta["parameter_set"] == "fast"
    assert default["g.y"][-1] == 1.0 and fast["g.y"][-1] == 12.0  # slope 4, k 3
    # a variant is complete: 'offset' gives g no file, so g runs with its FMU's k = 2, not the bound 1
    offset = simulate(folder, parameter_set="offset")
    assert offset["g.y"][-1] == 2.0 * (0.5 + 1.0)
    assert any("gives no values to component 'g'" in w for w in offset.meta["warnings"])


def test_a_listed_variant_named_like_a_bound_set_is_refused(fixture_fmus, tmp_path):
    comps = [
        dict(
            name="src",
            fmu="mfx_ramp",
            connectors=RAMP,
            bindings=[("slow", {"slope": 1.0})],
            variants=[("slow", {"slope": 4.0})],
        )
    ]
    folder = write_system(tmp_path / "v", fixture_fmus, comps)
    with pytest.raises(
        InvalidSystemError,
        match=r"parameter set 'slow': component 'src' lists it in annotation "
        r"'auvcosim.variants' \('resources/variants/slow/src.ssv'\) but it is also a bound parameter set",
    ):
        load_system(folder)


def _ssd(body_components, extra=""):
    return (
        f'<?xml version="1.0"?>\n<ssd:SystemStructureDescription xmlns:ssd="{SSD}" xmlns:ssc="{SSC}" '
        f'xmlns:ssv="{SSV}" xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" '
        f'name="s"><ssd:System name="s"><ssd:Elements>{body_components}</ssd:Elements></ssd:System>'
        f'<ssd:DefaultExperiment startTime="0" stopTime="0.5"><ssd:Annotations>'
        f'<ssc:Annotation type="com.opensimulationplatform"><osp:FixedStepAlgorithm baseStepSize="0.1"/>'
        f"</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>{extra}</ssd:SystemStructureDescription>"
    )


def test_inline_values_prefix_and_unwrapped_fixed_step_algorithm(fixture_fmus, tmp_path):
    folder = chain_system(tmp_path / "c", fixture_fmus)  # for resources/
    comp = (
        '<ssd:Component name="r" source="resources/mfx_ramp.fmu"><ssd:Connectors>'
        '<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>'
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        '<ssv:ParameterSet name="inline"><ssv:Parameters>'
        '<ssv:Parameter name="slope"><ssv:Real value="4"/></ssv:Parameter>'
        '<ssv:Parameter name="offset"><ssv:Real value="0.5"/></ssv:Parameter>'
        "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>"
        '<ssd:ParameterBinding prefix="" source="resources/src_base.ssv"/>'
        "</ssd:ParameterBindings></ssd:Component>"
    )
    (folder / "SystemStructure.ssd").write_text(_ssd(comp))
    system = load_system(folder / "SystemStructure.ssd")
    assert system.base_step == 0.1  # osp:FixedStepAlgorithm directly in the annotation
    assert list(system.parameter_sets) == ["inline", "base"]
    r = simulate(folder / "SystemStructure.ssd")
    assert np.allclose(r["r.y"], 0.5 + 4.0 * r.time, rtol=0, atol=1e-12) and len(r) == 6
    r = simulate(folder, parameter_set="base")  # slope = 1 from the .ssv, offset keeps its start value 0
    assert np.allclose(r["r.y"], r.time, rtol=0, atol=1e-12)


def test_system_level_bindings_use_hierarchical_names(fixture_fmus, tmp_path):
    folder = chain_system(tmp_path / "c", fixture_fmus)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text().replace(
        "</ssd:Connections></ssd:System>",
        '</ssd:Connections><ssd:ParameterBindings><ssd:ParameterBinding prefix="gain.">'
        '<ssd:ParameterValues><ssv:ParameterSet name="base"><ssv:Parameters>'
        '<ssv:Parameter name="k"><ssv:Real value="10"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>'
        "</ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings></ssd:System>",
    )
    ssd.write_text(text)
    r = simulate(folder)
    assert r["gain.y"][-1] == pytest.approx(10.0)  # the system level wins over the component's k = 3


def test_unsupported_constructs_are_reported_not_ignored(fixture_fmus, tmp_path):
    folder = chain_system(tmp_path / "c", fixture_fmus)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    text = text.replace("<ssd:Elements>", '<ssd:Elements><ssd:System name="inner"/>', 1)
    text = text.replace(
        "</ssd:Connections>",
        '<ssd:Connection startConnector="in" endElement="gain" endConnector="u"/>'
        '<ssd:Connection startElement="src" startConnector="y" endElement="int" endConnector="u">'
        "<ssc:BooleanMappingTransformation/></ssd:Connection></ssd:Connections>",
    )
    ssd.write_text(text)
    with pytest.raises(InvalidSystemError) as info:
        load_system(folder)
    p = info.value.problems
    assert any("element 'inner' (ssd:System)" in x and "nested systems are not supported" in x for x in p)
    assert any("system's own connectors" in x for x in p)
    assert any("BooleanMappingTransformation is not supported" in x for x in p)
    assert any("connector 'int.u': input connected twice" in x for x in p)


def test_wrong_root_and_version(tmp_path):
    (tmp_path / "SystemStructure.ssd").write_text('<?xml version="1.0"?><x/>')
    with pytest.raises(InvalidSystemError, match="expected ssd:SystemStructureDescription"):
        load_system(tmp_path)
    (tmp_path / "SystemStructure.ssd").write_text(_ssd("").replace('version="1.0" name="s"', 'version="2.0" name="s"'))
    with pytest.raises(InvalidSystemError, match=r"is SSP 2\.x \(version='2\.0'\); this master reads SSP 1\.0 only"):
        load_system(tmp_path)
