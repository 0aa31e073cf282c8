"""Malformed systems: every problem is reported at once, each naming its element."""

import os
import stat
import zipfile

import pytest
from master_support import GAIN, PAIR, RAMP, chain_system, write_system

from auvcosim.master import InvalidSystemError, SimulationError, load_system, simulate


def _problems(excinfo):
    return excinfo.value.problems


def _has(problems, *fragments):
    return any(all(f in p for f in fragments) for p in problems)


def test_every_problem_of_a_broken_system_is_reported_together(fixture_fmus, tmp_path):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP + [("n", "output", "Integer")]),
        dict(
            name="gain",
            fmu="mfx_gain",
            connectors=GAIN + [("zzz", "output", "Real")],
            bindings=[("base", {"k": 1.0, "nonexistent": 1.0, "y": 2.0})],
        ),
        dict(
            name="int",
            fmu="mfx_integrator",
            connectors=[("u", "input", "Real"), ("x", "input", "Real")],
            bindings=[("base", {"steps": 3})],
            hint=0.25,
        ),
        dict(name="g2", fmu="mfx_gain", connectors=GAIN),
        dict(name="g3", fmu="mfx_gain", connectors=GAIN),
        dict(name="lost", fmu="mfx_gain", connectors=GAIN, source="resources/missing.fmu"),
    ]
    conns = [
        ("src.y", "ghost.u"),  # unknown component
        ("src.y", "gain.nope"),  # connector not declared in the SSD
        ("gain.u", "int.u"),  # starts at an input
        ("src.n", "g2.u"),  # Integer -> Real
        ("src.y", "gain.u"),
        ("g2.y", "gain.u"),  # gain.u connected twice
        ("gain.y", "src.y"),  # ends at an output
    ]
    folder = write_system(tmp_path / "broken", fixture_fmus, comps, conns)
    with pytest.raises(InvalidSystemError) as info:
        load_system(folder)
    p = _problems(info)
    expected = [
        ("connection 'src.y -> ghost.u'", "unknown component 'ghost'"),
        ("connection 'src.y -> gain.nope'", "no connector 'nope'"),
        ("connection 'gain.u -> int.u'", "starts at 'gain.u'", "input"),
        ("connection 'src.n -> g2.u'", "type mismatch, Integer -> Real"),
        ("connector 'gain.u'", "connected twice", "src.y -> gain.u", "g2.y -> gain.u"),
        ("connection 'gain.y -> src.y'", "must end at an input"),
        ("connector 'gain.zzz'", "has no variable 'zzz'"),
        ("connector 'int.x'", "kind 'input' in the SSD but causality 'output' in the FMU"),
        ("parameter set 'base', component 'gain', parameter 'nonexistent'", "no such variable"),
        ("parameter set 'base', component 'gain', parameter 'y'", "cannot be given a value", "it is an output"),
        ("parameter set 'base', component 'int', parameter 'steps'", "cannot be given a value", "local variable"),
        ("component 'int'", "step size hint 0.25", "not an integer multiple", "0.1"),
        ("component 'lost'", "resources/missing.fmu", "not found"),
    ]
    missing = [e for e in expected if not _has(p, *e)]
    assert not missing, f"not reported: {missing}\nreported: {p}"
    # simulate reports the same problems before anything runs
    with pytest.raises(InvalidSystemError) as info2:
        simulate(folder)
    assert set(p) <= set(_problems(info2))


def test_an_fmu_input_not_listed_in_the_ssd_keeps_its_start_value(fixture_fmus, tmp_path):
    comps = [dict(name="g", fmu="mfx_gain", connectors=[("y", "output", "Real")])]
    r = simulate(write_system(tmp_path / "s", fixture_fmus, comps))
    assert (r["g.u"] == 0.0).all() and (r["g.y"] == 0.0).all()


def test_an_input_given_a_value_by_a_parameter_set_keeps_it(fixture_fmus, tmp_path):
    # parameter values are set before fmi2EnterInitializationMode, input values in initialization mode
    # (FMI 2.0 allows inputs to be set from there on); an unconnected input keeps the value for the run
    comps = [
        dict(name="g", fmu="mfx_gain", connectors=[("y", "output", "Real")], bindings=[("base", {"u": 1.5, "k": 2.0})])
    ]
    r = simulate(write_system(tmp_path / "s", fixture_fmus, comps), record=["g.u", "g.y"])
    assert (r["g.u"] == 1.5).all() and (r["g.y"] == 3.0).all()
    r = simulate(write_system(tmp_path / "s", fixture_fmus, comps), parameters={"g.u": -1.0}, record=["g.y"])
    assert (r["g.y"] == -2.0).all()


