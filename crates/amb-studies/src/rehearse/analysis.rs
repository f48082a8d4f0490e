//! The rehearsal's reading of a run: per fault its baseline, band, peaks, contacts, trips and
//! recovery (see the parent module's criteria), and the counts of what the run handled.

use std::collections::BTreeMap;

use amb_emu::runtime::sim_controller::PeerStats;
use amb_emu::runtime::Summary;

use super::*;

/// Peak |x| of column `c` over the rows `rows`.
fn peak(c: &[f64], rows: std::ops::Range<usize>) -> f64 {
    c[rows].iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// One activation: fault index, start step, start s, end (step, s) if it ended.
type Activation = (usize, u64, f64, Option<(u64, f64)>);

/// The per-fault analysis of one run from its summary and telemetry.
pub fn analyse(s: &Summary, names: &[String], cols: &[Vec<f64>]) -> Vec<FaultOutcome> {
    let col = |n: &str| names.iter().position(|h| h == n).map(|i| &cols[i][..]);
    let (Some(time), Some(touch)) = (col("time"), col("touchdown")) else {
        return vec![];
    };
    let sensors: Vec<&[f64]> = names
        .iter()
        .zip(cols)
        .filter(|(n, _)| n.starts_with("sensor_"))
        .map(|(_, c)| &c[..])
        .collect();
    let commands: Vec<&[f64]> = names
        .iter()
        .zip(cols)
        .filter(|(n, _)| n.starts_with("command_"))
        .map(|(_, c)| &c[..])
        .collect();
    let n = time.len();
    // First row at or after time t.
    let row = |t: f64| time.partition_point(|&x| x < t - 1e-12);
    let end_t = time.last().copied().unwrap_or(0.0);
    let acts = activations(s);
    let rate = s.rate_hz;
    let mut out = Vec::new();
    for (k, &(fi, start_step, start_s, end)) in acts.iter().enumerate() {
        let spec = &s.faults.faults[fi];
        let end_s = end.map(|e| e.1);
        // The fault's effect window ends at the next activation after its end (or its start,
        // for a fault without an end), else at the run's end.
        let after_from = end_s.unwrap_or(start_s);
        let next_s = acts[k + 1..]
            .iter()
            .map(|a| a.2)
            .find(|&t| t >= after_from)
            .unwrap_or(end_t + 1.0 / rate);
        let (b0, r0) = (row(start_s - BASELINE_S), row(start_s));
        let r_end = end_s.map_or(n, row);
        let r_next = row(next_s);
        let baseline: Vec<f64> = sensors.iter().map(|c| peak(c, b0..r0)).collect();
        let cap = s
            .clearance_m
            .map_or(f64::INFINITY, |c| BAND_CAP_FRACTION * c);
        let band: Vec<f64> = baseline
            .iter()
            .map(|b| (BAND_FACTOR * b).max(BAND_FLOOR_M).min(cap))
            .collect();
        let during: Vec<f64> = sensors
            .iter()
            .map(|c| peak(c, r0..r_end.max(r0 + 1).min(n)))
            .collect();
        let after_rows = r_end.min(r_next)..r_next;
        let after: Option<Vec<f64>> = (end_s.is_some() && !after_rows.is_empty()).then(|| {
            sensors
                .iter()
                .map(|c| peak(c, after_rows.clone()))
                .collect()
        });
        let cmd = |rows: std::ops::Range<usize>| {
            commands
                .iter()
                .map(|c| peak(c, rows.clone()))
                .fold(0.0, f64::max)
        };
        let contacts = (r0..r_next)
            .filter(|&i| {
                let now = touch[i] as u32;
                let before = if i == 0 { 0 } else { touch[i - 1] as u32 };
                now & !before != 0
            })
            .count() as u64;
        let next_step = (next_s * rate).round() as u64;
        let trips = trips_in(s, start_step..next_step);
        // A band below the state before the fault (a reading beyond the cap already) cannot
        // be come back into: the recovery is not judged.
        let judged = baseline.iter().zip(&band).all(|(b0, b)| b0 <= b);
        // Recovered at the first row from which every reading stays in its band to r_next.
        let recovered_row = end_s.filter(|_| judged).and_then(|_| {
            let in_band = |i: usize| sensors.iter().zip(&band).all(|(c, b)| c[i].abs() <= *b);
            let mut first = r_next;
            while first > r_end && in_band(first - 1) {
                first -= 1;
            }
            (first < r_next).then_some(first)
        });
        let recovered_after_s = recovered_row
            .zip(end_s)
            .map(|(r, e)| (time[r] - e).max(0.0));
        let trip_words = trip_words(&trips);
        let recovery = Recovery {
            ended: end_s.is_some(),
            judged,
            recovered_after_s,
            stayed_in_band: during.iter().zip(&band).all(|(d, b)| d <= b),
            next_starts_at_end: r_next <= r_end,
            baseline_peak_m: baseline.iter().fold(0.0f64, |m, b| m.max(*b)),
        }
        .words();
        let contact_words = match contacts {
            0 => String::new(),
            n => format!("{}; ", crate::words::count(n, "touchdown contact onset")),
        };
        let outcome = if trip_words.is_empty() {
            format!("{contact_words}{recovery}")
        } else {
            format!("{trip_words}; {contact_words}{recovery}")
        };
        out.push(FaultOutcome {
            name: spec.name.clone(),
            kind: spec.kind.clone(),
            target: spec.target.clone(),
            start_step,
            start_s,
            end_step: end.map(|e| e.0),
            end_s,
            frames_affected: spec.frames_affected,
            frames_ignored: spec.frames_ignored,
            peak_command_baseline_a: cmd(b0..r0),
            peak_command_during_a: cmd(r0..r_end.max(r0 + 1).min(n)),
            baseline_peak_m: baseline,
            band_m: band,
            peak_during_m: during,
            peak_after_m: after,
            contacts,
            trips,
            recovered_after_s,
            judged,
            outcome,
        });
    }
    out
}

/// Each fault's activations in order of start: (fault index, start step, start time s, the
/// step and time of the next end event of the same fault).
fn activations(s: &Summary) -> Vec<Activation> {
    let ev = &s.faults.events;
    let mut acts: Vec<Activation> = ev
        .iter()
        .enumerate()
        .filter(|(_, e)| e.active)
        .map(|(k, e)| {
            let end = ev[k + 1..]
                .iter()
                .find(|x| x.fault == e.fault && !x.active)
                .map(|x| (x.step, x.time_s));
            (e.fault, e.step, e.time_s, end)
        })
        .collect();
    acts.sort_by_key(|a| a.1);
    acts
}

/// The supervisor's trips whose step lies in `steps`.
fn trips_in(s: &Summary, steps: std::ops::Range<u64>) -> Vec<TripOutcome> {
    s.supervision
        .trips
        .iter()
        .filter(|t| steps.contains(&t.step))
        .map(|t| TripOutcome {
            cause: serde_json::to_value(t.cause)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default(),
            time_s: t.time_s,
            released_s: t.released_step.map(|r| r as f64 / s.rate_hz),
            safe_s: t.safe_s,
        })
        .collect()
}

/// "tripped (cause) at t s, released at … / not released", joined by "; ".
fn trip_words(trips: &[TripOutcome]) -> String {
    trips
        .iter()
        .map(|t| {
            format!(
                "tripped ({}) at {:.3} s, {}",
                t.cause,
                t.time_s,
                t.released_s.map_or("not released".to_string(), |r| format!(
                    "released at {r:.3} s ({:.3} s safe)",
                    t.safe_s
                ))
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// What the readings after a fault say of its recovery.
struct Recovery {
    /// The fault ended before the run did.
    ended: bool,
    /// The band was above the state before the fault (see `analyse`).
    judged: bool,
    /// From the fault's end until every reading stayed in its band, s.
    recovered_after_s: Option<f64>,
    /// No reading left its band while the fault was active.
    stayed_in_band: bool,
    /// The next fault starts at this one's end: no window after it.
    next_starts_at_end: bool,
    /// The largest reading before the fault, m.
    baseline_peak_m: f64,
}

impl Recovery {
    fn words(&self) -> String {
        match (self.ended, self.recovered_after_s) {
            (false, _) => "active to the end (no recovery to judge)".to_string(),
            (true, _) if !self.judged => format!(
                "not judged: the rotor was beyond {BAND_CAP_FRACTION}·C_min before the fault \
                 (peak {:.1} µm)",
                self.baseline_peak_m * 1e6
            ),
            (true, Some(t)) if t == 0.0 && self.stayed_in_band => {
                "stayed within the band".to_string()
            }
            (true, Some(t)) => format!("recovered {:.1} ms after the end", t * 1e3),
            (true, None) if self.next_starts_at_end => {
                "not judged (the next fault starts at its end)".to_string()
            }
            (true, None) => "not recovered".to_string(),
        }
    }
}

/// The event counts of one run, by name.
pub fn events_of(s: &Summary, peer: &PeerStats) -> BTreeMap<String, u64> {
    let rx = &s.rx;
    let st = &s.supervision.statuses;
    let mut m: BTreeMap<String, u64> = [
        ("rx.accepted", rx.accepted),
        ("rx.unknown_ids", rx.unknown_ids),
        ("rx.wrong_kind", rx.wrong_kind),
        ("rx.wrong_length", rx.wrong_length),
        ("rx.bad_crc", rx.bad_crc),
        ("rx.counter_gaps", rx.counter_gaps),
        ("rx.frames_missed", rx.frames_missed),
        ("rx.counter_duplicates", rx.counter_duplicates),
        ("rx.kernel_drops", rx.kernel_drops),
        ("rx.ignored", rx.ignored),
        ("e2e.ok", st.ok),
        ("e2e.ok_some_lost", st.ok_some_lost),
        ("e2e.repeated", st.repeated),
        ("e2e.wrong_sequence", st.wrong_sequence),
        ("e2e.wrong_crc", st.wrong_crc),
        ("e2e.no_new_data", st.no_new_data),
        ("loop.steps", s.steps),
        ("loop.frames_in", s.frames_in),
        ("loop.frames_out", s.frames_out),
        ("loop.send_failures", s.send_failures),
        ("loop.bus_errors", s.bus_errors),
        ("loop.overruns", s.overruns),
        ("loop.lockstep_timeouts", s.lockstep_timeouts),
        ("loop.telemetry_dropped", s.telemetry_dropped),
        ("loop.traffic_dropped", s.traffic_dropped),
        ("touchdown.contacts", s.touchdown_contacts),
        ("supervision.trips", s.watchdog_trips),
        (
            "supervision.releases",
            s.supervision
                .trips
                .iter()
                .filter(|t| t.released_step.is_some())
                .count() as u64,
        ),
        ("controller.answered", peer.answered),
        ("controller.rearms", peer.rearms),
        ("controller.rejected", peer.rejected),
        ("controller.send_failures", peer.send_failures),
        (
            "faults.activations",
            s.faults.faults.iter().map(|f| f.activations).sum(),
        ),
        (
            "faults.frames_affected",
            s.faults.faults.iter().map(|f| f.frames_affected).sum(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    for t in &s.supervision.trips {
        let cause = serde_json::to_value(t.cause)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default();
        *m.entry(format!("supervision.trips.{cause}")).or_default() += 1;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use amb_emu::faults::{FaultEvent, FaultLog, FaultReport};

    /// A run of 1 s at 1 kHz with one fault from 0.4 to 0.5 s: the upper sensor reads
    /// `before` until 0.4 s, `during` while the fault is on, `after` from 0.5 s, the
    /// catchers touching while the reading is above 200 µm.
    fn reading(before: f64, during: f64, after: f64, clearance_m: f64) -> FaultOutcome {
        let n = 1000;
        let time: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let x: Vec<f64> = time
            .iter()
            .map(|&t| {
                if t < 0.4 {
                    before
                } else if t < 0.5 {
                    during
                } else {
                    after
                }
            })
            .collect();
        let touch: Vec<f64> = x.iter().map(|v| f64::from(u8::from(*v > 200e-6))).collect();
        let names: Vec<String> = ["time", "touchdown", "sensor_upper_x"]
            .map(String::from)
            .into();
        let mut s = Summary {
            rate_hz: 1000.0,
            clearance_m: Some(clearance_m),
            ..Summary::default()
        };
        s.faults = FaultLog {
            faults: vec![FaultReport {
                name: "quake".into(),
                kind: "mechanics.base".into(),
                target: String::new(),
                activations: 1,
                active_steps: 100,
                frames_affected: 0,
                frames_ignored: 0,
            }],
            events: vec![
                FaultEvent {
                    step: 400,
                    time_s: 0.4,
                    fault: 0,
                    active: true,
                },
                FaultEvent {
                    step: 500,
                    time_s: 0.5,
                    fault: 0,
                    active: false,
                },
            ],
            events_not_listed: 0,
        };
        analyse(&s, &names, &[time, touch, x]).remove(0)
    }

    /// The band never exceeds 0.5·C_min: a rotor that sits on its catchers after the fault
    /// (240 µm, C_min 250 µm) behind a baseline of 50 µm (3× would be 150 µm) is not
    /// recovered, and the outcome says its contacts; back at 100 µm it is. A rotor already
    /// beyond the cap before the fault (150 µm) is not judged.
    #[test]
    fn the_band_is_capped_below_the_clearance_and_contacts_are_said() {
        let f = reading(50e-6, 260e-6, 240e-6, 250e-6);
        assert_eq!(f.band_m, vec![0.5 * 250e-6]);
        assert_eq!(f.recovered_after_s, None);
        assert_eq!(f.contacts, 1);
        assert!(
            f.outcome
                .starts_with("1 touchdown contact onset; not recovered"),
            "{}",
            f.outcome
        );
        assert_eq!(f.peak_after_m, Some(vec![240e-6]));
        // The verdict flips with the reading: back to 100 µm, within 125 µm.
        let f = reading(50e-6, 260e-6, 100e-6, 250e-6);
        assert_eq!(f.recovered_after_s, Some(0.0));
        assert!(
            f.outcome
                .starts_with("1 touchdown contact onset; recovered"),
            "{}",
            f.outcome
        );
        // Beyond the cap before the fault: not judged, whatever comes after.
        let f = reading(150e-6, 260e-6, 100e-6, 250e-6);
        assert!(!f.judged && f.recovered_after_s.is_none());
        assert!(
            f.outcome
                .contains("not judged: the rotor was beyond 0.5·C_min"),
            "{}",
            f.outcome
        );
        // Without contacts and within the band throughout: "stayed within the band".
        let f = reading(10e-6, 25e-6, 10e-6, 250e-6);
        assert!((f.band_m[0] - 30e-6).abs() < 1e-12, "{:?}", f.band_m);
        assert_eq!(f.outcome, "stayed within the band");
    }
}
