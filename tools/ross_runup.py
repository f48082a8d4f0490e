#!/usr/bin/env python3
"""ROSS 2.3.0 run-up of the RSM reference rotor, timed: the comparison beside amb-hil's run-up
in hil/bench-runup.sh.

The rotor of tests/data/reference/rsm_rotor.toml (28 Timoshenko shaft elements with shear,
rotary inertia and gyroscopics, the thrust-collar disk, two linear bearings with the assigned
stiffness and 3000 N·s/m), its unbalance, and the run-up of hil/scenarios/runup-0.1hz.toml:
0 -> 25 Hz at 0.1 Hz/s over 250 s, Newmark at 1 ms steps, reduced to `--modes` pseudo-modes
(24 by default; 0 = the full model). Prints one line: `ross <modes> modes: <wall> s` (the
integration only: import, rotor build and a short JIT warm-up run are not timed).
Usage: tools/ross_runup.py [--modes N] [--seconds S]
"""

import argparse
import contextlib
import io
import pathlib
import time
import tomllib

import numpy as np
import ross as rs

ROOT = pathlib.Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "tests" / "data" / "reference" / "rsm_rotor.toml"


def build_rotor(spec):
    m = spec["material"]
    steel = rs.Material(name="steel_rsm", rho=m["rho"], E=m["E"], Poisson=m["nu"])
    shaft, z = [], [0.0]
    for seg in spec["segments"]:
        le = seg["length"] / seg["n_elements"]
        for _ in range(seg["n_elements"]):
            shaft.append(
                rs.ShaftElement(
                    L=le,
                    idl=seg["inner_diameter"],
                    odl=seg["outer_diameter"],
                    material=steel,
                    shear_effects=True,
                    rotary_inertia=True,
                    gyroscopic=True,
                )
            )
            z.append(z[-1] + le)
    z = np.array(z)

    def node(position):
        return int(np.argmin(np.abs(z - position)))

    disks = [
        rs.DiskElement(n=node(d["position"]), m=d["mass"], Id=d["Id"], Ip=d["Ip"])
        for d in spec["disks"]
    ]
    bearings = [
        rs.BearingElement(
            n=node(b["position"]), kxx=b["kxx"], kyy=b["kyy"], cxx=b["cxx"], cyy=b["cyy"]
        )
        for b in spec["bearings"]
    ]
    return rs.Rotor(shaft, disks, bearings), node


def run_up(rotor, node, spec, seconds, modes, dt=1e-3):
    t = np.arange(0.0, seconds + 0.5 * dt, dt)
    top_hz = 25.0 * seconds / 250.0
    speed = 2.0 * np.pi * top_hz * t / seconds
    u = spec["unbalance"]
    force = rotor.unbalance_force_over_time(
        node=[node(u["position"])], magnitude=[u["magnitude"]], phase=[u["phase"]], omega=speed, t=t
    )
    kwargs = {"model_reduction": {"num_modes": modes}} if modes else {}
    with contextlib.redirect_stdout(io.StringIO()):
        start = time.perf_counter()
        rotor.run_time_response(speed, force.T, t, **kwargs)
        return time.perf_counter() - start


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", type=int, default=24)
    ap.add_argument("--seconds", type=float, default=250.0)
    args = ap.parse_args()
    spec = tomllib.loads(REFERENCE.read_text())
    rotor, node = build_rotor(spec)
    run_up(rotor, node, spec, 0.5, args.modes)  # JIT warm-up, not timed
    wall = run_up(rotor, node, spec, args.seconds, args.modes)
    label = f"{args.modes} modes" if args.modes else "full model"
    print(f"ross {label}: {wall:.2f} s")


if __name__ == "__main__":
    main()