def test_wrong_parameter_type_and_range(fixture_fmus, tmp_path):
    comps = [dict(name="t", fmu="mfx_types", connectors=[], bindings=[("base", {"scale": 1.5, "label": 3})])]
    with pytest.raises(InvalidSystemError) as info:
        load_system(write_system(tmp_path / "s", fixture_fmus, comps))
    p = _problems(info)
    assert _has(p, "parameter 'scale'", "type Real for a variable of type Integer")
    assert _has(p, "parameter 'label'", "type Integer for a variable of type String")


def test_missing_parameter_set_lists_the_available_ones(fixture_fmus, tmp_path):
    comps = [
        dict(
            name="g",
            fmu="mfx_gain",
            connectors=[("y", "output", "Real")],
            bindings=[("slow", {"k": 1.0}), ("fast", {"k": 5.0})],
        )
    ]
    folder = write_system(tmp_path / "s", fixture_fmus, comps)
    with pytest.raises(InvalidSystemError, match="parameter set 'medium': not found; available: 'slow', 'fast'"):
        simulate(folder, parameter_set="medium")


def test_algebraic_loop_names_the_components(fixture_fmus, tmp_path):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP),
        dict(name="a", fmu="mfx_gain", connectors=GAIN),
        dict(name="b", fmu="mfx_gain", connectors=GAIN),
    ]
    folder = write_system(tmp_path / "loop", fixture_fmus, comps, [("a.y", "b.u"), ("b.y", "a.u")])
    with pytest.raises(InvalidSystemError, match="algebraic loop") as info:
        simulate(folder, strict=True)
    loop = [p for p in _problems(info) if "algebraic loop" in p]
    assert len(loop) == 1 and "'a'" in loop[0] and "'b'" in loop[0] and "'src'" not in loop[0]
    r = simulate(folder, algorithm="jacobi")  # Jacobi breaks the loop with its delay
    assert r.meta["algorithm"] == "jacobi"


def test_initialization_that_does_not_converge_is_a_simulation_error(fixture_fmus, tmp_path, temp_root):
    # p.y2 = b * p.u2 + c * p.u1 fed back to p.u2 with b = 2: every propagation doubles it (Jacobi allows the loop)
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"offset": 1.0})]),
        dict(name="p", fmu="mfx_pair", connectors=PAIR, bindings=[("base", {"b": 2.0, "c": 1.0})]),
    ]
    folder = write_system(tmp_path / "loop", fixture_fmus, comps, [("src.y", "p.u1"), ("p.y2", "p.u2")])
    with pytest.raises(SimulationError, match="initialization did not converge"):
        simulate(folder, algorithm="jacobi", temp_dir=temp_root)
    assert os.listdir(temp_root) == []


def test_experiment_options_are_checked(fixture_fmus, tmp_path):
    folder = write_system(
        tmp_path / "s", fixture_fmus, [dict(name="src", fmu="mfx_ramp", connectors=RAMP)], step=None, stop=None
    )
    with pytest.raises(InvalidSystemError) as info:
        simulate(folder, record=["src.nope", "ghost.y"])
    p = _problems(info)
    assert _has(p, "no base step") and _has(p, "no stop time")
    assert _has(p, "record 'src.nope'", "no variable 'nope'") and _has(p, "record 'ghost.y'")
    with pytest.raises(InvalidSystemError) as info:
        simulate(folder, step_size=0.1, stop_time=1.05, output_interval=0.25)
    p = _problems(info)
    assert _has(p, "not an integer multiple of the step") and _has(p, "output interval 0.25")
    with pytest.raises(ValueError, match="algorithm 'newton'"):
        simulate(folder, algorithm="newton")


# ----------------------------------------------------------------------------- archives and XML


def _zip_with(path, entries, symlink=None):
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
        if symlink:
            info = zipfile.ZipInfo(symlink[0])
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            zf.writestr(info, symlink[1])
    return path


def test_zip_slip_entries_are_refused(fixture_fmus, tmp_path, temp_root):
    good = chain_system(tmp_path / "good", fixture_fmus)
    entries = {f.relative_to(good).as_posix(): f.read_bytes() for f in good.rglob("*") if f.is_file()}
    entries["../escaped.txt"] = b"owned"
    entries["/abs.txt"] = b"owned"
    evil = _zip_with(tmp_path / "evil.ssp", entries, symlink=("resources/link", "/etc/passwd"))
    with pytest.raises(InvalidSystemError) as info:
        simulate(evil, temp_dir=temp_root)
    p = _problems(info)
    assert _has(p, "entry '../escaped.txt'", "'..'")
    assert _has(p, "entry '/abs.txt'", "absolute")
    assert _has(p, "entry 'resources/link'", "symbolic link")
    assert not (tmp_path / "escaped.txt").exists() and not (temp_root.parent / "escaped.txt").exists()
    assert os.listdir(temp_root) == []


