"""Small fmpy helpers for the FMU tests: run one FMU instance by variable name."""

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class Instance:
    """One FMU instance driven by variable names; collects the FMU's log messages."""

    def __init__(self, unzipdir, name="inst", start=0.0, params=None):
        self.md = read_model_description(unzipdir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages = []
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(loggingOn=True, callbacks=None)
        self._log_cb = None
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()
        for k, v in (params or {}).items():
            self.set(k, v)

    def exit_init(self):
        self.fmu.exitInitializationMode()

    def set(self, name, value):
        var = self.vars[name]
        if var.type == "Real":
            self.fmu.setReal([var.valueReference], [float(value)])
        elif var.type == "Integer":
            self.fmu.setInteger([var.valueReference], [int(value)])
        else:
            self.fmu.setBoolean([var.valueReference], [bool(value)])

    def get(self, names):
        return self.fmu.getReal([self.vars[n].valueReference for n in names])

    def step(self, t, h):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def free(self):
        try:
            self.fmu.terminate()
        except Exception:
            pass
        self.fmu.freeInstance()


def unzip(path, tmp_path_factory):
    return extract(str(path), unzipdir=str(tmp_path_factory.mktemp("unz")))


def state_round_trip(inst, continue_run):
    """Save the state, continue; restore it, continue; restore a deserialized copy, continue.

    Returns the three continuations (a bit-identical restore makes them equal) and frees the
    saved state; ``continue_run()`` drives ``inst`` and returns what it recorded.
    """
    saved = inst.fmu.getFMUstate()
    blob = inst.fmu.serializeFMUstate(saved)
    first = continue_run()
    inst.fmu.setFMUstate(saved)
    second = continue_run()
    inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(blob))
    third = continue_run()
    inst.fmu.freeFMUstate(saved)
    return first, second, third
