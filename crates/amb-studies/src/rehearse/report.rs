//! The rehearsal's `report.md` and the soak's summary lines.

use std::fmt::Write as _;

use super::*;

fn um(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{:.1}", x * 1e6))
        .collect::<Vec<_>>()
        .join(" / ")
}

/// The table of the scenarios of the last round: steps, rows lost, timeouts, overruns, trips,
/// contacts, re-arms, result.
fn scenario_table(r: &Report) -> String {
    let mut m = String::from(
        "| scenario | steps | rows lost | lock-step timeouts | overruns | trips | contacts | \
         controller re-arms | result |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for x in &r.last_round {
        let _ = writeln!(
            m,
            "| {} | {}/{} | {} | {} | {} | {} | {} | {} | {} |",
            x.scenario,
            x.steps,
            x.steps_expected,
            x.rows_lost,
            x.events.get("loop.lockstep_timeouts").copied().unwrap_or(0),
            x.events.get("loop.overruns").copied().unwrap_or(0),
            x.trips,
            x.touchdown_contacts,
            x.controller_rearms,
            x.error.as_deref().unwrap_or("completed")
        );
    }
    m
}

/// The table of `faults`: per fault its window, frames, peaks and band (µm), command peaks,
/// contacts and outcome.
fn fault_table<'a>(faults: impl IntoIterator<Item = &'a FaultOutcome>) -> String {
    let mut m = String::from(
        "| fault | kind → target | from … to, s | frames | baseline | band | peak during | \
         peak after | command peak, A (before → during) | contact onsets | outcome |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for f in faults {
        let _ = writeln!(
            m,
            "| {} | {} → {} | {:.3} … {} | {} | {} | {} | {} | {} | {:.2} → {:.2} | {} | {} |",
            f.name,
            f.kind,
            if f.target.is_empty() {
                "—"
            } else {
                &f.target
            },
            f.start_s,
            f.end_s.map_or("end".to_string(), |e| format!("{e:.3}")),
            f.frames_affected + f.frames_ignored,
            um(&f.baseline_peak_m),
            um(&f.band_m),
            um(&f.peak_during_m),
            f.peak_after_m.as_deref().map_or("—".to_string(), um),
            f.peak_command_baseline_a,
            f.peak_command_during_a,
            f.contacts,
            f.outcome
        );
    }
    m
}

/// The README's excerpt of a rehearsal (between its `rehearsal-excerpt` markers): the scenario
/// table and every fault of the last round in one table. `tests/lockstep_repeats.rs` compares
/// it with the README (the rehearsal over the loopback repeats bit for bit) and rewrites it
/// with `AMB_HIL_BLESS=1` (`hil/readme-figures`).
pub fn excerpt(r: &Report) -> String {
    format!(
        "{}\n{}",
        scenario_table(r),
        fault_table(r.last_round.iter().flat_map(|x| &x.faults))
    )
}

/// `report.md`.
pub fn markdown(r: &Report) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# Commissioning rehearsal\n");
    let _ = writeln!(
        m,
        "Rig `{}` over `{}`, {} at {} Hz, against the simulated controller. {} run(s) in {} \
         round(s), {:.1} s wall: **{} did not complete, {} telemetry rows lost**.\n",
        r.rig, r.iface, r.pacing, r.rate_hz, r.runs, r.rounds, r.wall_s, r.crashed, r.rows_lost
    );
    let _ = writeln!(m, "Criteria. {}\n", r.criteria);
    m += &scenario_table(r);
    if r.last_round.iter().any(|x| !x.expectations.is_empty()) {
        let _ = writeln!(
            m,
            "\n## Expectations\n\nWhat each scenario states the controller must achieve \
             (`[[expect]]`), measured against its limit.\n\n\
             | scenario | expectation | measured | limit | result |\n| --- | --- | --- | --- | --- |"
        );
        for x in &r.last_round {
            for c in &x.expectations {
                let _ = writeln!(
                    m,
                    "| {} | {} | {} | {} | {} |",
                    x.scenario,
                    c.name,
                    c.measured,
                    c.limit,
                    if c.passed { "pass" } else { "**FAIL**" }
                );
            }
        }
    }
    for x in &r.last_round {
        let _ = writeln!(m, "\n## {} — {}\n", x.scenario, x.description);
        let _ = writeln!(
            m,
            "`{}`; files in `{}`. {} steps in {:.1} s wall; controller answered {} frames, \
             re-armed {} times, rejected {}.\n",
            x.file,
            x.dir,
            x.steps,
            x.wall_s,
            x.controller_answered,
            x.controller_rearms,
            x.controller_rejected
        );
        if let Some(s) = &x.summary {
            let _ = writeln!(
                m,
                "Supervision: state at the end {}, {} trip(s), {:.3} s in the safe state; \
                 E2E statuses ok {} / some lost {} / repeated {} / wrong sequence {} / \
                 wrong CRC {} / no new data {}. Received: {} accepted, {} bad CRC, {} wrong \
                 kind, {} wrong length, {} unknown, {} ignored, {} kernel drops.\n",
                s.supervision
                    .state_end
                    .and_then(|v| serde_json::to_value(v).ok())
                    .and_then(|v| v.as_str().map(str::to_owned))
                    .unwrap_or_else(|| "-".into()),
                s.supervision.trips.len(),
                s.supervision.safe_s,
                s.supervision.statuses.ok,
                s.supervision.statuses.ok_some_lost,
                s.supervision.statuses.repeated,
                s.supervision.statuses.wrong_sequence,
                s.supervision.statuses.wrong_crc,
                s.supervision.statuses.no_new_data,
                s.rx.accepted,
                s.rx.bad_crc,
                s.rx.wrong_kind,
                s.rx.wrong_length,
                s.rx.unknown_ids,
                s.rx.ignored,
                s.rx.kernel_drops
            );
        }
        if x.faults.is_empty() {
            let _ = writeln!(m, "No fault was injected.");
            continue;
        }
        let _ = writeln!(
            m,
            "Peaks and bands in µm, readings {}.\n",
            x.readings.join(" / ")
        );
        m += &fault_table(&x.faults);
    }
    let _ = writeln!(m, "\n## Totals over all runs\n");
    for (k, v) in &r.totals {
        let _ = writeln!(m, "* {k}: {v}");
    }
    let _ = writeln!(m, "\nWorst per run:\n");
    for (k, v) in &r.worst {
        let _ = writeln!(m, "* {k}: {v:.1}");
    }
    m
}

/// The lines printed at the end: runs, crashes, lost rows, every count.
pub fn soak_lines(r: &Report) -> String {
    let mut s = format!(
        "runs: {} in {} round(s), {:.1} s wall, {} at {} Hz over {}\ncrashes: {}\nlost \
         telemetry rows: {}\n",
        r.runs, r.rounds, r.wall_s, r.pacing, r.rate_hz, r.iface, r.crashed, r.rows_lost
    );
    for (k, v) in &r.totals {
        let _ = writeln!(s, "{k}: {v}");
    }
    for (k, v) in &r.worst {
        let _ = writeln!(s, "worst {k}: {v:.1}");
    }
    s.pop();
    s
}
