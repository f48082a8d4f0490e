"""Closes the loop around the amb-hil rotor FMU with a PD controller, in FMPy.

    python examples/fmu/pd_loop.py rsm.fmu --duration 0.2 --out fmu.csv

The FMU comes from `amb-hil fmu --rig hil/rsm.toml --out rsm.fmu` (FMI 3.0, or 2.0 with
`--fmi 2`: the script takes either). Every AMB axis gets

    i_c = -(K_p x + K_d v),  limited to +-(i_max - i_0),

from the sensor named like its bearing; v is the backward difference of x through a
first-order low-pass at --cutoff-hz, and the command computed from the readings after step k
drives step k + 2 (one sample of computation delay, which the FMU does not contain: the
importer adds it, here with a one-sample queue). That is the built-in controller's `pid` law
with K_i = 0, computed in the same order, so the result equals

    amb-hil simulate --rig hil/rsm.toml --set controller.law=pid \
        --set controller.pid.proportional=K_P --set controller.pid.derivative=K_D ...

to the last bit (tests/fmu_fmpy.rs checks it). The CSV has simulate's telemetry columns.
"""

import argparse
import math
import shutil
import sys
import tempfile

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


class Axis:
    """PD on one axis: velocity filter, law, saturation (as amb-core's AxisController)."""

    def __init__(self, kp, kd, step_s, cutoff_hz, max_current_a):
        self.kp, self.kd, self.max_current_a = kp, kd, max_current_a
        self.alpha = math.exp(-2.0 * math.pi * cutoff_hz * step_s)
        self.one_minus_alpha = 1.0 - self.alpha
        self.inv_t = 1.0 / step_s
        self.previous = 0.0
        self.velocity = 0.0
        self.primed = False

    def update(self, x, bias_a):
        if not self.primed:
            self.primed = True
            self.previous = x
            v = 0.0
        else:
            raw = (x - self.previous) * self.inv_t
            self.previous = x
            self.velocity = self.alpha * self.velocity + self.one_minus_alpha * raw
            v = self.velocity
        # The integral term is 0 (K_i = 0), added as the built-in law adds it.
        i = -(self.kp * x + self.kd * v + 0.0)
        lim = max(self.max_current_a - bias_a, 0.0)
        return lim if i > lim else (-lim if i < -lim else i)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("fmu")
    p.add_argument("--kp", type=float, default=8500.0, help="K_p, A/m")
    p.add_argument("--kd", type=float, default=36.0, help="K_d, A s/m")
    p.add_argument("--cutoff-hz", type=float, default=1000.0, help="velocity filter, Hz")
    p.add_argument("--max-current", type=float, default=8.0, help="i_max of the coils, A")
    p.add_argument("--speed-hz", type=float, default=10.0, help="constant speed, Hz")
    p.add_argument("--duration", type=float, default=0.2, help="simulated time, s")
    p.add_argument("--seed", type=int, help="the seed parameter (default: the rig's)")
    p.add_argument("--no-noise", action="store_true", help="sensor_noise = false")
    p.add_argument("--out", help="CSV of the outputs, one row per step")
    args = p.parse_args()

    md = read_model_description(args.fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {v.name: v.start for v in md.modelVariables}
    step_s = float(md.defaultExperiment.stepSize)  # the rig's loop period
    names = [v.name for v in md.modelVariables]
    bearings = [n[len("coil."):-len(".bias")] for n in names
                if n.startswith("coil.") and n.endswith(".bias")]
    sensors = [n[len("sensor."):-2] for n in names if n.startswith("sensor.") and n.endswith(".x")]
    outputs = (["rotor.speed", "rotor.angle"]
               + [f"sensor.{s}.{d}" for s in sensors for d in "xy"]
               + [f"coil.{b}.{d}.{c}_current" for b in bearings for d in "xy"
                  for c in ("plus", "minus")]
               + [f"amb.{b}.{d}.force" for b in bearings for d in "xy"]
               + [n for n in names if n.startswith("touchdown.") and n.endswith(".normal_force")])
    out_vr = [vr[n] for n in outputs]
    axes = [(b, d) for b in bearings for d in "xy"]
    bias = [float(start[f"coil.{b}.bias"]) for b in bearings]
    controllers = [Axis(args.kp, args.kd, step_s, args.cutoff_hz, args.max_current)
                   for _ in axes]

    unzipdir = extract(args.fmu, unzipdir=tempfile.mkdtemp())
    fmi2 = md.fmiVersion == "2.0"
    fmu = (FMU2Slave if fmi2 else FMU3Slave)(
        guid=md.guid, unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="rotor")
    # FMI 2.0 names the types Real and Integer; 3.0 Float64 and UInt64.
    get_real = fmu.getReal if fmi2 else fmu.getFloat64
    set_real = fmu.setReal if fmi2 else fmu.setFloat64
    set_seed = fmu.setInteger if fmi2 else fmu.setUInt64
    rows = []
    try:
        fmu.instantiate()
        if args.seed is not None:
            set_seed([vr["seed"]], [args.seed])
        fmu.setBoolean([vr["sensor_noise"]], [not args.no_noise])
        set_real([vr["initial_speed"]], [args.speed_hz])
        if fmi2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        set_real([vr[f"coil.{b}.bias"] for b in bearings], bias)
        set_real([vr["drive.speed_command"]], [args.speed_hz])
        fmu.exitInitializationMode()
        # One sample of computation delay: the queue holds the command of the last sample.
        pending = [0.0] * len(axes)
        t = 0.0
        for _ in range(round(args.duration / step_s)):
            x = get_real([vr[f"sensor.{b}.{d}"] for b, d in axes])
            fresh = [c.update(xi, bias[k // 2]) for k, (c, xi) in enumerate(zip(controllers, x))]
            command, pending = pending, fresh
            set_real([vr[f"coil.{b}.{d}.command"] for b, d in axes], command)
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step_s)
            t = get_real([vr["time"]])[0]
            rows.append([t] + get_real(out_vr))
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)

    if args.out:
        with open(args.out, "w") as f:
            f.write(",".join(["time"] + outputs) + "\n")
            for r in rows:
                f.write(",".join(repr(v) for v in r) + "\n")
    peak = max(math.hypot(r[3 + 2 * j], r[4 + 2 * j]) for r in rows for j in range(len(sensors)))
    print(f"{len(rows)} steps of {step_s} s, peak displacement {peak:.3e} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
