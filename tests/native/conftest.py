"""The native models compiled once per test session into one shared library (loaded with ctypes)."""

import ctypes

import pytest


@pytest.fixture(scope="session")
def native_lib(tmp_path_factory):
    from auvcosim.native import NativeBuildError, compile_library, compiler

    try:
        compiler()
    except NativeBuildError as exc:  # no compiler: nothing to test; a compile error must fail, not skip
        pytest.skip(str(exc))
    path = compile_library(tmp_path_factory.mktemp("native") / "libauvnative.so")
    return ctypes.CDLL(str(path))


@pytest.fixture(scope="session")
def lib(native_lib):
    """The native models' library with every function's signature declared (native_ctypes.py)."""
    from native_ctypes import bind

    return bind(native_lib)
