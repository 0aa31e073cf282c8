"""Every malformed input of ``malformed.py`` is refused by ``auvcosim run`` before any FMU runs.

For each case, ``auvcosim run INPUT --output out/result.csv [ARGS]`` is typed in a folder of
its own, with ``TMPDIR`` pointed at an empty folder and ``MFX_SENTINEL_DIR`` at another (the
fixture FMU leaves a file there when it is instantiated). Asserted for each: exit status 2,
exactly one line on stderr, ``auvcosim: error: `` and a message containing the case's
fragment (naming the element), no traceback, nothing instantiated, nothing left in TMPDIR,
nothing written anywhere (the output folder stays empty, every other file unchanged, no
zip-slip entry outside). ``auvcosim validate`` with the same options and limits reports the
same problem.

All command lines are typed through ``auvcosim.cli.main`` by one driver process
(``malformed.py`` as a script; a crash fails the test instead of the session), and the first
case of each category also as a separate ``python -m auvcosim.cli`` process, which must give
the same exit status and stderr.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import malformed as M
import pytest

from auvcosim.build import ROOT

HERE = Path(__file__).resolve().parent
LIMIT_VARIABLES = (
    "AUVCOSIM_MAX_EXTRACT_BYTES",
    "AUVCOSIM_MAX_COMPRESSION_RATIO",
    "AUVCOSIM_MAX_ARCHIVE_ENTRIES",
    "AUVCOSIM_MAX_STEPS",
)


def _env(extra=None, tmp=None):
    env = {k: v for k, v in os.environ.items() if k not in LIMIT_VARIABLES}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(HERE), os.environ.get("PYTHONPATH", "")])
    if tmp is not None:
        env["TMPDIR"] = str(tmp)
    env.update(extra or {})
    return env


def cli(args, cwd, extra):
    """``auvcosim ARGS`` typed in a process of its own."""
    return subprocess.run(
        [sys.executable, "-m", "auvcosim.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=_env(extra),
        timeout=300,
    )


def drive(jobs, tmp):
    """Many ``auvcosim`` command lines typed by one driver process (``malformed.py``)."""
    out = subprocess.run(
        [sys.executable, str(HERE / "malformed.py")],
        input=json.dumps(jobs),
        capture_output=True,
        text=True,
        env=_env(tmp=tmp),
        timeout=600,
    )
    assert out.returncode == 0, f"the driver process failed ({out.returncode}): {out.stderr[-3000:]}"
    return json.loads(out.stdout)


def snapshot(folder: Path) -> dict[str, tuple[bool, int]]:
    return {p.relative_to(folder).as_posix(): (p.is_dir(), p.stat().st_size) for p in sorted(folder.rglob("*"))}


@pytest.fixture(scope="session")
def base(tmp_path_factory):
    return M.build_base(tmp_path_factory.mktemp("malformed-base"))


def _fresh(folder: Path) -> dict[str, Path]:
    dirs = {k: folder / k for k in ("input", "out", "tmp", "sentinel")}
    for d in dirs.values():
        d.mkdir(parents=True)
    return dirs


def _parse_validate(stdout: str) -> dict[str, dict[str, list[str]]]:
    """``path -> {"problems": [...], "warnings": [...]}`` from ``auvcosim validate`` output."""
    found: dict[str, dict[str, list[str]]] = {}
    current = None
    for line in stdout.splitlines():
        m = re.match(r"^(?P<path>\S.*?): (no problems|\d+ problems?)(; \d+ warnings?)?$", line)
        if m:
            current = found.setdefault(m.group("path"), {"problems": [], "warnings": []})
        elif current is not None and line.startswith("  warning: "):
            current["warnings"].append(line[len("  warning: ") :])
        elif current is not None and line.startswith("  "):
            current["problems"].append(line[2:])
    return found


def _refusal_problems(case, result, dirs) -> list[str]:
    """What is wrong with how ``auvcosim run`` refused ``case`` (empty if all is well)."""
    lines = [line for line in result["stderr"].splitlines() if line.strip()]
    why = []
    if result["status"] != 2:  # refused before anything runs
        why.append(f"exit status {result['status']}")
    if result.get("traceback") or "Traceback" in result["stderr"] + result["stdout"]:
        why.append(f"traceback: {(result.get('traceback') or '')[-800:]}")
    if len(lines) != 1 or not lines[0].startswith("auvcosim: error: "):
        why.append(f"{len(lines)} lines on stderr")
    elif case.expect not in lines[0]:
        why.append("the message does not contain the expected fragment")
    for name in ("sentinel", "tmp", "out"):
        if os.listdir(dirs[name]):
            why.append(f"{name} not empty: {os.listdir(dirs[name])}")
    return why


def test_the_base_system_validates_with_no_problem_and_runs(base, tmp_path):
    dirs = _fresh(tmp_path)
    env = {"TMPDIR": str(dirs["tmp"]), "MFX_SENTINEL_DIR": str(dirs["sentinel"])}
    for system in (base.ssp, base.folder, base.folder / M.SSD_NAME):
        out = cli(["validate", system], tmp_path, env)
        assert out.returncode == 0 and out.stdout.strip() == f"{system}: no problems", out.stdout + out.stderr
        assert os.listdir(dirs["sentinel"]) == [] and os.listdir(dirs["tmp"]) == []
    out = cli(["run", base.ssp, "--output", dirs["out"] / "result.csv"], tmp_path, env)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""  # no warning either
    # the positive control of the sentinel: a run instantiates all three components
    assert sorted(os.listdir(dirs["sentinel"])) == ["instantiated-a", "instantiated-b", "instantiated-c"]
    assert os.listdir(dirs["tmp"]) == [] and sorted(os.listdir(dirs["out"])) == ["result.csv", "result.json"]
    rows = (dirs["out"] / "result.csv").read_text().splitlines()
    last = dict(zip(rows[0].split(","), rows[-1].split(",")))
    # a.y = bias = 1; b.y = gain * a.y = 2; c.u = b.y converted from m to km
    assert float(last["time"]) == 1.0 and float(last["b.y"]) == 2.0 and float(last["c.u"]) == pytest.approx(2e-3)


def test_every_malformed_input_is_refused_before_any_fmu_runs(base, tmp_path_factory):
    root = tmp_path_factory.mktemp("malformed")
    runs = []
    for case in M.CASES:
        dirs = _fresh(root / case.name)
        path = case.make(base, dirs["input"])
        env = {k: None for k in LIMIT_VARIABLES}
        env.update({"TMPDIR": str(dirs["tmp"]), "MFX_SENTINEL_DIR": str(dirs["sentinel"])})
        env.update(case.environment(base, path))
        argv = ["run", str(path), "--output", str(dirs["out"] / "result.csv"), *case.args]
        runs.append((case, path, dirs, {"argv": argv, "cwd": str(root / case.name), "env": env}))
    before = snapshot(root)
    driver_tmp = root.parent / f"{root.name}-driver-tmp"
    driver_tmp.mkdir()

    results = drive([job for *_, job in runs], driver_tmp)

    failures, messages = [], {}
    for (case, _path, dirs, _job), result in zip(runs, results):
        why = _refusal_problems(case, result, dirs)
        if why:
            failures.append(
                f"{case.name}: {'; '.join(why)}\n    expected: {case.expect}\n    stderr: {result['stderr']!r}"
            )
        else:
            messages[case.name] = result["stderr"].strip()[len("auvcosim: error: ") :]

    # the first case of each category, typed as a process of its own, gives the same
    firsts = {}
    for item in runs:
        firsts.setdefault(item[0].category, item)

    def typed(item):
        case, _path, dirs, job = item
        env = {k: v for k, v in job["env"].items() if v is not None}
        return cli(job["argv"], job["cwd"], env)

    with ThreadPoolExecutor(2) as pool:
        processes = list(pool.map(typed, firsts.values()))
    for (case, _path, dirs, _job), out in zip(firsts.values(), processes):
        result = {"status": out.returncode, "stdout": out.stdout, "stderr": out.stderr, "traceback": None}
        why = _refusal_problems(case, result, dirs)
        if why or out.stderr.strip() != f"auvcosim: error: {messages.get(case.name)}":
            failures.append(f"{case.name} as a process: {'; '.join(why)} stderr {out.stderr!r}")

    after = snapshot(root)
    changed = sorted(set(before.items()) ^ set(after.items()))
    if changed:
        failures.append(f"files written or changed outside the (empty) output folders: {changed[:20]}")
    if (root.parent / "escaped.txt").exists() or os.listdir(driver_tmp):
        failures.append("a file escaped to the parent folder or the driver's TMPDIR")

    # validate, with the same options and limits, reports the same problem (one command per set of options)
    groups: dict[tuple, list] = {}
    for case, path, _dirs, _job in runs:
        key = (case.args, tuple(sorted(case.environment(base, path).items())))
        groups.setdefault(key, []).append((case, path))
    vdirs = _fresh(root.parent / f"{root.name}-validate")
    jobs = []
    for (args, extra), members in groups.items():
        env = {k: None for k in LIMIT_VARIABLES}
        env.update({"TMPDIR": str(vdirs["tmp"]), "MFX_SENTINEL_DIR": str(vdirs["sentinel"]), **dict(extra)})
        jobs.append({"argv": ["validate", *[str(p) for _, p in members], *args], "cwd": str(root), "env": env})
    for ((_args, _extra), members), result in zip(groups.items(), drive(jobs, driver_tmp)):
        reports = _parse_validate(result["stdout"])
        if result["status"] != 1 or result["traceback"] or "Traceback" in result["stdout"] + result["stderr"]:
            failures.append(f"validate {[c.name for c, _ in members]}: exit {result['status']} {result['traceback']}")
        for case, path in members:
            report = reports.get(str(path))
            if report is None or (case.name in messages and messages[case.name] not in report["problems"]):
                failures.append(f"{case.name}: validate did not report {messages.get(case.name)!r}: {report}")
    if os.listdir(vdirs["tmp"]) or os.listdir(vdirs["sentinel"]):
        failures.append("validate left files in TMPDIR or instantiated an FMU")

    counts = Counter(case.category for case in M.CASES)
    summary = (
        f"{len(M.CASES)} malformed inputs ({', '.join(f'{k} {v}' for k, v in counts.items())}): "
        f"{len(messages)} refused by 'auvcosim run' with exit status 2 and one message naming the element, "
        f"before any FMU was instantiated, nothing left in TMPDIR or written; {len(failures)} failures"
    )
    print(summary)
    assert not failures, summary + "\n" + "\n".join(failures)
    assert len(M.CASES) >= 60 and set(counts) == set(M.CATEGORIES)
