"""The C FMI layer's instance registry and unloading, from C hosts (tests/layer_host.c).

* Handles are registry tokens, never reused: a double fmi2FreeInstance, calls on a freed handle,
  a stale handle after its memory went back into the reuse pool, and made-up handles are refused
  (fmi2Error, or nothing done by fmi2FreeInstance) without reading freed memory, which valgrind's
  memcheck checks (it reports any read of a freed block, as jemalloc-style allocators would
  crash on it), and without touching the live instance that reuses the freed one's memory.
* Several instances driven from several threads at once, while another thread instantiates and
  frees: the results of each equal the single-threaded run, and helgrind (valgrind's race
  detector) finds no unsynchronized access. The layer alone runs at full speed behind its native
  backend (the same entry points, checks and registry as behind the Python one): the native
  AuvHeadingPlant built from the session's FMU.
* A host that dlcloses the FMU's library with an instance alive and dlopens it again (the Ecos
  engine does, between two instantiations of one FMU) calls the old instance through the new
  library's functions: the library is marked not unloadable (-z nodelete), so the reopened library
  is the same copy and both instances give the scenario's results; no pythonfmu library is ever
  loaded (the layer serves the Python slave itself).
"""

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from layer_cases import SCENARIOS, Raw, start, steps
from optional import ecos_cli
from test_c_host import libpython

from auvcosim.native.build import build_native_fmu

HERE = Path(__file__).resolve().parent
H = 1e-3
VALGRIND = shutil.which("valgrind")


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    exe = tmp_path_factory.mktemp("layerhost") / "layer_host"
    subprocess.run(
        ["gcc", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(HERE / "layer_host.c"), "-ldl", "-lm",
         "-lpthread"],
        check=True,
        capture_output=True,
    )  # fmt: skip
    return exe


@pytest.fixture(scope="module")
def standin(tmp_path_factory, fmu_dir):
    """The layer behind its native backend: AuvHeadingPlantNative, unzipped (no Python in it)."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    out = tmp_path_factory.mktemp("layer_native")
    path = build_native_fmu("AuvHeadingPlant", fmu_dir / "AuvHeadingPlant.fmu", out / "fmus", 2, platforms=("linux64",))
    return Path(extract(str(path), unzipdir=str(out / "unz")))


NATIVE = "AuvHeadingPlantNative.so"


def scenario_args(unzip, name, n, params=True):
    md = read_model_description(str(unzip))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    p, inp, outs = SCENARIOS[name]
    return [
        str(Path(unzip, "binaries", "linux64", f"{md.coSimulation.modelIdentifier}.so")),
        md.guid,
        Path(unzip, "resources").as_uri(),
        str(n),
        repr(H),
        str(vr[inp]),
        ",".join(str(vr[o]) for o in outs),
        ",".join(f"{vr[k]}={v!r}" for k, v in p.items()) if params and p else "-",
    ]


def python_env():
    lib = libpython()
    if lib is None:
        pytest.skip("this interpreter has no shared libpython (built without --enable-shared): nothing to LD_PRELOAD")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["LD_PRELOAD"] = str(lib)
    return env


def reference(unzip, n):
    """The scenario's rows from this process (raw ctypes): what every instance must give."""
    raw = Raw(str(unzip))
    c = raw.instantiate(b"reference")
    start(raw, c)
    rows = steps(raw, c, n=n)
    raw.lib.fmi2FreeInstance(c)
    return rows


def run(cmd, env=None, timeout=300):
    proc = subprocess.run([str(x) for x in cmd], capture_output=True, text=True, env=env, timeout=timeout)
    return proc


def rows_of(lines):
    return [[float(x) for x in line.split()] for line in lines]


def valgrind_problems(stderr, library):
    """memcheck/helgrind reports that are the layer's: any invalid access or race, or an error with the
    layer's library in its stack (CPython's own "uninitialised value" reports under valgrind are not)."""
    blocks, current = [], []
    for line in stderr.splitlines():
        if not line.startswith("=="):
            continue
        body = line.split("== ", 1)[1] if "== " in line else ""
        if body == "" or body.startswith("---"):
            if current:
                blocks.append(current)
            current = []
        else:
            current.append(body)
    if current:
        blocks.append(current)
    bad = ("Invalid read", "Invalid write", "Invalid free", "Mismatched free", "Possible data race", "lock order")
    return [b for b in blocks if b and (b[0].startswith(bad) or any(f"{library})" in x for x in b))]


# ------------------------------------------------------------------ freed handles


