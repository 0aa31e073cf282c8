"""The native FMUs' win64 DLLs in a Windows C host under Wine, against the linux64 libraries on Linux.

The C host (c_host_native.c) is compiled twice, with gcc and with MinGW-w64, and runs the same plans
(host_plan.py): the heading system (the FMUs' start values, the parameter set of the Linux C-host test)
over its whole 200 s horizon and the climb system (its canonical parameter set) over its 15 s, FMI 2.0
and FMI 3.0, every output of every FMU recorded at every step. The Windows runs are made twice: with the
x87 precision control the Windows x64 calling convention prescribes at program start (53 bits: what a
host built with MSVC gives the FMUs) and with the 64 bits a MinGW-w64 program's start-up code sets.

What is true, and asserted: the DLLs import only KERNEL32 and the C runtime, and no maths function from
it (MinGW-w64's libm is linked into each DLL, so Wine computes what Windows computes); FMI 2.0 and
FMI 3.0 give bit-identical results on each platform; Windows differs from Linux, because MinGW-w64's
sin, cos, exp, log, pow, atan2 and sqrt (x87, in long double) differ from glibc's in the last bits
(libm_probe.c measures each), by at most 1e-12 of each variable's largest magnitude over the run
(measured: a few 1e-15). ``pytest -s`` prints the figures. Skipped where MinGW-w64 or Wine is missing.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from host_plan import system_plan
from native_fmu_util import NATIVE
from optional import wine

from auvcosim.native.build import native_id

HERE = Path(__file__).resolve().parent
#: the layer's fpu.h (the x87 guard of the win64 DLLs), which libm_probe.c's guarded mode uses
LAYER = HERE.parents[1] / "src" / "auvcosim" / "native" / "fmi"
MINGW = "x86_64-w64-mingw32-gcc"
OBJDUMP = "x86_64-w64-mingw32-objdump"
FLAGS = ["-std=c99", "-O2", "-fno-fast-math", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror"]
CASES = [(system, fmi) for system in ("heading", "climb") for fmi in (2, 3)]
TOLERANCE = 1e-12  # of each variable's largest magnitude over the run; measured: below 4e-15
PROBE_N = 100_000
#: the C runtime's DLLs a MinGW-w64 build may import (msvcrt, or the UCRT through its API sets)
CRT = re.compile(r"^(msvcrt|ucrtbase|api-ms-win-crt-[a-z0-9-]+)\.dll$", re.I)
MATHS = {"sin", "cos", "tan", "exp", "log", "pow", "atan2", "sqrt", "fmod", "floor", "round", "atan", "tanh"}
#: the functions of libm_probe.c, in its order
PROBED = ("sin", "cos", "exp", "log", "pow", "pow(x, 2)", "atan2", "sqrt", "fmod", "floor", "round")


def _require(*tools):
    for tool in tools:
        if tool == "wine" and wine() is None:
            pytest.skip("Wine is not installed (wine64, wine or /usr/lib/wine/wine64)")
        if tool != "wine" and shutil.which(tool) is None:
            pytest.skip(f"{tool} (MinGW-w64) is not installed")


def _wine_env(prefix: Path) -> dict:
    return {**os.environ, "WINEDEBUG": "-all", "WINEPREFIX": str(prefix), "WINEDLLOVERRIDES": "mscoree,mshtml="}


def _compile(cc: str, source: str, out: Path, *libs: str) -> Path:
    subprocess.run([cc, *FLAGS, "-o", str(out), str(HERE / source), *libs], check=True, capture_output=True)
    return out


def _dlls(native_dir: Path):
    for sub, plat in (("fmus", "win64"), ("fmus3", "x86_64-windows")):
        for name in NATIVE:
            nid = native_id(name)
            yield f"{sub}/{nid}", f"binaries/{plat}/{nid}.dll", Path(native_dir) / "native" / sub / f"{nid}.fmu"


def test_win64_dlls_import_only_kernel32_and_the_c_runtime(native_dir, tmp_path):
    _require(OBJDUMP)
    import zipfile

    for label, member, fmu in _dlls(native_dir):
        with zipfile.ZipFile(fmu) as z:
            assert member in z.namelist(), f"{label}: no {member} (the build adds it when MinGW-w64 is installed)"
            dll = tmp_path / Path(member).name
            dll.write_bytes(z.read(member))
        text = subprocess.run([OBJDUMP, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
        imports, current = {}, None
        for line in text.splitlines():
            m = re.match(r"\s*DLL Name:\s*(\S+)", line)
            if m:
                current = m.group(1)
                imports[current] = set()
            elif current and (m := re.match(r"\s*[0-9a-f]+\s+\d+\s+(\w+)\s*$", line)):
                imports[current].add(m.group(1))
        names = set(imports)
        assert "KERNEL32.dll" in names, f"{label}: imports {sorted(names)}"
        others = {n for n in names if n != "KERNEL32.dll" and not CRT.match(n)}
        assert not others, f"{label}: imports {sorted(others)} beyond KERNEL32 and the C runtime"
        crt = {n for n in names if CRT.match(n)}
        assert len(crt) >= 1, f"{label}: no C runtime among {sorted(names)}"
        maths = set().union(*(imports[n] for n in crt)) & MATHS
        assert not maths, f"{label}: maths from the host's C runtime ({sorted(maths)}), not as Windows computes them"


@pytest.fixture(scope="module")
def hosts(tmp_path_factory, wine_prefix):
    _require(MINGW, "wine")
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler for Linux")
    tmp = tmp_path_factory.mktemp("win64_hosts")
    return {
        "linux": _compile(cc, "c_host_native.c", tmp / "c_host_native", "-ldl"),
        "win": _compile(MINGW, "c_host_native.c", tmp / "c_host_native.exe"),
        "probe-linux": _compile(cc, "libm_probe.c", tmp / "libm_probe", "-I", str(LAYER), "-lm"),
        "probe-win": _compile(MINGW, "libm_probe.c", tmp / "libm_probe.exe", "-I", str(LAYER)),
        "prefix": wine_prefix,
        "tmp": tmp,
    }


@pytest.fixture(scope="module")
def runs(native_dir, hosts, tmp_path_factory):
    """{(system, fmi): (plan, {"linux": rows, "win53": rows, "win64": rows})}: one host process per platform
    and x87 setting for all four plans."""
    tmp = tmp_path_factory.mktemp("win64_runs")
    plans, args = {}, {"linux": [], "win53": [], "win64": []}
    for system, fmi in CASES:
        for platform, keys in (("linux64", ("linux",)), ("win64", ("win53", "win64"))):
            plan = system_plan(native_dir, system, fmi, platform, tmp / "unz")
            path = tmp / f"{system}{fmi}-{platform}.plan"
            path.write_text(plan.text)
            for key in keys:
                args[key] += [str(path), str(tmp / f"{system}{fmi}-{key}.bin")]
            plans[system, fmi] = plan  # the columns are the platform's: the same on both
    commands = {
        "linux": [str(hosts["linux"]), *args["linux"]],
        "win53": [wine(), str(hosts["win"]), "--x87", "53", *args["win53"]],
        "win64": [wine(), str(hosts["win"]), "--x87", "64", *args["win64"]],
    }
    env = _wine_env(hosts["prefix"])
    for key, cmd in commands.items():
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
        assert proc.returncode == 0, f"{key}: exit {proc.returncode}: {proc.stderr[-3000:]}"
    return {
        case: (plan, {key: plan.read(tmp / f"{case[0]}{case[1]}-{key}.bin") for key in commands})
        for case, plan in plans.items()
    }


def compare(columns, a, b):
    """(first difference or None, max relative difference, max difference scaled by each column's largest
    magnitude, that column) of two runs: the first is (step, variable, value a, value b)."""
    same = (a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))
    if same.all():
        return None, 0.0, 0.0, None
    k = int(np.argmax(~same.all(axis=1)))
    j = int(np.argmax(~same[k]))
    diff = np.where(same, 0.0, np.abs(a - b))
    den = np.maximum(np.abs(a), np.abs(b))
    rel = np.where(den > 0, diff / np.where(den > 0, den, 1.0), 0.0)
    scale = np.max(np.abs(a), axis=0)
    worst = diff.max(axis=0)
    scaled = np.where(scale > 0, worst / np.where(scale > 0, scale, 1.0), np.where(worst > 0, np.inf, 0.0))
    c = int(np.argmax(scaled))
    return (k, columns[j], float(a[k, j]), float(b[k, j])), float(rel.max()), float(scaled[c]), columns[c]


@pytest.mark.parametrize("system,fmi", CASES)
def test_win64_dlls_under_wine_match_the_linux64_libraries(runs, system, fmi):
    plan, rows = runs[system, fmi]
    psi = plan.columns.index("plant.psi")
    assert np.isfinite(rows["linux"]).all() and abs(rows["linux"][-1, psi]) > 1e-3, "the run does nothing"
    other = 3 if fmi == 2 else 2
    for key in rows:  # FMI 2.0 and 3.0: the same code, the same bits on each platform
        a, b = rows[key], runs[system, other][1][key]
        assert compare(plan.columns, a, b)[0] is None, f"{key}: FMI {fmi} and FMI {other} differ"
    for key in ("win53", "win64"):
        first, rel, scaled, column = compare(plan.columns, rows["linux"], rows[key])
        if first is None:
            print(f"\n{system} FMI {fmi}, {key} against linux64: bit-identical over {plan.steps} steps")
            continue
        k, name, x, y = first
        print(
            f"\n{system} FMI {fmi}, {key} against linux64 ({plan.steps} steps, {len(plan.columns)} variables): first "
            f"difference {name} at step {k} (t = {k * plan.h:g} s): {x!r} / {y!r}; max relative difference "
            f"{rel:.3g}; max difference / the variable's largest magnitude {scaled:.3g} ({column}); final psi "
            f"{float(rows['linux'][-1, psi])!r} / {float(rows[key][-1, psi])!r}"
        )
        assert scaled <= TOLERANCE, f"{system} FMI {fmi} {key}: {column} differs by {scaled:.3g} of its range"
    # the DLLs set their own x87 precision (fpu.h): the host's does not matter, and the host's control
    # word is the same after every call (c_host_native.c fails the plan otherwise)
    first, *_ = compare(plan.columns, rows["win53"], rows["win64"])
    print(f"{system} FMI {fmi}: x87 53 against 64 bits: {'bit-identical' if first is None else first}")
    assert first is None, f"{system} FMI {fmi}: the host's x87 precision changes the results: {first}"


def test_mingw_libm_against_glibc_function_by_function(hosts):
    """Which libm functions differ: each of libm_probe.c's functions on 100 000 arguments of its range,
    MinGW-w64's (under Wine, x87 at 53 and at 64 bits) against glibc's, which CPython's math calls."""
    import math

    env = _wine_env(hosts["prefix"])
    out = {}
    tmp = hosts["tmp"]
    for key, cmd in (
        ("linux", [str(hosts["probe-linux"])]),
        ("win53", [wine(), str(hosts["probe-win"])]),
        ("win64", [wine(), str(hosts["probe-win"])]),
    ):
        path = tmp / f"probe-{key}.bin"
        extra = [] if key == "linux" else [key[3:]]
        subprocess.run([*cmd, str(PROBE_N), str(path), *extra], check=True, env=env, timeout=300, capture_output=True)
        out[key] = np.fromfile(path, dtype="<f8").reshape(len(PROBED), PROBE_N, 3)
    linux = out["linux"]
    power = lambda x, y: x**y  # noqa: E731 - CPython's float ** calls libm's pow
    py = {"sin": math.sin, "cos": math.cos, "exp": math.exp, "log": math.log, "pow": power, "pow(x, 2)": power,
          "atan2": math.atan2, "sqrt": math.sqrt, "fmod": math.fmod, "floor": math.floor, "round": round}  # fmt: skip
    for i, name in enumerate(PROBED):  # the Linux side is what the Python models compute
        fn, two = py[name], name in ("atan2", "fmod", "pow", "pow(x, 2)")
        xs, ys, rs = linux[i, :2000].T
        got = [float(fn(x, y) if two else fn(x)) for x, y in zip(xs, ys)]
        if name == "round":  # C's round: half away from zero; Python's: half to even (no .5 in the sample)
            assert not np.any(np.abs(xs - np.trunc(xs)) == 0.5)
        assert np.array_equal(np.array(got).view(np.uint64), rs.view(np.uint64)), f"glibc {name} is not CPython's"
    # explicit bounds, in ulp of the result, and for sin and cos (whose x87 argument reduction loses
    # digits near multiples of pi/2, where the result is tiny) also in absolute terms
    ulp_limit = {"exp": 1, "log": 1, "pow": 16, "atan2": 1, "sqrt": 1, "pow(x, 2)": 1, "fmod": 0, "floor": 0,
                 "round": 0}  # fmt: skip
    print()
    failures = []
    for i, name in enumerate(PROBED):
        line = []
        for key in ("win53", "win64"):
            w = out[key][i]
            assert np.array_equal(w[:, :2].view(np.uint64), linux[i, :, :2].view(np.uint64)), "arguments differ"
            ulps = np.abs(linux[i, :, 2].view(np.int64) - w[:, 2].view(np.int64))
            absolute = float(np.max(np.abs(linux[i, :, 2] - w[:, 2])))
            line.append(f"{key}: {np.count_nonzero(ulps):6d} differ, max {int(ulps.max())} ulp, |diff| {absolute:.2g}")
            if name in ("sin", "cos") and absolute > 1e-15 or name in ulp_limit and ulps.max() > ulp_limit[name]:
                failures.append(f"{name} ({key}): {int(ulps.max())} ulp, {absolute:.3g} from glibc")
        print(f"   {name:10s} of {PROBE_N}: " + "; ".join(line))
    assert not failures, failures
    for name in ("fmod", "floor", "round"):  # exact on both
        i = PROBED.index(name)
        assert np.array_equal(out["win53"][i].view(np.uint64), linux[i].view(np.uint64)), name


