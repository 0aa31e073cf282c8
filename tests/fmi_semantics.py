"""Measure an FMU's dependencies by perturbation, through fmpy and the FMU's own binaries.

For FMI 2.0 (``FMU2Slave``) and FMI 3.0 (``FMU3Slave``) alike: an instance is put in
Initialization Mode with a baseline of start values, parameters and inputs; every output is read;
then each input and parameter in turn is moved a little and, when it is not zero, to its negative
(a sign, a threshold at 0; only valid values: the model is made from each in this process first)
and every output read again: an output that changed depends on it at
initialization (an *initial unknown* dependency). After exitInitializationMode the same is done
with the inputs alone at a few communication points (at a sample instant and between samples):
an output that changed with an input at the same instant has direct feedthrough from it (an
*Outputs* dependency). The measured sets are the union over several baselines (random valid
parameter values and inputs, seeded), since a dependency may show only in part of the parameter
space (e.g. the dead-zone widths matter only for a command outside the dead band).
"""

import math
import random
import xml.etree.ElementTree as ET
from pathlib import Path

from fmpy import read_model_description

BASELINES = 20  # the start values and this many random variants
SEED = 20240611
REL = 1e-3  # relative size of a perturbation of a Real (absolute below 1e-2)


def fmi2_class(name):
    """The FMI 2.0 FMU class ``name`` in this process (its glue is the FMUs' code)."""
    from auvcosim.build import FMU_SOURCES, ROOT
    from auvcosim.readme_tables import load_class

    return load_class(ROOT / FMU_SOURCES[name], name)


def declared(unzipdir):
    """({output: set of names} of Outputs, the same of InitialUnknowns) from modelDescription.xml."""
    root = ET.parse(Path(unzipdir) / "modelDescription.xml").getroot()
    ms = root.find("ModelStructure")
    if root.get("fmiVersion") == "2.0":
        names = [sv.get("name") for sv in root.find("ModelVariables")]

        def read(path):
            out = {}
            for u in ms.findall(path):
                deps = (u.get("dependencies") or "").split()
                out[names[int(u.get("index")) - 1]] = {names[int(d) - 1] for d in deps}
            return out

        return read("Outputs/Unknown"), read("InitialUnknowns/Unknown")
    by_vr = {v.get("valueReference"): v.get("name") for v in root.find("ModelVariables")}

    def read3(tag):
        return {
            by_vr[u.get("valueReference")]: {by_vr[d] for d in (u.get("dependencies") or "").split()}
            for u in ms.findall(tag)
        }

    return read3("Output"), read3("InitialUnknown")


class Probe:
    """One instance of an FMU (FMI 2.0 or 3.0) driven by variable name through fmpy."""

    def __init__(self, unzipdir, start_values):
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.md = read_model_description(str(unzipdir))
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.messages = []
        args = dict(
            guid=self.md.guid,
            unzipDirectory=str(unzipdir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="probe",
        )
        if self.fmi3:
            self.fmu = FMU3Slave(**args)
            self.fmu.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg: self.messages.append(msg))
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu = FMU2Slave(**args)
            self.fmu.instantiate(loggingOn=True)
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        for name, value in start_values.items():
            self.set(name, value)

    def set(self, name, value):
        v = self.vars[name]
        f = self.fmu
        if v.type in ("Real", "Float64"):
            (f.setFloat64 if self.fmi3 else f.setReal)([v.valueReference], [float(value)])
        elif v.type in ("Integer", "Int32"):
            (f.setInt32 if self.fmi3 else f.setInteger)([v.valueReference], [int(value)])
        else:
            f.setBoolean([v.valueReference], [bool(value)])

    def read(self):
        """{output: tuple of its values} (an FMI 3.0 array: every element)."""
        out = {}
        for name in self.outputs:
            v = self.vars[name]
            if self.fmi3:
                n = math.prod(v.shape) if v.shape else 1
                out[name] = tuple(self.fmu.getFloat64([v.valueReference], nValues=n))
            else:
                out[name] = tuple(self.fmu.getReal([v.valueReference]))
        return out

    def exit(self):
        self.fmu.exitInitializationMode()

    def step(self, t, h):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def _valid(cls, values):
    from auvcosim.models.errors import ParameterError

    try:
        cls(instance_name="check").make_model(values, 0.0)
    except ParameterError:
        return False
    return True


