"""The C reference client (examples/c-client, written from docs/interface.md alone) against
the emulator over the CAN interface, in lock-step: what a CI job for controller firmware
would assert. Run with ``pytest examples/pytest`` where vcan0 exists (``hil/vcan-test --
pytest examples/pytest`` elsewhere)."""

from conftest import RIG, lift_off_scenario


def test_the_c_client_lifts_off_and_holds_the_rotor(amb_hil, c_client, tmp_path):
    client = amb_hil.process([c_client, amb_hil.iface, "--idle-exit-s", "20"], name="c-client")
    run = amb_hil.start(RIG, scenario=lift_off_scenario(tmp_path / "lift-off.toml", 1.2)).wait(timeout=600)
    assert client.stop() == 0, client.log.read_text()

    run.expect_success().expect_no_trip().expect_clean_rx().expect_repeatable()
    assert run.summary.state_end == "armed"
    # Levitating, centred within ±20 µm over the last half second, off the touchdown bearings.
    for sensor in run.telemetry.sensors:
        run.expect_peak_displacement(sensor, max_m=20e-6, from_s=0.7)
    run.expect_no_contact(from_s=0.7)
    # The bias it commanded reached the rig's nominal 3 A.
    assert abs(run.column("bias_upper")[-1] - 3.0) < 1e-9
