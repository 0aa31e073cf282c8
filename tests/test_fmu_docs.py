"""documentation/index.html (real HTML: variables table from the model description, equations by
number, units, no repository paths) and documentation/licenses/ of the five FMI 2.0 FMUs."""

import pytest
from fmu_docs import check_documentation, check_licenses

NAMES = ("AuvHeadingPlant", "RudderActuator", "AttitudeController", "Auv6DofPlant", "ClimbGuidance")


@pytest.mark.parametrize("name", NAMES)
def test_documentation_is_html_with_the_model_descriptions_variables(fmu_dir, name):
    check_documentation(fmu_dir / f"{name}.fmu", name)


@pytest.mark.parametrize("name", NAMES)
def test_licence_texts_of_everything_bundled(fmu_dir, name):
    # pythonfmu's Python package is in every FMU; its C++ library (which contains cppfmu) is not: the
    # C FMI layer serves the Python slave itself
    check_licenses(fmu_dir / f"{name}.fmu", ("pythonfmu",), cppfmu=False)
