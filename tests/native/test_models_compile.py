"""Each native model compiles on its own, warning-free, and keeps no state in globals (reentrant)."""

import pytest


@pytest.mark.parametrize("model", ["heading", "actuator", "controller"])
def test_model_c_compiles_alone_without_warnings_and_keeps_no_state_in_globals(tmp_path, model):
    """<model>.c alone, C99, -Wall -Wextra -pedantic -Werror; no object in a writable section (.data,
    .bss: the model is reentrant, one struct per instance); every global symbol is <model>_*."""
    import shutil
    import subprocess

    from auvcosim.native import IEEE_FLAGS, MODELS, NativeBuildError, compiler

    try:
        cc = compiler()
    except NativeBuildError as exc:
        pytest.skip(str(exc))
    if shutil.which("objdump") is None:
        pytest.skip("objdump (binutils) is not installed")
    obj = tmp_path / f"{model}.o"
    warn = ["-Wall", "-Wextra", "-pedantic", "-Werror", "-fPIC"]
    subprocess.run([cc, *IEEE_FLAGS, *warn, "-c", str(MODELS / f"{model}.c"), "-o", str(obj)], check=True)
    table = subprocess.run(["objdump", "-t", str(obj)], capture_output=True, text=True, check=True).stdout
    writable, foreign = [], []
    for line in table.splitlines():
        left, _, right = line.partition("\t")
        cols, name = left.split(), right.split()[-1] if right.split() else ""
        if len(cols) < 3 or not name:
            continue
        section = cols[-1]
        if "O" in cols[1:-1] and section.startswith((".data", ".bss")) and not section.startswith(".data.rel.ro"):
            writable.append(f"{name} ({section})")
        if cols[1] == "g" and section != "*UND*" and not name.startswith(f"{model}_"):
            foreign.append(name)
    assert not writable, f"objects in writable sections: {writable}"
    assert not foreign, f"global symbols without the {model}_ prefix: {foreign}"
