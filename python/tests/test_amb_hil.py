"""The package against the real amb-hil on its in-process ``loopback`` interface (no CAN
needed): start, stop with SIGTERM, the readers against the emulator's own figures, the
asserts, the errors, and the pytest fixture's clean-up. ``AMB_HIL_BIN`` names the binary
(``hil/test`` sets it to the one cargo built)."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import amb_hil
from amb_hil import Emulator, EmulatorError

REPO = Path(__file__).resolve().parents[2]
RIG = REPO / "hil" / "rsm.toml"


def test_a_timed_run_gives_its_summary_and_telemetry(tmp_path):
    run = Emulator(RIG, log_dir=tmp_path, iface="loopback", lockstep=False, duration_s=0.1).start().wait(120)
    s = run.summary
    assert run.exit_code == 0
    assert (s.rig, s.iface, s.lockstep, s.ended_by) == ("rsm", "loopback", False, "duration")
    assert s.steps == round(0.1 * s.rate_hz)
    t = run.telemetry
    assert len(t) == s.steps
    assert t.unit("sensor_upper_x") == "m" and t.unit("current_lower_y") == "A"
    assert t.sensors == ["lower", "upper"]
    assert np.all(np.diff(t.time) > 0)
    # The reader's peak radius is the emulator's own, from the same readings.
    for sensor, peak in s.peak_displacement_m.items():
        assert run.peak_displacement(sensor) == pytest.approx(peak, rel=1e-9, abs=1e-12)
    assert s.zones == {"lower": "A", "upper": "A"}
    assert s.clearance_m == pytest.approx(250e-6)
    # At rest, no controller, 0.1 s: the start-up grace (2 s) has not run out.
    run.expect_no_trip().expect_count("overruns", 10**9)
    with pytest.raises(AssertionError, match=r"upper peak radius: measured .* µm, limit 0.00 µm"):
        run.expect_peak_displacement("upper", 1e-12)
    with pytest.raises(ValueError, match="not a counter"):
        run.expect_count("overrun", 0)
    with pytest.raises(KeyError, match="no column `sensor_middle_x`"):
        run.column("sensor_middle_x")


def test_sigterm_ends_an_open_run_with_its_summary(tmp_path):
    e = Emulator(RIG, log_dir=tmp_path, iface="loopback", lockstep=False).start()
    amb_hil.emulator.wait_until(lambda: (tmp_path / "telemetry.csv").exists(), 60, "telemetry.csv")
    run = e.stop(timeout=60)
    assert run.exit_code == 0, run.log.read_text()
    assert run.summary.ended_by == "stopped"
    assert run.summary.steps > 0
    assert not e.running


def test_a_bad_rig_is_an_error_with_the_emulators_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rotor]\norientation = \"sideways\"\n")
    e = Emulator(bad, log_dir=tmp_path / "out", iface="loopback", lockstep=False, duration_s=0.1).start()
    with pytest.raises(EmulatorError, match=r"exited with status 2 and wrote no summary(.|\n)*bad.toml"):
        e.wait(60)


def test_no_binary_is_an_error(monkeypatch, tmp_path):
    monkeypatch.setenv("AMB_HIL_BIN", str(tmp_path / "nothing"))
    with pytest.raises(EmulatorError, match="not an executable amb-hil"):
        amb_hil.find_binary()


def test_the_sensitivity_reader_agrees_with_the_report(tmp_path):
    out = tmp_path / "sens"
    subprocess.run(
        [amb_hil.find_binary(), "-q", "commission", "sensitivity", "--rig", str(RIG), "--iface", "loopback",
         "--lockstep", "--axes", "lower.x", "--band", "10-500", "--lines", "12", "--target", "D", "--out", str(out)],
        check=True,
    )
    sens = amb_hil.read_sensitivity(out)
    a = sens["lower.x"]
    assert sens.target_zone == "D" and a.meets_target is True
    good = a.coherence >= 0.9
    assert good.any()
    assert a.peak == pytest.approx(np.abs(a.gs[good]).max(), rel=1e-6)
    assert a.peak_hz == pytest.approx(a.frequency_hz[good][np.argmax(np.abs(a.gs[good]))])
    assert a.zone == ("A" if a.peak < 3 else "B" if a.peak < 4 else "C" if a.peak < 5 else "D")


def test_the_fixture_stops_what_a_test_left_running(pytester):
    pytester.makepyfile(
        f"""
        import os
        def test_leaves_a_run(amb_hil):
            e = amb_hil.start({str(RIG)!r}, lockstep=False)
            open(os.environ["PID_FILE"], "w").write(str(e.pid))
            assert e.running
        """
    )
    pid_file = pytester.path / "pid"
    os.environ["PID_FILE"] = str(pid_file)
    try:
        r = pytester.runpytest_subprocess("--amb-hil-iface", "loopback")
    finally:
        del os.environ["PID_FILE"]
    r.assert_outcomes(passed=1)
    pid = int(pid_file.read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_a_missing_interface_skips_and_fails_under_ci(pytester):
    pytester.makepyfile("def test_bus(amb_hil):\n    pass\n")
    old = os.environ.pop("CI", None)
    r = pytester.runpytest_subprocess("--amb-hil-iface", "nocan7")
    r.assert_outcomes(skipped=1)
    os.environ["CI"] = "true"
    try:
        r = pytester.runpytest_subprocess("--amb-hil-iface", "nocan7")
    finally:
        if old is None:
            del os.environ["CI"]
        else:
            os.environ["CI"] = old
    r.assert_outcomes(errors=1)
