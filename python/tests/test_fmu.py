"""The FMU of `railmill export-fmu`, checked with fmpy: its validation passes, and driving it
with a recorded railmill run (the cycle's inputs, cycle by cycle) gives the commands railmill's
own cycle gave."""

import ctypes
import subprocess

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

import railmill


@pytest.fixture(scope="module")
def fmu(railmill_bin, fmu_lib, tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu") / "fdafc.fmu"
    r = subprocess.run(
        [str(railmill_bin), "export-fmu", "--controller", "fdafc", "--library", str(fmu_lib),
         "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    return out


class Slave:
    """An fmpy co-simulation slave of the FMU, with the log messages kept."""

    def __init__(self, path):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(path))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName="railmill")
        self.log = []

        def logger(env, name, status, category, message):
            self.log.append((status, message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        addLoggerProxy(ctypes.byref(self.callbacks))
        self.slave.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()

    def refs(self, names):
        return [self.vr[n] for n in names]


def test_fmpy_validates_the_fmu(fmu):
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["q[1]"] == "m" and units["q[2]"] == "rad" and units["sensor.force_x"] == "N"
    assert units["command.qd[3]"] == "rad/s" and units["tangential.feed_nominal_mm_s"] == "mm/s"
    causality = {v.name: v.causality for v in md.modelVariables}
    assert causality["tangential.feed_bound"] == "parameter"
    assert causality["command.q[7]"] == "output" and causality["rail.offset_z"] == "input"


def test_a_cosimulation_gives_the_commands_of_railmills_own_cycle(fmu):
    rec = railmill.record_cycles("paper-sim", "fdafc", duration_s=8.0)
    n = len(rec["t_s"])
    s = Slave(fmu)
    q_in = s.refs([f"q[{i}]" for i in range(1, 8)])
    qd_in = s.refs([f"qd[{i}]" for i in range(1, 8)])
    w_in = s.refs(["sensor.force_x", "sensor.force_y", "sensor.force_z",
                   "sensor.torque_x", "sensor.torque_y", "sensor.torque_z"])
    seq_in = s.refs(["sensor.seq"])
    q_out = s.refs([f"command.q[{i}]" for i in range(1, 8)])
    qd_out = s.refs([f"command.qd[{i}]" for i in range(1, 8)])
    misc = s.refs(["feed", "s", "x_c", "f_n_ref"])
    s.slave.setReal(q_in, list(rec["q"][0]))
    s.slave.exitInitializationMode()
    got_q = np.empty((n, 7))
    got_qd = np.empty((n, 7))
    got_misc = np.empty((n, 4))
    for k in range(n):
        s.slave.setReal(q_in + qd_in + w_in,
                        list(rec["q"][k]) + list(rec["qd"][k]) + list(rec["wrench_sensor_n_nm"][k]))
        # a new sample is a new counter value; cycles without one repeat the last (-1: none
        # yet); FMI Integers are 32 bits, so the counter wraps as an int32
        seq = (int(rec["sample_seq"][k]) + (1 << 31)) % (1 << 32) - (1 << 31)
        s.slave.setInteger(seq_in, [seq])
        s.slave.doStep(currentCommunicationPoint=rec["t_s"][k], communicationStepSize=rec["dt_s"][k])
        got_q[k] = s.slave.getReal(q_out)
        got_qd[k] = s.slave.getReal(qd_out)
        got_misc[k] = s.slave.getReal(misc)
    s.slave.terminate()
    s.slave.freeInstance()
    assert rec["sample_new"].sum() > 50
    assert rec["feed_m_s"].max() > 0.004  # it fed along the rail
    assert np.abs(got_q - rec["command_q"]).max() <= 1e-12
    assert np.abs(got_qd - rec["command_qd"]).max() <= 1e-12
    want = np.stack([rec["feed_m_s"], rec["s_m"], rec["x_c_m"], rec["f_n_ref_n"]], axis=1)
    assert np.abs(got_misc - want).max() <= 1e-12
    assert not [m for st, m in s.log if st >= 3], s.log


def test_an_out_of_range_parameter_is_fmi2error_with_a_logged_message(fmu):
    s = Slave(fmu)
    s.slave.setReal(s.refs(["tangential.feed_bound"]), [5.0])
    with pytest.raises(FMICallException):
        s.slave.exitInitializationMode()
    assert any("tangential.feed_bound" in m and "outside 0 < x < 1" in m for st, m in s.log if st == 3), s.log
    # the instance is still there and answers: a step before initialisation is an error too
    with pytest.raises(FMICallException):
        s.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.001)
    s.slave.setReal(s.refs(["tangential.feed_bound"]), [0.3])
    s.slave.exitInitializationMode()  # a good value afterwards initialises
    with pytest.raises(FMICallException):
        s.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=float("nan"))
    with pytest.raises(FMICallException):
        s.slave.setReal([999999], [1.0])
    s.slave.terminate()
    s.slave.freeInstance()


def test_a_wrong_guid_or_resource_folder_fails_instantiation_without_crashing(fmu):
    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    slave = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=d,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    # fmpy's logger proxy keeps ONE process-wide pointer to the last logger registered with
    # addLoggerProxy, and its default callbacks call through it: with a Session's logger gone
    # (collected after its test) the default callbacks would call freed memory. So this test
    # registers a logger of its own, kept alive for the call, and checks what it was told.
    log = []

    def logger(env, name, status, category, message):
        log.append((status, message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    addLoggerProxy(ctypes.byref(callbacks))
    with pytest.raises(Exception, match="instantiate"):
        slave.instantiate(callbacks=callbacks, loggingOn=True)
    assert any(st == 3 and "GUID" in m for st, m in log), log
