"""documentation/index.html and documentation/licenses/ of the five FMI 3.0 FMUs."""

import pytest
from fmu_docs import check_documentation, check_licenses

NAMES = ("AuvHeadingPlant", "RudderActuator", "AttitudeController", "Auv6DofPlant", "ClimbGuidance")


@pytest.mark.parametrize("name", NAMES)
def test_documentation_is_html_with_the_model_descriptions_variables(models3_dir, name):
    check_documentation(models3_dir / f"{name}.fmu", name)


@pytest.mark.parametrize("name", NAMES)
def test_licence_texts_of_everything_bundled(models3_dir, name):
    # pythonfmu3 (its Python package, binaries with cppfmu, sources/) and the pythonfmu modules the
    # FMI 2.0 glue imports
    check_licenses(models3_dir / f"{name}.fmu", ("pythonfmu3", "pythonfmu"), cppfmu=False)


def test_an_fmu_without_the_fmi2_glue_names_only_pythonfmu3(fmi3_dir):
    # EmptyController3 (auvcosim.fmi3.slave) bundles no pythonfmu module
    check_licenses(fmi3_dir / "EmptyController3.fmu", ("pythonfmu3",), cppfmu=False)
