#!/usr/bin/env python3
"""Damped Campbell diagram of the RSM rotor of hil/rsm.toml on LINEAR bearings, with ROSS.

The reference for tests/stability_ross.rs: the same geometry as hil/rsm.toml (its segments,
their element counts, the thrust collar), Timoshenko shaft elements (shear, rotary inertia,
gyroscopic), and at each AMB position a linear bearing with the rig's assigned stiffness and
the damping C below, isotropic. ROSS solves the full FE model (no modal truncation); the
frequencies and log decrements of the lateral modes below 100 Hz are written to
tests/data/ross_damped_campbell.json. The test compares `amb-hil`'s stability map of the same
rotor with `type = "linear"` bearings (stiffness = assigned, damping = C) against it.

Run once (the test reads the stored values; it does not need ROSS):

    python3 -m venv /tmp/ross-venv
    /tmp/ross-venv/bin/pip install ross-rotordynamics==2.3.0 'plotly<7'
    /tmp/ross-venv/bin/python tools/ross_damped_campbell.py
"""

import json
import pathlib
import sys
import tomllib

import numpy as np
import ross as rs

ROOT = pathlib.Path(__file__).resolve().parent.parent
RIG = ROOT / "hil" / "rsm.toml"
OUT = ROOT / "tests" / "data" / "ross_damped_campbell.json"

# Bearing damping, N s/m: of the order of the AMB damping the case study uses, so that the
# rigid-body modes are well damped and the flexural ones lightly (both regimes are checked).
DAMPING_N_S_PER_M = 3000.0
SPEEDS_HZ = [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0]
MAX_FREQUENCY_HZ = 100.0


def main():
    rig = tomllib.loads(RIG.read_text())
    mat = rig["rotor"]["material"]
    steel = rs.Material(
        name="rsm_steel",
        rho=mat["density"],
        E=mat["youngs_modulus"],
        Poisson=mat["poisson_ratio"],
    )
    shaft = []
    z = [0.0]
    for seg in rig["rotor"]["segment"]:
        n = seg["elements"]
        for _ in range(n):
            shaft.append(
                rs.ShaftElement(
                    L=seg["length"] / n,
                    idl=seg.get("inner_diameter", 0.0),
                    odl=seg["outer_diameter"],
                    material=steel,
                    shear_effects=True,
                    rotary_inertia=True,
                    gyroscopic=True,
                )
            )
            z.append(z[-1] + seg["length"] / n)
    z = np.array(z)

    def node(pos):
        i = int(np.argmin(abs(z - pos)))
        assert abs(z[i] - pos) < 1e-9, f"no node at z = {pos} (nearest {z[i]})"
        return i

    disks = [
        rs.DiskElement(
            n=node(d["position"]),
            m=d["mass"],
            Id=d["diametral_inertia"],
            Ip=d["polar_inertia"],
        )
        for d in rig["rotor"].get("disk", [])
    ]
    bearings = [
        rs.BearingElement(
            n=node(b["position"]),
            kxx=b["assigned_stiffness"],
            kyy=b["assigned_stiffness"],
            cxx=DAMPING_N_S_PER_M,
            cyy=DAMPING_N_S_PER_M,
            tag=b["name"],
        )
        for b in rig["bearing"]
    ]
    rotor = rs.Rotor(shaft, disks, bearings)
    speeds = np.array(SPEEDS_HZ) * 2 * np.pi
    camp = rotor.run_campbell(speeds, frequencies=24)
    points = []
    for i, f in enumerate(SPEEDS_HZ):
        modes = []
        for j in range(camp.wd.shape[1]):
            wd_hz = camp.wd[i, j] / (2 * np.pi)
            if not (0.5 < wd_hz < MAX_FREQUENCY_HZ):
                continue
            whirl = camp.whirl_values[i, j]
            modes.append(
                {
                    "frequency_hz": float(wd_hz),
                    "log_decrement": float(camp.log_dec[i, j]),
                    "damping_ratio": float(camp.damping_ratio[i, j]),
                    # ROSS: 0 forward, 1 backward, 0.5 mixed; NaN for axial/torsional modes.
                    "whirl": float(whirl),
                }
            )
        points.append({"speed_hz": f, "modes": modes})
    data = {
        "description": "Damped Campbell diagram of hil/rsm.toml's rotor on linear bearings "
        "(k = assigned stiffness, c below), ROSS full FE model",
        "ross_version": rs.__version__,
        "tool": "tools/ross_damped_campbell.py",
        "bearing_damping_n_s_per_m": DAMPING_N_S_PER_M,
        "bearing_stiffness_n_per_m": {b["name"]: b["assigned_stiffness"] for b in rig["bearing"]},
        "elements": len(shaft),
        "points": points,
    }
    OUT.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {OUT}", file=sys.stderr)
    for p in points:
        print(p["speed_hz"], [(round(m["frequency_hz"], 3), round(m["log_decrement"], 4), m["whirl"]) for m in p["modes"]])


if __name__ == "__main__":
    main()