def test_zip_slip_inside_an_fmu_is_refused(fixture_fmus, tmp_path):
    bad_fmu = tmp_path / "bad.fmu"
    with zipfile.ZipFile(fixture_fmus["mfx_gain"]) as src, zipfile.ZipFile(bad_fmu, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, src.read(info.filename))
        dst.writestr("../../evil.so", b"x")
    folder = write_system(tmp_path / "s", {"mfx_gain": bad_fmu}, [dict(name="g", fmu="mfx_gain", connectors=[])])
    with pytest.raises(InvalidSystemError, match=r"component 'g'.*entry '\.\./\.\./evil\.so'"):
        load_system(folder)


def test_external_entity_in_the_ssd_is_refused(fixture_fmus, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP-SECRET")
    folder = chain_system(tmp_path / "xxe", fixture_fmus)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text().replace(
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        f'<?xml version="1.0" encoding="UTF-8"?>\n<!DOCTYPE x [<!ENTITY s SYSTEM "file://{secret}">]>\n',
    )
    ssd.write_text(text.replace('name="test">', 'name="&s;">', 1))
    with pytest.raises(InvalidSystemError, match="DOCTYPE") as info:
        load_system(folder)
    assert not any("TOP-SECRET" in p for p in _problems(info))


def test_entity_in_a_parameter_file_is_refused(fixture_fmus, tmp_path):
    folder = chain_system(tmp_path / "xxe", fixture_fmus)
    ssv = folder / "resources" / "gain_base.ssv"
    body = ssv.read_text().split("\n", 1)[1]
    ssv.write_text('<?xml version="1.0"?>\n<!DOCTYPE p [<!ENTITY big "xxxxxxxx">]>\n' + body)
    with pytest.raises(InvalidSystemError, match=r"file 'resources/gain_base.ssv': has a DOCTYPE"):
        load_system(folder)


def test_not_an_ssp(tmp_path):
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(InvalidSystemError, match="neither an .ssp"):
        load_system(tmp_path / "x.txt")
    with pytest.raises(InvalidSystemError, match="not found"):
        load_system(tmp_path / "nothing.ssp")


@pytest.mark.parametrize(
    "extra",
    [(), ("--stop-time", "0.5"), ("--parameter-set", "base", "--step", "0.05", "--algorithm", "jacobi", "--strict")],
)
def test_validate_and_the_pre_flight_of_run_are_one_function(fixture_fmus, tmp_path, monkeypatch, capsys, extra):
    """``auvcosim run`` refuses a system through the same :func:`preflight` call as ``auvcosim validate``,
    with the same options (validate adds only the schemas), so validate reports what run refuses."""
    from auvcosim import cli
    from auvcosim.master import system as S

    folder = write_system(
        tmp_path / "late",
        fixture_fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"slope": 1.0})]),
            dict(name="g", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 1.0})]),
        ],
        [("src.y", "g.u")],
        start=2.0,
        stop=1.0,
    )
    calls = []
    real = S.preflight

    def spy(ws, path, **options):
        calls.append(options)
        return real(ws, path, **options)

    monkeypatch.setattr(S, "preflight", spy)
    assert cli.main(["validate", str(folder), *extra]) == 1
    said = capsys.readouterr()
    assert cli.main(["run", str(folder), "--output", str(tmp_path / "out" / "r.csv"), *extra]) == 2
    refused = capsys.readouterr()
    stop = extra[1] if extra[:1] == ("--stop-time",) else "1"
    problem = f"experiment: stop time {stop} s is before the start time 2 s"
    assert said.out.splitlines() == [f"{folder}: 1 problem", f"  {problem}"]
    assert refused.err.strip() == f"auvcosim: error: {problem}" and refused.out == ""
    assert len(calls) == 2 and calls[0].pop("schema") is True and calls[1].pop("schema") is False
    assert calls[0] == calls[1]  # the same options reach the same checks
    assert not (tmp_path / "out").exists()


def test_simulate_lists_the_problems_of_its_own_options_for_a_broken_system(fixture_fmus, tmp_path):
    """A system the Simulator cannot open is reported with the run's options, as ``auvcosim validate``
    with those options reports it: here the missing FMU and the unknown parameter set, and no
    'no stop time' (the run gives one)."""
    folder = write_system(
        tmp_path / "broken",
        fixture_fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"slope": 1.0})],
                 source="resources/missing.fmu"),
            dict(name="g", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 1.0})]),
        ],
        [("src.y", "g.u")],
        stop=None,
    )  # fmt: skip
    with pytest.raises(InvalidSystemError) as err:
        simulate(folder, parameter_set="nope", stop_time=1.0)
    text = "\n".join(err.value.problems)
    assert "missing.fmu" in text and "parameter set 'nope'" in text, text
    assert "no stop time" not in text, text
