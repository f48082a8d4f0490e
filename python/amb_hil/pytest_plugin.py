"""The pytest plugin of amb_hil (registered on install through the ``pytest11`` entry point).

Fixtures:

* ``amb_hil`` — a :class:`Bench` for the test: ``amb_hil.start(rig, scenario=..., ...)``
  starts an emulator (lock-step by default) on the test's interface with its log in the
  test's ``tmp_path``; ``amb_hil.controller(rig, lift_off=True)`` the simulated controller;
  ``amb_hil.process([...])`` any controller binary (your firmware's host build). Whatever is
  still running when the test ends is stopped (SIGTERM, then SIGKILL).
* ``amb_hil_iface`` — the CAN interface: ``--amb-hil-iface``, else ``$AMB_HIL_VCAN_IFACE``,
  else ``vcan0``. A test on an interface that does not exist is skipped, and fails under
  ``CI=true`` (a CI job that lost its bus must not pass by skipping).

Options: ``--amb-hil-bin PATH`` (else ``$AMB_HIL_BIN``, else ``amb-hil`` on PATH),
``--amb-hil-iface NAME``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional, Sequence

import pytest

from .emulator import BINARY_ENV, Controller, Emulator, Process, find_binary


def pytest_addoption(parser):
    g = parser.getgroup("amb-hil")
    g.addoption("--amb-hil-bin", default=None, help=f"the amb-hil executable (default ${BINARY_ENV}, else PATH)")
    g.addoption("--amb-hil-iface", default=None, help="CAN interface (default $AMB_HIL_VCAN_IFACE, else vcan0)")


def pytest_configure(config):
    config.addinivalue_line("markers", "amb_hil: a test that runs the amb-hil emulator")


class Bench:
    """What one test starts: emulators, controllers, processes, stopped when it ends."""

    def __init__(self, binary: str, iface: str, tmp_path: Path):
        self.binary = binary
        self.iface = iface
        self.tmp_path = tmp_path
        self._started: List[Process] = []
        self._runs = 0
        self._controllers = 0

    def _dir(self, name: str) -> Path:
        d = self.tmp_path / name
        d.mkdir(parents=True, exist_ok=True)
        return d

    def start(
        self,
        rig,
        *,
        scenario=None,
        iface: Optional[str] = None,
        lockstep: bool = True,
        duration_s: Optional[float] = None,
        args: Sequence[str] = (),
        log_dir=None,
    ) -> Emulator:
        """Starts ``amb-hil run`` for this test (log in ``tmp_path/run<N>`` by default)."""
        self._runs += 1
        e = Emulator(
            rig,
            log_dir=log_dir or self._dir(f"run{self._runs}"),
            scenario=scenario,
            iface=iface or self.iface,
            lockstep=lockstep,
            duration_s=duration_s,
            args=args,
            binary=self.binary,
        )
        self._started.append(e)
        return e.start()

    def controller(self, rig, *, iface: Optional[str] = None, lift_off: bool = False, args: Sequence[str] = ()):
        """Starts ``amb-hil controller`` (the simulated controller) for this test."""
        self._controllers += 1
        c = Controller(
            rig, iface=iface or self.iface, log_dir=self._dir(f"controller{self._controllers}"),
            lift_off=lift_off, args=args, binary=self.binary,
        )
        self._started.append(c)
        return c.start()

    def process(self, argv: Sequence[str], name: str = "process") -> Process:
        """Starts any program for this test (e.g. the controller under test), its output in
        ``tmp_path/<name>.log``."""
        p = Process(argv, self.tmp_path / f"{name}.log")
        self._started.append(p)
        return p.start()

    def close(self) -> None:
        for p in reversed(self._started):
            if p.running:
                try:
                    Process.stop(p, timeout=10.0)
                except Exception:
                    p.kill()


@pytest.fixture
def amb_hil_iface(request) -> str:
    iface = request.config.getoption("--amb-hil-iface") or os.environ.get("AMB_HIL_VCAN_IFACE") or "vcan0"
    if iface != "loopback" and not Path("/sys/class/net", iface).exists():
        msg = f"CAN interface {iface} does not exist (run the tests through hil/vcan-test)"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return iface


@pytest.fixture
def amb_hil(request, tmp_path, amb_hil_iface) -> Bench:
    bench = Bench(find_binary(request.config.getoption("--amb-hil-bin")), amb_hil_iface, tmp_path)
    yield bench
    bench.close()
