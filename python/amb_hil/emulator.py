"""Starting and stopping ``amb-hil`` processes: the emulator (``amb-hil run``) and the
simulated controller (``amb-hil controller``), or any controller binary, each with its log in
a folder; and :class:`Run`, what a finished emulator run left, with its expectations as
asserts.

A test's assertions read the files the emulator wrote (``summary.json``, ``telemetry.csv``),
never its log lines: those are for people.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path
from typing import List, Optional, Sequence, Union

import numpy as np

from .results import E2E_STATUSES, Summary, Telemetry, read_summary, read_telemetry

PathLike = Union[str, Path]

BINARY_ENV = "AMB_HIL_BIN"


class EmulatorError(RuntimeError):
    """amb-hil did not start, did not end in time, or left no summary."""


def find_binary(binary: Optional[PathLike] = None) -> str:
    """The amb-hil executable: ``binary``, else ``$AMB_HIL_BIN``, else ``amb-hil`` on PATH."""
    for candidate in (binary, os.environ.get(BINARY_ENV)):
        if candidate:
            p = Path(candidate)
            if not (p.is_file() and os.access(p, os.X_OK)):
                raise EmulatorError(f"{p}: not an executable amb-hil")
            return str(p)
    found = shutil.which("amb-hil")
    if found is None:
        raise EmulatorError(f"amb-hil is not on PATH; set {BINARY_ENV} or pass binary=")
    return found


def _tail(path: Path, lines: int = 20) -> str:
    try:
        return "\n".join(path.read_text(encoding="utf-8", errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


class Process:
    """A child process with its stdout and stderr in ``log``; stopped with SIGTERM (then
    SIGKILL after ``timeout``) by :meth:`stop`."""

    def __init__(self, argv: Sequence[str], log: Path, cwd: Optional[PathLike] = None):
        self.argv = [str(a) for a in argv]
        self.log = log
        self.cwd = cwd
        self._proc: Optional[subprocess.Popen] = None

    def start(self) -> "Process":
        if self._proc is not None:
            raise EmulatorError(f"{self.argv[0]}: already started")
        self.log.parent.mkdir(parents=True, exist_ok=True)
        with open(self.log, "wb") as out:
            try:
                self._proc = subprocess.Popen(
                    self.argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT, cwd=self.cwd
                )
            except OSError as e:
                raise EmulatorError(f"cannot start {self.argv[0]}: {e}") from e
        return self

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    @property
    def pid(self) -> int:
        return self._started().pid

    def _started(self) -> subprocess.Popen:
        if self._proc is None:
            raise EmulatorError(f"{self.argv[0]}: not started")
        return self._proc

    def _wait_or_kill(self, timeout: Optional[float], why: str) -> int:
        """The exit status within ``timeout`` s; else SIGKILL and :class:`EmulatorError`
        saying ``why`` with the log's tail."""
        proc = self._started()
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise EmulatorError(f"{why}; killed (log {self.log}):\n{_tail(self.log)}") from None

    def wait(self, timeout: Optional[float] = None) -> int:
        """Waits for the process to end by itself; its exit status. A process still running
        after ``timeout`` s is killed and the wait raises :class:`EmulatorError`."""
        return self._wait_or_kill(timeout, f"{' '.join(self.argv[:3])} …: still running after {timeout} s")

    def stop(self, timeout: float = 30.0) -> int:
        """SIGTERM, then the exit status (SIGKILL if it has not ended after ``timeout`` s)."""
        if self._started().poll() is None:
            self._started().send_signal(signal.SIGTERM)
        return self._wait_or_kill(timeout, f"{self.argv[0]}: did not end within {timeout} s of SIGTERM")

    def kill(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()


class Controller(Process):
    """``amb-hil controller``: the simulated AMB controller (the DBC's reference client) on a
    CAN interface."""

    def __init__(
        self,
        rig: PathLike,
        *,
        iface: str = "vcan0",
        log_dir: PathLike,
        lift_off: bool = False,
        args: Sequence[str] = (),
        binary: Optional[PathLike] = None,
        cwd: Optional[PathLike] = None,
    ):
        argv: List[str] = [find_binary(binary), "controller", "--rig", str(rig), "--iface", iface]
        if lift_off:
            argv.append("--lift-off")
        argv += list(args)
        super().__init__(argv, Path(log_dir) / "controller.log", cwd)


class Emulator(Process):
    """``amb-hil run``: the emulator on ``iface`` (``vcan0``, ``can0``, or ``loopback``: in
    this process, no controller), logging into ``log_dir`` (``telemetry.csv``,
    ``traffic.log``, ``summary.json``, ``emulator.log``).

    ``lockstep`` (default): virtual time, each step waits for the controller's answer to its
    own frame, so the run repeats bit for bit. ``scenario``: a scenario file (its duration
    ends the run; without one the run goes on until :meth:`stop`, or for ``duration_s``).
    """

    def __init__(
        self,
        rig: PathLike,
        *,
        log_dir: PathLike,
        scenario: Optional[PathLike] = None,
        iface: str = "vcan0",
        lockstep: bool = True,
        duration_s: Optional[float] = None,
        args: Sequence[str] = (),
        binary: Optional[PathLike] = None,
        cwd: Optional[PathLike] = None,
    ):
        self.log_dir = Path(log_dir)
        argv: List[str] = [find_binary(binary), "--log-format", "json", "run", "--rig", str(rig), "--iface", iface]
        if lockstep:
            argv.append("--lockstep")
        if scenario is not None:
            argv += ["--scenario", str(scenario)]
        if duration_s is not None:
            argv += ["--duration", repr(float(duration_s))]
        argv += ["--log", str(self.log_dir), "--summary", str(self.log_dir / "summary.json")]
        argv += list(args)
        super().__init__(argv, self.log_dir / "emulator.log", cwd)

    def start(self) -> "Emulator":
        self.log_dir.mkdir(parents=True, exist_ok=True)
        stale = self.log_dir / "summary.json"
        if stale.exists():
            stale.unlink()
        super().start()
        return self

    def wait(self, timeout: Optional[float] = 600.0) -> "Run":  # type: ignore[override]
        """Waits for the run to end by itself (its scenario's or ``duration_s``'s end)."""
        return self._run(super().wait(timeout))

    def stop(self, timeout: float = 30.0) -> "Run":  # type: ignore[override]
        """Ends the run with SIGTERM (the loop ends at its next period and the emulator writes
        its summary, ``ended_by`` = ``stopped``) and returns it."""
        return self._run(super().stop(timeout))

    def __enter__(self) -> "Emulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.kill()

    def _run(self, code: int) -> "Run":
        path = self.log_dir / "summary.json"
        if not path.exists():
            raise EmulatorError(
                f"amb-hil run exited with status {code} and wrote no summary "
                f"(log {self.log}):\n{_tail(self.log)}"
            )
        return Run(code, self.log_dir, read_summary(path), self.log)


def _window_text(from_s: float, to_s: Optional[float]) -> str:
    if from_s == 0.0 and to_s is None:
        return "the whole run"
    if to_s is None:
        return f"from {from_s} s"
    return f"{from_s} … {to_s} s"


class Run:
    """A finished emulator run: its exit status, summary, telemetry and log, with the
    expectations of a test as asserts. Each ``expect_*`` raises ``AssertionError`` saying
    "measured X, limit Y", as the emulator's own ``[[expect]]`` checks do."""

    def __init__(self, exit_code: int, log_dir: Path, summary: Summary, log: Path):
        self.exit_code = exit_code
        self.log_dir = log_dir
        self.summary = summary
        self.log = log
        self._telemetry: Optional[Telemetry] = None

    def __repr__(self) -> str:
        s = self.summary
        return f"Run(exit {self.exit_code}, {s.steps} steps on {s.iface}, {len(s.trips)} trips, {self.log_dir})"

    @property
    def telemetry(self) -> Telemetry:
        """``telemetry.csv``, read once."""
        if self._telemetry is None:
            self._telemetry = read_telemetry(self.log_dir / "telemetry.csv")
        return self._telemetry

    # --- figures -------------------------------------------------------------------------

    def peak_displacement(self, sensor: str, from_s: float = 0.0, to_s: Optional[float] = None) -> float:
        """The largest radius √(x² + y²) read at ``sensor`` in the window, m."""
        t = self.telemetry
        r = t.radius(sensor)[t.window(from_s, to_s)]
        return float(r.max()) if r.size else 0.0

    def contact_onsets(self, from_s: float = 0.0, to_s: Optional[float] = None) -> int:
        """Touchdown contact onsets in the window (every touchdown bearing)."""
        return self.telemetry.contact_onsets(from_s, to_s)

    def trips_in(self, from_s: float = 0.0, to_s: Optional[float] = None):
        return [t for t in self.summary.trips if t.time_s >= from_s and (to_s is None or t.time_s <= to_s)]

    # --- expectations --------------------------------------------------------------------

    def _fail(self, what: str, measured: str, limit: str) -> None:
        raise AssertionError(f"{what}: measured {measured}, limit {limit} (log {self.log_dir})")

    def expect_success(self) -> "Run":
        """Exit status 0: the run completed and its scenario's ``[[expect]]`` tables passed."""
        if self.exit_code != 0:
            self._fail("the run", f"exit status {self.exit_code}", f"0 ({self.log})")
        return self

    def expect_no_trip(self, from_s: float = 0.0, to_s: Optional[float] = None) -> "Run":
        trips = self.trips_in(from_s, to_s)
        if trips:
            t = trips[0]
            self._fail(
                "no trip",
                f"{len(trips)} trip(s), the first {t.cause} at {t.time_s:.4f} s",
                f"no trip ({_window_text(from_s, to_s)})",
            )
        return self

    def expect_trip(
        self,
        *,
        within_s: float,
        after_s: float = 0.0,
        cause: Optional[str] = None,
        released_within_s: Optional[float] = None,
    ) -> "Run":
        """A trip (of ``cause``) no later than ``within_s`` after ``after_s``, released within
        ``released_within_s`` of it if given."""
        limit = f"a {cause + ' ' if cause else ''}trip ≤ {within_s} s after {after_s} s"
        found = [t for t in self.summary.trips if t.time_s >= after_s - 1e-9 and (cause is None or t.cause == cause)]
        if not found:
            self._fail("trip", "no such trip", limit)
        t = found[0]
        if t.time_s - after_s > within_s + 1e-9:
            self._fail("trip", f"{t.cause} trip {t.time_s - after_s:.4f} s after", limit)
        if released_within_s is not None:
            if t.released_step is None:
                self._fail("release", "not released", f"≤ {released_within_s} s after the trip")
            r = t.released_step / self.summary.rate_hz - t.time_s
            if r > released_within_s + 1e-9:
                self._fail("release", f"{r:.4f} s after the trip", f"≤ {released_within_s} s")
        return self

    def expect_peak_displacement(
        self, sensor: str, max_m: float, from_s: float = 0.0, to_s: Optional[float] = None
    ) -> "Run":
        p = self.peak_displacement(sensor, from_s, to_s)
        if not p <= max_m:
            self._fail(
                f"{sensor} peak radius",
                f"{p * 1e6:.2f} µm",
                f"{max_m * 1e6:.2f} µm ({_window_text(from_s, to_s)})",
            )
        return self

    def expect_no_contact(self, from_s: float = 0.0, to_s: Optional[float] = None) -> "Run":
        n = self.contact_onsets(from_s, to_s)
        if n:
            self._fail("touchdown contacts", f"{n} onsets", f"0 ({_window_text(from_s, to_s)})")
        return self

    def expect_repeatable(self) -> "Run":
        s = self.summary
        if not s.repeatable:
            self._fail(
                "a repeatable run",
                f"lockstep {s.lockstep}, {s.lockstep_timeouts} lock-step timeouts",
                "lock-step with no timeout",
            )
        return self

    def expect_clean_rx(self) -> "Run":
        """Every receive counter but ``accepted`` (and ``ignored``) zero: no bad kind, length
        or CRC, no counter gap, missed or duplicate frame, no command beyond the amplifier's
        range (:attr:`Summary.rx_anomalies`)."""
        bad = self.summary.rx_anomalies
        if bad:
            self._fail("receive counters", ", ".join(f"{k} {v}" for k, v in bad.items()), "0 but accepted")
        return self

    def expect_count(self, counter: str, max: int) -> "Run":
        """At most ``max`` of ``overruns``, ``kernel_drops``, ``lockstep_timeouts`` or
        ``e2e.<status>``."""
        s = self.summary
        if counter == "overruns":
            n = s.overruns
        elif counter == "kernel_drops":
            n = s.rx.get("kernel_drops", 0)
        elif counter == "lockstep_timeouts":
            n = s.lockstep_timeouts
        elif counter.startswith("e2e.") and counter[4:] in E2E_STATUSES:
            n = s.e2e.get(counter[4:], 0)
        else:
            raise ValueError(
                f"`{counter}` is not a counter (overruns, kernel_drops, lockstep_timeouts, "
                f"e2e.{'|'.join(E2E_STATUSES)})"
            )
        if n > max:
            self._fail(counter, str(n), f"≤ {max}")
        return self

    def column(self, name: str) -> np.ndarray:
        """A telemetry column, e.g. ``run.column("current_upper_x")`` (A)."""
        return self.telemetry[name]


def wait_until(predicate, timeout: float, what: str, interval: float = 0.05) -> None:
    """Polls ``predicate`` until true; :class:`EmulatorError` naming ``what`` after
    ``timeout`` s."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise EmulatorError(f"{what}: not within {timeout} s")
        time.sleep(interval)