def test_the_layers_x87_guard_makes_libm_independent_of_the_hosts_precision(hosts):
    """Every function of libm_probe.c evaluated as the win64 DLLs evaluate it (between fpu.h's
    nb_fpu_enter and nb_fpu_leave), in a host at 53 and at 64 bits: the same bytes, those of 64 bits
    (the precision the DLLs are validated with), and the host's control word unchanged after every
    call (the probe exits 3 otherwise). Unguarded, 53 bits differs (exp, pow: the test above)."""
    env = _wine_env(hosts["prefix"])
    tmp = hosts["tmp"]
    out = {}
    for key, extra in (("53", ["53", "guarded"]), ("64", ["64", "guarded"]), ("bare53", ["53"]), ("bare64", ["64"])):
        path = tmp / f"probe-guard-{key}.bin"
        cmd = [wine(), str(hosts["probe-win"]), str(PROBE_N), str(path), *extra]
        proc = subprocess.run(cmd, env=env, timeout=300, capture_output=True)
        assert proc.returncode == 0, f"{key}: exit {proc.returncode} (3: the host's x87 control word changed)"
        out[key] = path.read_bytes()
    assert len(out["53"]) == len(PROBED) * PROBE_N * 3 * 8
    assert out["bare53"] != out["bare64"], "the host's precision changes nothing: the probe measures nothing"
    assert out["53"] == out["64"] == out["bare64"]


