"""The native models compiled once per test session into one shared library (loaded with ctypes)."""

import ctypes

import pytest


@pytest.fixture(scope="session")
def native_lib(tmp_path_factory):
    from auvcosim.native import NativeBuildError, compile_library, model_sources

    if not model_sources():
        pytest.skip("no native model sources")
    try:
        path = compile_library(tmp_path_factory.mktemp("native") / "libauvnative.so")
    except NativeBuildError as exc:
        pytest.skip(str(exc))
    return ctypes.CDLL(str(path))
