"""Plans for the C host (tests/native/c_host_native.c): a system of native FMUs, one loop, on Linux or Windows.

A plan names each FMU's library, GUID / instantiation token and resources for one platform (linux64 or
win64, the latter as Wine sees this machine's files: drive Z:), the parameters to set, the per-step
instructions and the outputs to record. The same plan on both platforms makes the same FMI calls in
the same order, so the two runs differ only where the compiled code does.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import numpy as np

from auvcosim.native.build import native_id

HEADING_VISITS = (("in", "controller"), ("step", "controller"), ("in", "actuator"), ("step", "actuator"),
                  ("in", "plant"), ("step", "plant"))  # fmt: skip
"""Gauss-Seidel in the order of the heading system's first C host: controller, actuator, plant."""

CLIMB_VISITS = (("in", "guidance"), ("in", "yaw"), ("in", "pitch"), ("in", "guidance"), ("in", "actuator"),
                ("in", "plant"), ("step", "plant"), ("step", "actuator"), ("step", "yaw"), ("step", "pitch"),
                ("step", "guidance"))  # fmt: skip
"""Every connection at t first (the guidance twice: its setpoints before the controllers, its commands after
them, as our master's variable-level Gauss-Seidel does), then every FMU steps; the controllers and the
guidance every 0.1 s (their step-size hint)."""

PLATFORM = {2: {"linux64": "linux64", "win64": "win64"}, 3: {"linux64": "x86_64-linux", "win64": "x86_64-windows"}}
SUFFIX = {"linux64": ".so", "win64": ".dll"}


def bits(x: float) -> str:
    return struct.pack("<d", float(x))[::-1].hex()


def wine_path(path: Path) -> str:
    """``path`` as a Windows path under Wine, whose drive Z: is this machine's root."""
    return "Z:" + str(PurePosixPath(path)).replace("/", "\\")


@dataclass
class Plan:
    text: str
    columns: list[str]  # "component.variable", FMI 3.0 array elements as variable1 ... variablek
    steps: int
    h: float

    def read(self, path: Path) -> np.ndarray:
        """The host's output file as a (steps + 1, columns) array; its size checked first."""
        raw = np.fromfile(path, dtype="<f8")
        if raw.size != (self.steps + 1) * len(self.columns):
            raise AssertionError(f"{path}: {raw.size} values, expected {(self.steps + 1) * len(self.columns)}")
        return raw.reshape(self.steps + 1, len(self.columns))


def unpacked(fmu: Path, dest: Path):
    """(folder, model description) of ``fmu`` extracted into ``dest`` (once)."""
    from fmpy import extract, read_model_description

    if not (dest / "modelDescription.xml").is_file():
        extract(str(fmu), unzipdir=str(dest))
    return dest, read_model_description(str(dest))


def system_plan(native_dir, system: str, fmi: int, platform: str, work: Path, steps: int | None = None,
                parameters: dict | None = None, visits=None, reload=()) -> Plan:  # fmt: skip
    """The plan of ``system`` ("heading" or "climb") over the native FMUs of ``native_dir`` (a
    ``build_fmus.py`` output folder): FMI ``fmi``, binaries of ``platform``, ``steps`` macro steps
    (default: the system's whole horizon), ``parameters`` {component: {name: value}} (default: the
    system's start values for heading, its canonical set for climb), every output of every FMU recorded."""
    from auvcosim.build import systems

    spec = systems()[system]
    h = spec.base_step
    steps = int(round(spec.stop_time / h)) if steps is None else steps
    if parameters is None:
        parameters = {} if system == "heading" else spec.parameter_sets[spec.default_variant]
    visits = visits or (HEADING_VISITS if system == "heading" else CLIMB_VISITS)
    sub = "fmus" if fmi == 2 else "fmus3"
    index, mds, lines, columns = {}, {}, [f"fmi\t{fmi}", f"h\t{bits(h)}", f"steps\t{steps}"], []
    win = platform == "win64"
    for i, comp in enumerate(spec.components):
        nid = native_id(Path(comp.fmu).stem)
        folder, md = unpacked(Path(native_dir) / "native" / sub / f"{nid}.fmu", Path(work) / f"{sub}-{nid}")
        guid = md.guid if fmi == 2 else md.instantiationToken
        lib = folder / "binaries" / PLATFORM[fmi][platform] / f"{nid}{SUFFIX[platform]}"
        res = folder / "resources"
        if fmi == 2:
            where = "file:///" + wine_path(res).replace("\\", "/") if win else res.as_uri()
        else:
            where = wine_path(res) + "\\" if win else f"{res}/"
        lines.append(f"fmu\t{wine_path(lib) if win else lib}\t{guid}\t{where}\t{comp.name}\t{int(comp.name in reload)}")
        index[comp.name], mds[comp.name] = i, {v.name: v for v in md.modelVariables}
    for comp, values in parameters.items():
        for name, value in values.items():
            var = mds[comp][name]
            if var.type in ("Real", "Float64"):
                lines.append(f"par\t{index[comp]}\tr\t{var.valueReference}\t{bits(value)}")
            else:
                kind = "b" if var.type == "Boolean" else "i"
                lines.append(f"par\t{index[comp]}\t{kind}\t{var.valueReference}\t{int(value)}")
    into = {}
    for c in spec.connections:
        (sc, sv), (dc, dv) = c.start.split("."), c.end.split(".")
        into.setdefault(dc, []).append((mds[dc][dv].valueReference, sc, mds[sc][sv].valueReference))
    period = {c.name: int(round((c.step_size or h) / h)) for c in spec.components}
    for what, comp in visits:
        if what == "in":
            lines += [f"copy\t{index[comp]}\t{dvr}\t{index[sc]}\t{svr}" for dvr, sc, svr in into.get(comp, [])]
        else:
            lines.append(f"step\t{index[comp]}\t{period[comp]}")
    for comp in spec.components:
        for var in mds[comp.name].values():
            if var.causality != "output":
                continue
            count = int(var.dimensions[0].start) if getattr(var, "dimensions", None) else 1
            lines.append(f"out\t{index[comp.name]}\t{var.valueReference}\t{count}")
            names = [var.name] if count == 1 else [f"{var.name}{k + 1}" for k in range(count)]
            columns += [f"{comp.name}.{n}" for n in names]
    return Plan("\n".join(lines) + "\n", columns, steps, h)
