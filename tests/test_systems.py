"""SSP files: schema-valid, portable profile, committed SSD folder in sync with the code."""

import zipfile

from fmpy.ssp.ssd import read_ssd

from auvcosim.build import ROOT, systems
from auvcosim.models import params as P
from auvcosim.systems.sspwriter import system_files


def test_committed_ssd_folders_are_up_to_date():
    for name, spec in systems().items():
        for rel, text in system_files(spec).items():
            path = ROOT / "ssp" / name / rel
            assert path.is_file() and path.read_text("utf-8") == text, f"run python build_fmus.py ({path})"


def test_heading_ssp_is_valid_and_portable(heading_ssp):
    ssd = read_ssd(str(heading_ssp), validate=True)
    assert [c.name for c in ssd.system.elements] == ["plant", "actuator", "controller"]
    with zipfile.ZipFile(heading_ssp) as z:
        names = z.namelist()
    assert "SystemStructure.ssd" in names
    assert all(n == "SystemStructure.ssd" or n.startswith("resources/") for n in names)
    text = (ROOT / "ssp/heading/SystemStructure.ssd").read_text("utf-8")
    assert 'version="1.0"' in text and "<ssd:" in text and "<osp:FixedStepAlgorithm" in text
    # every variant is a parameter set; the first binding of each component is the default
    assert len(systems()["heading"].parameter_sets) == len(P.variants())
    first = text.index("ParameterBinding source=")
    assert "C-asmc-do-aw-robust-bl" in text[first : first + 80]