def check_freed_output(out):
    results = {}
    lines = out.splitlines()
    for line in lines:
        key, _, value = line.partition(" ")
        if key.isidentifier():
            results[key] = value
    assert results["step_after_free"] == results["setup_after_free"] == results["get_after_free"] == "3"
    assert results["handles_differ"] == "1"  # the reused instance has a new handle
    assert results["stale_step"] == "3" and results["made_up_refused"] == "1"
    assert results["step_after_second_free"] == "3"
    return rows_of([ln for ln in lines if not ln.split()[0].isidentifier()])


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_freed_and_made_up_handles_touch_no_freed_memory_under_valgrind(host, standin):
    proc = run([VALGRIND, "-q", host, "freed", *scenario_args(standin, "AuvHeadingPlant", 5, params=False)])
    assert proc.returncode == 0, proc.stderr[-3000:]
    check_freed_output(proc.stdout)
    assert valgrind_problems(proc.stderr, NATIVE) == []
    assert "not a live instance (freed twice?)" in proc.stderr


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_a_stale_handle_cannot_free_or_reach_the_instance_that_reuses_its_memory(host, unzipped):
    """The real FMU (the python backend, CPython) under memcheck: the instance made after the freed one
    may take its memory; freeing and calling the stale handle leaves it running correctly."""
    unzip = unzipped["AuvHeadingPlant"]
    env = {**python_env(), "PYTHONMALLOC": "malloc"}
    proc = run([VALGRIND, "-q", host, "freed", *scenario_args(unzip, "AuvHeadingPlant", 20)], env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert check_freed_output(proc.stdout) == reference(unzip, 20)
    assert valgrind_problems(proc.stderr, "AuvHeadingPlant.so") == []


# ------------------------------------------------------------------ threads


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_instances_on_several_threads_race_on_nothing_in_the_layer(host, standin):
    args = scenario_args(standin, "AuvHeadingPlant", 50, params=False)
    proc = run([VALGRIND, "--tool=helgrind", "-q", host, "threads", *args, "4"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("thread ") == 4
    assert valgrind_problems(proc.stderr, NATIVE) == [], proc.stderr[-3000:]


@pytest.mark.parametrize("fmu", ["AuvHeadingPlant", "AttitudeController"])
def test_instances_stepped_by_several_threads_at_once_give_the_single_thread_results(host, unzipped, fmu):
    unzip = unzipped[fmu]
    n = 200
    proc = run([host, "threads", *scenario_args(unzip, fmu, n), "3"], env=python_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Fatal" not in proc.stderr and "corrupted" not in proc.stderr
    ref = reference(unzip, n)
    chunks = proc.stdout.split("thread ")[1:]
    assert len(chunks) == 3
    for chunk in chunks:
        assert rows_of(chunk.splitlines()[1:]) == ref


# ------------------------------------------------------------------ unloading


def test_an_instance_made_before_the_host_reloads_the_library_runs_through_the_new_copy(host, unzipped):
    for fmu in ("AttitudeController", "AuvHeadingPlant"):
        unzip = unzipped[fmu]
        proc = run([host, "reload", *scenario_args(unzip, fmu, 30)], env=python_env())
        assert proc.returncode == 0, f"{fmu}: exit {proc.returncode}: {proc.stderr[-3000:]}"
        b, _, a = proc.stdout.partition("a\n")
        ref = reference(unzip, 30)
        assert rows_of(a.splitlines()) == ref and rows_of(b.splitlines()) == ref, fmu


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_the_reload_reads_no_freed_or_unmapped_memory_under_valgrind(host, unzipped):
    unzip = unzipped["AttitudeController"]
    env = {**python_env(), "PYTHONMALLOC": "malloc"}
    proc = run([VALGRIND, "-q", host, "reload", *scenario_args(unzip, "AttitudeController", 10)], env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    b, _, a = proc.stdout.partition("a\n")
    ref = reference(unzip, 10)
    assert rows_of(a.splitlines()) == ref and rows_of(b.splitlines()) == ref
    assert valgrind_problems(proc.stderr, "AttitudeController.so") == []


@pytest.mark.parametrize("python", [True, False])
def test_the_library_stays_loaded_and_no_pythonfmu_library_is_loaded(host, unzipped, standin, python):
    unzip, env = (unzipped["AuvHeadingPlant"], python_env()) if python else (standin, None)
    proc = run([host, "unload", *scenario_args(unzip, "AuvHeadingPlant", 1, params=python)], env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    seen = dict(line.split() for line in proc.stdout.splitlines())
    # -z nodelete: the one copy stays loaded, with an instance alive and after (the process's end unloads it)
    assert seen["loaded_with_instance"] == seen["loaded_after_free"] == "1"
    # no <id>_pythonfmu.so beside it, loaded or not: the layer serves the Python slave itself
    assert seen["inner_loaded_with_instance"] == seen["inner_loaded_after_free"] == "0"


def no_python_env():
    """A host without Python of its own and no preloaded library: the layer loads the running
    interpreter's libpython itself (AUVCOSIM_LIBPYTHON)."""
    lib = libpython()
    if lib is None:
        pytest.skip("this interpreter has no shared libpython (built without --enable-shared)")
    drop = ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")
    return {**{k: v for k, v in os.environ.items() if k not in drop}, "AUVCOSIM_LIBPYTHON": str(lib)}


@pytest.mark.parametrize("system", ["climb", "heading"])
def test_the_ecos_cli_runs_the_systems_without_preloading_python(ssp_dir, tmp_path, system):
    """The Ecos command-line engine (not a Python host) runs the pythonfmu systems with no LD_PRELOAD; for
    climb.ssp it reloads AttitudeController's library between its two instances."""
    exe = ecos_cli(tmp_path)
    proc = run(
        [exe, "simulate", "--path", ssp_dir / f"{system}.ssp", "--stopTime", "1", "--stepSize", "0.001",
         "--noParallel", "--noCsv"],
        env=no_python_env(),
        timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    text = proc.stdout + proc.stderr
    assert "fmi2Instantiate failed" not in text and "Segmentation" not in text, text[-3000:]
    assert "90% complete" in text, text[-3000:]
