"""The simulated controller (``amb-hil controller``) through the shipped controller-loss
scenario over the CAN interface, in lock-step: the trip, the landing, the re-arm and the
lift-off, asserted from Python beside the scenario's own ``[[expect]]`` tables."""

from conftest import REPO, RIG, lift_off_scenario

SCENARIO = REPO / "hil" / "scenarios" / "faults" / "controller.toml"


def test_a_silent_controller_trips_and_is_released(amb_hil):
    amb_hil.controller(RIG, lift_off=True)
    run = amb_hil.start(RIG, scenario=SCENARIO).wait(timeout=600)

    run.expect_success()  # the scenario's own expectations
    run.expect_no_trip(to_s=1.499)
    # Silent from 1.5 s: the 20 ms watchdog plus the period that sees it, as the ICD says.
    run.expect_trip(after_s=1.5, cause="command_timeout", within_s=0.021, released_within_s=0.5)
    run.expect_repeatable().expect_count("e2e.wrong_crc", 0)
    assert len(run.summary.trips) == 1
    # Back in levitation by the end, within 50 µm of the centre over the last second.
    for sensor in run.telemetry.sensors:
        run.expect_peak_displacement(sensor, max_m=50e-6, from_s=3.0)


def test_lock_step_repeats_bit_for_bit(amb_hil, tmp_path):
    scenario = lift_off_scenario(tmp_path / "lift-off.toml", 0.6)
    runs = []
    for _ in range(2):
        c = amb_hil.controller(RIG, lift_off=True)
        runs.append(amb_hil.start(RIG, scenario=scenario).wait(timeout=600))
        c.stop()
    a, b = (r.log_dir / "telemetry.csv" for r in runs)
    assert a.read_bytes() == b.read_bytes()
