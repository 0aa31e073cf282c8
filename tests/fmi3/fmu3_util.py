"""Drive one FMI 3.0 FMU instance through fmpy by variable name (the FMI 3.0 twin of tests/fmu_util.py)."""

from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave


class Instance3:
    """One FMU3Slave instance; ``messages`` collects (status, message) of its log."""

    def __init__(self, unzipdir, name="inst", start=0.0, params=None):
        self.md = read_model_description(unzipdir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages = []
        self.fmu = FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(loggingOn=True, logMessage=self._log)
        self.fmu.enterInitializationMode(startTime=start)
        for k, v in (params or {}).items():
            self.set(k, v)

    def _log(self, env, status, category, message):
        self.messages.append((status, message.decode()))

    def exit_init(self):
        self.fmu.exitInitializationMode()

    def set(self, name, value):
        var = self.vars[name]
        values = list(value) if isinstance(value, (list, tuple)) else [value]
        if var.type == "Float64":
            self.fmu.setFloat64([var.valueReference], [float(x) for x in values])
        elif var.type == "Int32":
            self.fmu.setInt32([var.valueReference], [int(x) for x in values])
        else:
            self.fmu.setBoolean([var.valueReference], [bool(x) for x in values])

    def get(self, name):
        """The value of ``name``: a float/int/bool, or a list for an array variable."""
        var = self.vars[name]
        n = 1
        for d in var.shape:
            n *= d
        getter = {"Float64": self.fmu.getFloat64, "Int32": self.fmu.getInt32, "Boolean": self.fmu.getBoolean}
        values = getter[var.type]([var.valueReference], nValues=n)
        return list(values) if var.shape else values[0]

    def step(self, t, h):
        return self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