def _moved(var, x):
    """Candidate values near ``x`` for the spec variable ``var``, in its declared bounds."""
    if var.type == "Boolean":
        return [not x]
    if var.type == "Integer":
        return [y for y in (x + 1, x - 1, -x) if y != x and _inside(var, y)]
    d = REL * max(abs(x), 1e-2)
    out = []
    for y in (x + d, x - d, -x) if x else (x + d, x - d):  # -x: a sign (+-1 only), a threshold at 0
        if var.min is not None and y < var.min or var.max is not None and y > var.max:
            continue
        if var.exclusive_min is not None and y <= var.exclusive_min:
            continue
        if var.exclusive_max is not None and y >= var.exclusive_max:
            continue
        out.append(y)
    return out


def _proposal(v, rng, scale):
    """A random value for the spec variable ``v`` (None: keep its start value)."""
    if v.kind == "input":
        return rng.uniform(-scale, scale)
    if v.type == "Boolean":
        return rng.random() < 0.5
    if v.type == "Integer":
        if v.min is not None and v.max is not None and v.max - v.min <= 10:
            return rng.randint(v.min, v.max)
        return None
    if v.min in (None, 0.0) and v.exclusive_min is None and rng.random() < 0.3:
        return 0.0  # a switch-off value (no lag, enabled from t0, t_switch at t0, ...)
    if v.start != 0.0:
        return v.start * rng.uniform(0.8, 1.2)
    return rng.uniform(-0.1, 0.1)  # an initial state or offset at 0: move it too


def _inside(v, y):
    return (
        (v.min is None or y >= v.min)
        and (v.max is None or y <= v.max)
        and (v.exclusive_min is None or y > v.exclusive_min)
        and (v.exclusive_max is None or y < v.exclusive_max)
    )


def baselines(cls, n=BASELINES, seed=SEED):
    """The start values and ``n`` random valid variants ({name: value} of inputs and parameters).

    A variant moves every variable in turn (in a random order) and keeps a move only while the
    model can still be made, so one value the model refuses never discards the others.
    """
    spec = [v for v in cls.VARIABLES if v.kind != "output"]
    start = {v.name: v.start for v in spec}
    rng = random.Random(seed)
    out = [dict(start)]
    for _ in range(n):
        cand = dict(start)
        scale = rng.choice((0.03, 0.1, 0.5))  # inside dead bands and saturations, and beyond
        for v in rng.sample(spec, len(spec)):
            y = _proposal(v, rng, scale)
            if y is None or not _inside(v, y):
                continue
            if v.kind == "input" or _valid(cls, dict(cand, **{v.name: y})):
                cand[v.name] = y
        out.append(cand)
    # and every level of each small Integer choice (a law, a mode) over the first random variants, so
    # that a dependency only one level has (g_0 of law 2, with b_0 != 0) is measured whatever the
    # random variants hit when a new variable changes their draws
    for base in out[1:3]:
        for v in spec:
            if v.type == "Integer" and v.min is not None and v.max is not None and v.max - v.min <= 3:
                for level in range(int(v.min), int(v.max) + 1):
                    cand = dict(base, **{v.name: level})
                    if level != base[v.name] and _valid(cls, cand):
                        out.append(cand)
    return out


def _changed(a, b):
    return any(x != y and not (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


def measure(unzipdir, cls):
    """(Outputs dependencies, InitialUnknowns dependencies) measured: {output: set of names}."""
    spec = {v.name: v for v in cls.VARIABLES}
    settable = [v.name for v in cls.VARIABLES if v.kind != "output"]
    inputs = [v.name for v in cls.VARIABLES if v.kind == "input"]
    init = None
    feed = None
    for base in baselines(cls):
        p = Probe(unzipdir, base)
        if init is None:
            init = {o: set() for o in p.outputs}
            feed = {o: set() for o in p.outputs}
        ref = p.read()
        for name in settable:
            for y in _moved(spec[name], base[name]):  # every valid move: small ones and the sign flip
                if not _valid(cls, dict(base, **{name: y})):
                    continue
                p.set(name, y)
                now = p.read()
                p.set(name, base[name])
                for o in p.outputs:
                    if _changed(now[o], ref[o]):
                        init[o].add(name)
                assert p.read() == ref, f"{name}: restoring its value did not restore the outputs"
        p.exit()
        period = base.get("sample_period")
        h = period / 2 if period else 0.01
        t = 0.0
        for _ in range(3):  # t0 (a sample instant), between two samples, the next sample instant
            ref = p.read()
            for name in inputs:
                p.set(name, base[name] + REL * max(abs(base[name]), 1e-2))
                now = p.read()
                p.set(name, base[name])
                for o in p.outputs:
                    if _changed(now[o], ref[o]):
                        feed[o].add(name)
            try:
                p.step(t, h)
            except Exception:  # e.g. the 6-DOF plant refuses to leave the water: measured so far
                break
            t += h
        p.free()
    return feed, init
