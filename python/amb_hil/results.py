"""Readers of what amb-hil writes: ``summary.json`` (a run's summary), ``telemetry.csv`` (one
row per step or per decimation, header ``name [unit]``) and the files of ``amb-hil commission
sensitivity`` (``sensitivity.json``, ``sensitivity.csv``). The names and units are the
emulator's own (``docs/interface.md`` and the README's telemetry table); nothing here
renames them.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

PathLike = Union[str, Path]

# The supervisor's E2E statuses of the command frames, as the summary counts them.
E2E_STATUSES = ("ok", "ok_some_lost", "repeated", "wrong_sequence", "wrong_crc", "no_new_data")


@dataclass(frozen=True)
class Trip:
    """One trip of the supervision."""

    step: int
    time_s: float
    cause: str
    """``no_controller``, ``command_timeout``, ``link_invalid``, ``heartbeat_lost``,
    ``operator`` or ``interface_mismatch``."""
    released_step: Optional[int]
    """Step of the release (None: still tripped at the end)."""
    safe_s: float
    """Time in the safe state, s."""


@dataclass(frozen=True)
class Summary:
    """The summary of an emulator run (``summary.json``), the fields a test asserts on typed;
    everything else in :attr:`raw`."""

    rig: str
    iface: str
    lockstep: bool
    rate_hz: float
    steps: int
    simulated_s: float
    wall_s: float
    overruns: int
    touchdown_contacts: int
    """Touchdown contact onsets over the run."""
    watchdog_trips: int
    trips: Tuple[Trip, ...]
    state_end: Optional[str]
    """The supervisor's state at the end: ``waiting``, ``armed``, ``tripped``, ``rearming``."""
    lockstep_timeouts: int
    lockstep_silent_steps: int
    rx: Dict[str, int]
    """Receive counters: ``accepted`` and one per kind of bad frame."""
    e2e: Dict[str, int]
    """Command frames per E2E status."""
    peak_displacement_m: Dict[str, float]
    """Per sensor, the largest radius over the run, m."""
    zones: Dict[str, str]
    """Per sensor, its ISO 14839-2 zone (A … D)."""
    clearance_m: Optional[float]
    """Smallest touchdown clearance C_min, m."""
    ended_by: Optional[str]
    raw: Dict[str, Any] = field(repr=False)

    @property
    def repeatable(self) -> bool:
        """Lock-step with no wait that ran out on the wall clock: the run repeats bit for bit."""
        return self.lockstep and self.lockstep_timeouts == 0 and self.lockstep_silent_steps == 0

    @property
    def rx_anomalies(self) -> Dict[str, int]:
        """The receive counters above zero other than ``accepted`` and ``ignored`` (frames for
        other nodes): bad kinds, lengths, CRCs, counter gaps, missed and duplicate frames,
        commands beyond the amplifier's range."""
        return {k: v for k, v in self.rx.items() if k not in ("accepted", "ignored") and v}

    @classmethod
    def from_json(cls, s: Dict[str, Any]) -> "Summary":
        sup = s.get("supervision") or {}
        return cls(
            rig=s["rig"],
            iface=s["iface"],
            lockstep=bool(s["lockstep"]),
            rate_hz=float(s["rate_hz"]),
            steps=int(s["steps"]),
            simulated_s=float(s["simulated_s"]),
            wall_s=float(s["wall_s"]),
            overruns=int(s["overruns"]),
            touchdown_contacts=int(s["touchdown_contacts"]),
            watchdog_trips=int(s["watchdog_trips"]),
            trips=tuple(
                Trip(
                    step=int(t["step"]),
                    time_s=float(t["time_s"]),
                    cause=str(t["cause"]),
                    released_step=None if t.get("released_step") is None else int(t["released_step"]),
                    safe_s=float(t["safe_s"]),
                )
                for t in sup.get("trips", [])
            ),
            state_end=sup.get("state_end"),
            lockstep_timeouts=int(s["lockstep_timeouts"]),
            lockstep_silent_steps=int(s.get("lockstep_silent_steps", 0)),
            rx={k: int(v) for k, v in s["rx"].items()},
            e2e={k: int(v) for k, v in (sup.get("statuses") or {}).items()},
            peak_displacement_m={k: float(v) for k, v in (s.get("peak_displacement_m") or {}).items()},
            zones={k: v["zone"] for k, v in (s.get("vibration_zones") or {}).items()},
            clearance_m=s.get("clearance_m"),
            ended_by=s.get("ended_by"),
            raw=s,
        )


def read_summary(path: PathLike) -> Summary:
    """Reads ``summary.json`` (a file, or a log folder holding one)."""
    p = Path(path)
    if p.is_dir():
        p = p / "summary.json"
    with open(p, encoding="utf-8") as f:
        return Summary.from_json(json.load(f))


_HEADER = re.compile(r"^(?P<name>[^\[]+?)\s*\[(?P<unit>[^\]]*)\]$")