def test_win64_instance_survives_the_host_unloading_and_reloading_the_dll(native_dir, hosts, tmp_path):
    """As the Ecos command line does on Linux between two instances of one FMU: unload the plant's DLL
    while its instance exists, load it again, and keep using the instance (c_host_native.c's reload)."""
    rows = {}
    for reload in ((), ("plant",)):
        plan = system_plan(native_dir, "heading", 2, "win64", tmp_path / "unz", steps=100, reload=reload)
        path = tmp_path / f"reload{len(reload)}.plan"
        path.write_text(plan.text)
        out = tmp_path / f"reload{len(reload)}.bin"
        cmd = [wine(), str(hosts["win"]), "--x87", "53", str(path), str(out)]
        proc = subprocess.run(cmd, capture_output=True, text=True, env=_wine_env(hosts["prefix"]), timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        rows[reload] = plan.read(out)
    assert compare(plan.columns, rows[()], rows[("plant",)])[0] is None


REFUSALS = [  # (system, component, parameter, a value whose shortest repr is long or extreme)
    ("heading", "plant", "c3", -0.30000000000000004),
    ("heading", "controller", "tau", -5e-324),
    ("heading", "actuator", "delta_max", 1.5707963267948968),
    ("climb", "plant", "D", -123456789012345.6),
    ("climb", "guidance", "sample_period", -1.7976931348623157e308),
]


def test_win64_parameter_refusals_say_the_same_as_linux64(native_dir, hosts, tmp_path):
    """A refused parameter: the same status and the same message, number for number (the messages
    write a number as Python's repr), on Windows as on Linux, FMI 2.0 and 3.0."""
    from auvcosim.build import systems

    args = {"linux": [], "win": []}
    for i, (system, comp, name, value) in enumerate(REFUSALS):
        spec = systems()[system]
        canonical = spec.parameter_sets[spec.default_variant]
        values = {} if system == "heading" else {c: dict(v) for c, v in canonical.items()}
        values.setdefault(comp, {})[name] = value
        for fmi in (2, 3):
            for platform, key in (("linux64", "linux"), ("win64", "win")):
                plan = system_plan(native_dir, system, fmi, platform, tmp_path / "unz", steps=2, parameters=values)
                path = tmp_path / f"{i}-{fmi}-{key}.plan"
                path.write_text(plan.text)
                args[key] += [str(path), str(tmp_path / f"{i}-{fmi}-{key}.bin")]
    linux = subprocess.run([str(hosts["linux"]), *args["linux"]], capture_output=True, text=True, timeout=300)
    # at 53 bits: the refusals are logged from inside the DLLs' hooks, under their own precision, and
    # the host's logger must still run under the host's (c_host_native.c fails the plan otherwise)
    win = subprocess.run([wine(), str(hosts["win"]), "--x87", "53", *args["win"]], capture_output=True, text=True,
                         env=_wine_env(hosts["prefix"]), timeout=300)  # fmt: skip
    assert linux.returncode == win.returncode == 1
    said = {k: p.stderr.replace("\r", "").splitlines() for k, p in (("linux", linux), ("win", win))}
    assert said["win"] == said["linux"]
    refusals = [line for line in said["linux"] if "parameter error" in line]
    assert len(refusals) == 2 * len(REFUSALS), said["linux"]
    for (_, comp, name, value), line in zip([r for r in REFUSALS for _ in (2, 3)], refusals):
        assert f"{comp}: parameter error: " in line and f" {name} = {value!r} " in line, line