class Telemetry:
    """``telemetry.csv`` as numpy columns: ``t["sensor_upper_x"]`` (m), ``t.unit(name)``,
    ``t.time`` (s), ``t.names``."""

    def __init__(self, names: List[str], units: List[str], data: np.ndarray, path: Path):
        self.names = names
        self.units = dict(zip(names, units))
        self._index = {n: i for i, n in enumerate(names)}
        self._data = data
        self.path = path

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._data[:, self._index[name]]
        except KeyError:
            raise KeyError(
                f"{self.path}: no column `{name}` (columns: {', '.join(self.names)})"
            ) from None

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def __len__(self) -> int:
        return self._data.shape[0]

    def unit(self, name: str) -> str:
        """The unit of a column as the header states it (``m``, ``A``, ``N m``, ``1``)."""
        self[name]
        return self.units[name]

    @property
    def time(self) -> np.ndarray:
        return self["time"]

    @property
    def sensors(self) -> List[str]:
        """Sensor names, in rig order (from the ``sensor_<name>_x`` columns)."""
        return [n[len("sensor_") : -2] for n in self.names if n.startswith("sensor_") and n.endswith("_x")]

    def window(self, from_s: float = 0.0, to_s: Optional[float] = None) -> np.ndarray:
        """A boolean mask of the rows in ``from_s`` … ``to_s`` (None: to the end), s."""
        t = self.time
        m = t >= from_s
        if to_s is not None:
            m &= t <= to_s
        return m

    def radius(self, sensor: str) -> np.ndarray:
        """√(x² + y²) of a sensor's reading per row, m."""
        return np.hypot(self[f"sensor_{sensor}_x"], self[f"sensor_{sensor}_y"])

    def contact_onsets(self, from_s: float = 0.0, to_s: Optional[float] = None) -> int:
        """Touchdown contact onsets in the window: per touchdown bearing, the rows at which its
        normal force turns positive (not the first row: a contact at the start is none),
        summed — the summary's ``touchdown_contacts`` rule when every step is a row."""
        rows = self.window(from_s, to_s)
        n, k = 0, 0
        while f"touchdown{k}_normal" in self:
            f = self[f"touchdown{k}_normal"]
            on = f > 0.0
            onset = on & ~np.concatenate(([True], on[:-1]))
            n += int(np.count_nonzero(onset & rows))
            k += 1
        return n


def read_telemetry(path: PathLike) -> Telemetry:
    """Reads ``telemetry.csv`` (a file, or a log folder holding one)."""
    p = Path(path)
    if p.is_dir():
        p = p / "telemetry.csv"
    with open(p, encoding="utf-8") as f:
        header = next(csv.reader(f))
    names, units = [], []
    for h in header:
        m = _HEADER.match(h.strip())
        if not m:
            raise ValueError(f"{p}: column header `{h}` is not `name [unit]`")
        names.append(m["name"])
        units.append(m["unit"])
    data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.empty((0, len(names)))
    if data.shape[1] != len(names):
        raise ValueError(f"{p}: {data.shape[1]} values a row, {len(names)} columns")
    return Telemetry(names, units, data, p)


@dataclass(frozen=True)
class Axis:
    """One axis of a sensitivity measurement."""

    name: str
    """``lower.x``, ..."""
    peak: Optional[float]
    """Peak |G_s| over the lines with coherence ≥ 0.9 (None: none)."""
    peak_hz: Optional[float]
    zone: Optional[str]
    """Its ISO 14839-3 zone."""
    meets_target: Optional[bool]
    """Whether it meets ``--target`` (None: no target given)."""
    model_peak: Optional[float]
    frequency_hz: np.ndarray
    gs: np.ndarray
    """G_s per line (complex)."""
    coherence: np.ndarray


@dataclass(frozen=True)
class Sensitivity:
    """The files of ``amb-hil commission sensitivity``."""

    rig: str
    lockstep: bool
    target_zone: Optional[str]
    axes: Dict[str, Axis]
    raw: Dict[str, Any] = field(repr=False)

    def __getitem__(self, axis: str) -> Axis:
        return self.axes[axis]


def read_sensitivity(out: PathLike) -> Sensitivity:
    """Reads the output folder of ``amb-hil commission sensitivity``: ``sensitivity.json``
    (peaks, zones) and ``sensitivity.csv`` (per axis and line: G_s and γ²)."""
    d = Path(out)
    with open(d / "sensitivity.json", encoding="utf-8") as f:
        j = json.load(f)
    lines: Dict[str, List[Tuple[float, complex, float]]] = {}
    with open(d / "sensitivity.csv", encoding="utf-8", newline="") as f:
        for r in csv.DictReader(f):
            lines.setdefault(r["axis"], []).append(
                (float(r["frequency_hz"]), complex(float(r["gs_re"]), float(r["gs_im"])), float(r["coherence"]))
            )
    axes = {}
    for a in j["axes"]:
        ls = lines.get(a["axis"], [])
        axes[a["axis"]] = Axis(
            name=a["axis"],
            peak=a.get("peak"),
            peak_hz=a.get("peak_hz"),
            zone=a.get("zone"),
            meets_target=a.get("meets_target"),
            model_peak=a.get("model_peak"),
            frequency_hz=np.array([x[0] for x in ls]),
            gs=np.array([x[1] for x in ls], dtype=complex),
            coherence=np.array([x[2] for x in ls]),
        )
    return Sensitivity(
        rig=j["rig"], lockstep=bool(j["lockstep"]), target_zone=j.get("target_zone"), axes=axes, raw=j
    )
