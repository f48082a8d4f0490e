//! The case study's `report.md`: for each of the paper's statements, the criterion fixed
//! before the runs, what was observed, the verdict and what the stability map says about it.

use std::fmt::Write as _;

use super::*;

/// The header: the rig, the runs, the stability map in brief and its zero-damping crossings.
pub(super) fn head(s: &Study, w: &mut String) {
    let args = s.args;
    let rig = &s.rig;
    let model = &s.model;
    let mode = s.mode;
    let f_flex = s.f_flex;
    let scenario = &s.scenario;
    let maps = &s.maps;
    let wall = s.wall;
    let runs = &s.runs;
    let scale = s.args.duration_scale;
    // Statements and criteria.
    let _ = writeln!(
        w,
        "# Case study: inner damping on the RSM rotor (paper section IV)\n\n\
         Rig `{}` ({} Hz polling, {} substeps, {}), sensor `{}`. \
         Run-up 0 → 25 Hz at {:.3} Hz/s ({:.0} s simulated) for δ = 0.05 and δ = 0.10, run in \
         parallel: {:.1} s wall for everything. First flexural mode: mode {}, {:.2} Hz on the \
         assigned stiffness; in the closed loop at 23 Hz (stability map, δ = 0.05) {}.\n",
        rig.name,
        rig.loop_rate_hz,
        rig.substeps,
        describe_amplifier(rig),
        args.sensor,
        0.1 / scale,
        scenario.duration_s,
        wall,
        mode + 1,
        f_flex,
        {
            let (b, f) = closed_loop_hz(&maps[0], mode, 23.0);
            format!("{f:.2} Hz forward and {b:.2} Hz backward")
        }
    );
    let _ = writeln!(
        w,
        "Each finding reads: criterion (fixed before the runs); observed; verdict. The \
         explanations come from the closed-loop stability map (`amb-hil stability`: the \
         linearized rotor, bearings, controller and delays in discrete time, inner damping \
         as its first-harmonic equivalent).\n"
    );
    let _ = writeln!(
        w,
        "| run | steps | wall [s] | real-time factor | contacts | fault |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|---|");
    for (r, d) in runs.iter().zip(DELTAS) {
        let s = &r.summary;
        let _ = writeln!(
            w,
            "| run-up δ = {d:.2} | {} | {:.2} | {:.0}× | {} | {} |",
            s.steps,
            s.wall_s,
            s.real_time_factor,
            s.contact_events,
            s.fault.map_or("–".to_string(), |f| f.to_string())
        );
    }
    let _ = writeln!(
        w,
        "\nFigures 2–5 are windows of the run-up telemetry, not separate constant-speed runs: \
         1 s traces centred on the time the ramp passes 10 and 22 Hz, the last second of the \
         ramp for 25 Hz, and a 4 s window centred on 23 Hz for the spectrum.\n"
    );
    // The map in brief: the paper's five modes at a few speeds, both δ.
    let _ = writeln!(
        w,
        "### The closed-loop stability map\n\n\
         Frequency, damping ratio ζ and log decrement Λ of the paper's five modes (forward \
         whirl; backward in `case_study.json`), δ = 0.05 / δ = 0.10:\n"
    );
    let _ = writeln!(
        w,
        "| mode | speed | δ = 0.05 | δ = 0.10 |\n|---|---|---|---|"
    );
    for k in 0..model.modes().min(5) {
        for f in [0.0, 10.0, 16.0, 23.0, 25.0] {
            let _ = writeln!(
                w,
                "| {} fwd | {f} Hz | {} | {} |",
                k + 1,
                eig_text(mode_at(point_at(&maps[0], f), k, Whirl::Forward)),
                eig_text(mode_at(point_at(&maps[1], f), k, Whirl::Forward))
            );
        }
    }
    for (map, d) in maps.iter().zip(DELTAS) {
        let c = crossings(map);
        let list: Vec<String> = c
            .iter()
            .map(|c| {
                format!(
                    "mode {} {} at {:.2} Hz ({})",
                    c.mode + 1,
                    whirl_word(c.whirl),
                    c.speed_hz,
                    if c.destabilizes {
                        "unstable above"
                    } else {
                        "stable above"
                    }
                )
            })
            .collect();
        let _ = writeln!(
            w,
            "\nZero-damping crossings 0–25 Hz, δ = {d:.2}: {}.",
            if list.is_empty() {
                "none (every mode stays damped)".to_string()
            } else {
                list.join("; ")
            }
        );
    }
    let _ = writeln!(w);
}

/// (a) Below 15 Hz the displacement is nearly constant, set by the amplifiers' dead space.
pub(super) fn statement_a(
    s: &Study,
    f: &Figures,
    w: &mut String,
    verdicts: &mut Verdicts,
    quoted: &mut Quoted,
) -> Result<()> {
    let rig = &s.rig;
    let model = &s.model;
    let maps = &s.maps;
    let variants = &s.variants;
    let dead_space_a = s.dead_space_a;
    let sub_s = s.sub_s;
    let steady = &s.steady;
    let amp = &f.amp;
    let sub = |a: &[(f64, f64)]| -> Vec<f64> {
        a.iter()
            .filter(|p| p.0 > 1.0 && p.0 < 15.0)
            .map(|p| p.1)
            .collect()
    };
    // (a)
    let sub0 = sub(&amp[0]);
    let sub1 = sub(&amp[1]);
    let mut s0 = sub0.clone();
    let med0 = median(&mut s0);
    let max0 = sub0.iter().copied().fold(0.0, f64::max);
    let at_max = amp[0]
        .iter()
        .filter(|p| p.0 > 1.0 && p.0 < 15.0)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(f64::NAN, |p| p.0);
    let mut s1 = sub1.clone();
    let med1 = median(&mut s1);
    let flat = max0 <= 2.0 * med0;
    let st = |f: f64, a: usize| {
        steady
            .iter()
            .find(|s| s.speed_hz == f && s.amplifier == a)
            .map_or(f64::NAN, |s| s.peak_m)
    };
    let set_by_dz = dead_space_a > 0.0
        && SUBCRITICAL_HZ.iter().all(|&f| {
            st(f, 4) > 1.3 * st(f, RIG_AMPLIFIER) && st(f, 1) < 0.67 * st(f, RIG_AMPLIFIER)
        });
    verdicts.push(("(a) nearly constant below 15 Hz".to_string(), flat));
    verdicts.push(("(a) set by the amplifier dead space".to_string(), set_by_dz));
    let _ = writeln!(
        w,
        "## (a) Below 15 Hz the displacement is nearly constant, set by the amplifiers' dead space\n\n\
         Figure: `fig1_displacement_vs_speed.png`, `fig2_oscillations_10hz.png`.\n\n\
         * Nearly constant — criterion: over the 0.25 Hz bins of 1–15 Hz, largest ≤ 2 × median \
         (δ = 0.05); observed: median {:.2} µm, largest {:.2} µm at {:.2} Hz (δ = 0.10: median \
         {:.2} µm); verdict: **{}**.\n\
         * Set by the dead space — criterion: in constant-speed runs at every speed of the \
         table (largest radius after {:.1} s of {sub_s} s), doubling the dead space raises the \
         level by > 30 % and removing it lowers the level below 2/3; observed: the table; \
         verdict: **{}**.\n",
        med0 * UM,
        max0 * UM,
        at_max,
        med1 * UM,
        yes(flat),
        sub_s / 3.0,
        yes(set_by_dz)
    );
    let _ = writeln!(
        w,
        "| amplifier (largest / rms radius) | {} |",
        SUBCRITICAL_HZ.map(|f| format!("{f} Hz")).join(" | ")
    );
    let _ = writeln!(w, "|---|{}", "---|".repeat(SUBCRITICAL_HZ.len()));
    for (a, (label, _)) in variants.iter().enumerate() {
        let cells: Vec<String> = SUBCRITICAL_HZ
            .iter()
            .map(|&f| {
                steady
                    .iter()
                    .find(|s| s.speed_hz == f && s.amplifier == a)
                    .map_or("–".into(), |s| {
                        format!("{:.2} / {:.2} µm", s.peak_m * UM, s.rms_m * UM)
                    })
            })
            .collect();
        let _ = writeln!(w, "| {label} | {} |", cells.join(" | "));
    }
    // Explanation: the dead-space offset and the rigid-body resonances.
    let plant = rig.plant_config()?;
    quoted.subcritical_5hz_m = variants
        .iter()
        .enumerate()
        .map(|(a, (label, _))| (label.clone(), st(SUBCRITICAL_HZ[0], a)))
        .collect();
    let offsets: Vec<String> = plant
        .bearings
        .iter()
        .filter_map(|b| match (b.kind, &rig.controller) {
            (amb_core::plant::bearing::BearingKind::Amb(mg), Some(c)) => {
                let k = match c.law {
                    amb_core::control::Law::Linear {
                        stiffness_n_per_m, ..
                    } => stiffness_n_per_m.unwrap_or(b.assigned_stiffness_n_per_m),
                    amb_core::control::Law::Pid {
                        proportional_a_per_m,
                        ..
                    } => {
                        mg.current_gain_n_per_a() * proportional_a_per_m
                            - mg.position_stiffness_n_per_m()
                    }
                };
                let x = mg.current_gain_n_per_a() * dead_space_a / k;
                quoted.dead_space_offset_m.push((b.name.clone(), x));
                Some(format!("{} {:.1} µm", b.name, x * UM))
            }
            _ => None,
        })
        .collect();
    let rigid: Vec<String> = (0..model.modes())
        .filter(|&k| model.kind(k) == ModeKind::RigidBody)
        .map(|k| {
            let m = mode_at(point_at(&maps[0], 0.0), k, Whirl::Forward);
            format!(
                "mode {} {}, amplification 1/(2ζ) ≈ {:.1}",
                k + 1,
                eig_text(m),
                m.map_or(f64::NAN, |m| 0.5 / m.damping_ratio)
            )
        })
        .collect();
    let _ = writeln!(
        w,
        "\nExplanation. Inside the dead space D no control current flows and the bearing is \
         the open magnet's negative stiffness k_s, so the rotor drifts until the command \
         leaves the dead space: |x*| = k_i·D/(k_i·K_p − k_s) = k_i·D/k for the linear law \
         (k_i·K_p = k + k_s), here {} at the bearings — a level that does not depend on \
         speed and is proportional to D, with the relay's switching riding on it. On top of \
         it sits the unbalance response, which the rigid-body resonances amplify: at \
         standstill the map gives {}. The level is flat if the dead-space offset dominates the \
         unbalance response across 1–15 Hz, and humped at the rigid-body frequencies if not.\n",
        offsets.join(", "),
        rigid.join("; ")
    );

    Ok(())
}

/// (b) In resonance and above, the displacement is larger for δ = 0.10 than for 0.05.
pub(super) fn statement_b(s: &Study, f: &Figures, w: &mut String, verdicts: &mut Verdicts) {
    let mode = s.mode;
    let maps = &s.maps;
    let amp = &f.amp;
    // (b)
    let high = |a: &[(f64, f64)]| -> Vec<(f64, f64)> {
        a.iter().filter(|p| p.0 >= 15.0).copied().collect()
    };
    let (h0, h1) = (high(&amp[0]), high(&amp[1]));
    let pairs: Vec<(f64, f64)> = h0
        .iter()
        .filter_map(|p| h1.iter().find(|q| q.0 == p.0).map(|q| (p.1, q.1)))
        .collect();
    let larger = pairs.iter().filter(|(a, b)| b > a).count();
    let ratio = mean(pairs.iter().map(|(a, b)| b / a));
    let b_ok = !pairs.is_empty() && ratio > 1.1 && larger * 4 >= pairs.len() * 3;
    verdicts.push((
        "(b) larger for δ = 0.10 at and above resonance".to_string(),
        b_ok,
    ));
    let _ = writeln!(
        w,
        "## (b) In resonance and above, the displacement is larger for δ = 0.10 than for 0.05\n\n\
         Figure: `fig1_displacement_vs_speed.png`, `fig3_oscillations_22hz.png`, \
         `fig4_oscillations_25hz.png`.\n\n\
         * Criterion: over the bins ≥ 15 Hz the mean ratio δ=0.10/δ=0.05 > 1.1 and δ = 0.10 \
         larger in ≥ 75 % of bins; observed: mean ratio {:.2}, larger in {} of {} bins, mean \
         level {:.2} µm (δ = 0.05) and {:.2} µm (δ = 0.10); verdict: **{}**.\n\n\
         Explanation. On the synchronous unbalance orbit the rotor does not deform in the \
         rotating frame, so inner damping does nothing to the 1× response; it acts on the \
         non-synchronous whirl of the flexural mode. Above its critical speed the forward \
         first-flexural whirl is slower than the spin and inner damping feeds it: the map's \
         log decrement of mode {} forward at 16 / 23 / 25 Hz is {:.4} / {:.4} / {:.4} for \
         δ = 0.05 and {:.4} / {:.4} / {:.4} for δ = 0.10 (at 10 Hz, below the critical speed: \
         {:.4} and {:.4}). A mode driven by the same broadband excitation (the relay's \
         switching, sensor noise) rings in proportion to 1/√ζ, so the map predicts the \
         first-flexural whirl {:.2} × higher for δ = 0.10 at 23 Hz: the displacement grows \
         with δ by that factor on the share that whirl has of it, and not at all on the 1× \
         orbit and the dead-space offset.\n",
        ratio,
        larger,
        pairs.len(),
        mean(pairs.iter().map(|p| p.0)) * UM,
        mean(pairs.iter().map(|p| p.1)) * UM,
        yes(b_ok),
        mode + 1,
        lam(mode, &maps[0], 16.0),
        lam(mode, &maps[0], 23.0),
        lam(mode, &maps[0], 25.0),
        lam(mode, &maps[1], 16.0),
        lam(mode, &maps[1], 23.0),
        lam(mode, &maps[1], 25.0),
        lam(mode, &maps[0], 10.0),
        lam(mode, &maps[1], 10.0),
        (lam(mode, &maps[0], 23.0) / lam(mode, &maps[1], 23.0)).sqrt(),
    );
}

/// (c) The spectrum at 23 Hz shows the rotation frequency and the first flexural eigenfrequency.
pub(super) fn statement_c(
    s: &Study,
    f: &Figures,
    w: &mut String,
    verdicts: &mut Verdicts,
    quoted: &mut Quoted,
) {
    let mode = s.mode;
    let maps = &s.maps;
    let sensors = &f.sensors;
    let spec = &f.spec;
    // (c)
    let (bw23, fw23) = closed_loop_hz(&maps[0], mode, 23.0);
    quoted.flex_whirl_23hz = fw23;
    let _ = writeln!(
        w,
        "## (c) The spectrum at 23 Hz shows the rotation frequency and the first flexural \
         eigenfrequency\n\nFigure: `fig5_spectrum_23hz.png` (4 s window of the run-up centred \
         on 23 Hz; ticks at the top: the closed-loop flexural frequencies; circled: the \
         distinct first-flexural line of each spectrum; below, the first-flexural band alone). \
         The first-flexural \
         reference is the closed-loop whirl of mode {} at 23 Hz from the stability map, \
         {fw23:.2} Hz forward and {bw23:.2} Hz backward; its band is backward − 2 Hz … forward \
         + 2 Hz, lines within {EXCLUDE_HZ} Hz of the rotation frequency excluded, and a line \
         counts if it is a local maximum inside the band.\n",
        mode + 1
    );
    for sensor in sensors {
        let mine: Vec<&SensorSpec> = spec.iter().filter(|s| &s.sensor == sensor).collect();
        let at_first_delta = mine.iter().find(|s| s.delta == DELTAS[0]);
        quoted.flex_line_23hz.push((
            sensor.clone(),
            at_first_delta.and_then(|s| s.flex).map(|p| p.0),
        ));
        let ok = mine.iter().all(|s| {
            s.rot.is_some_and(|p| p.1 > 3.0 * s.floor)
                && s.flex.is_some_and(|p| p.1 > 3.0 * s.floor)
        });
        let _ = writeln!(
            w,
            "* {sensor} sensor — criterion: the rotation line and a distinct first-flexural \
             line both above 3 × the median of 1–50 Hz, for both δ; verdict: **{}**. Observed:",
            yes(ok)
        );
        for s in &mine {
            let di = DELTAS.iter().position(|d| *d == s.delta).unwrap_or(0);
            let point = point_at(&maps[di], 23.0);
            let (bw, fw) = closed_loop_hz(&maps[di], mode, 23.0);
            let rot = s.rot.map_or("none".to_string(), |p| {
                format!(
                    "{:.3} µm at {:.2} Hz ({:.1} × the median)",
                    p.1 * UM,
                    p.0,
                    p.1 / s.floor
                )
            });
            let flex = s
                .flex
                .map_or("no distinct line in the band".to_string(), |p| {
                    format!(
                        "{:.3} µm at {:.2} Hz ({:.1} × the median; {:+.2} Hz from the closed-loop \
                     forward {fw:.2} Hz, {:+.2} Hz from the backward {bw:.2} Hz)",
                        p.1 * UM,
                        p.0,
                        p.1 / s.floor,
                        p.0 - fw,
                        p.0 - bw
                    )
                });
            let mut lines: Vec<(f64, f64)> = s
                .spectrum
                .windows(3)
                .filter(|w| w[1].1 > w[0].1 && w[1].1 >= w[2].1)
                .map(|w| w[1])
                .collect();
            lines.sort_by(|a, b| b.1.total_cmp(&a.1));
            let speed = s.rot.map_or(23.0, |p| p.0);
            let top: Vec<String> = lines
                .iter()
                .take(4)
                .map(|p| {
                    format!(
                        "{:.2} Hz ({:.3} µm): {}",
                        p.0,
                        p.1 * UM,
                        explain_line(p.0, speed, point)
                            .unwrap_or_else(|| "not a line the map explains".into())
                    )
                })
                .collect();
            let _ = writeln!(
                w,
                "  * δ = {:.2}: rotation line {rot}; first-flexural line {flex}; median 1–50 Hz \
                 {:.4} µm. The four largest lines: {}.",
                s.delta,
                s.floor * UM,
                top.join("; ")
            );
        }
        verdicts.push((
            format!("(c) 23 Hz spectrum, {sensor} sensor: rotation and first flexural"),
            ok,
        ));
    }
    let _ = writeln!(
        w,
        "\nExplanation. A mode shows at a sensor in proportion to its mode value there: the \
         map's eigenvalue is the same at both sensors, the line heights differ by the mode \
         shape (AMB B and its sensor sit near a node of mode 3 on this rotor). The large lines \
         below the rotation line are the rigid-body modes' closed-loop whirls, heavily damped \
         and therefore broad, so a line may sit a few bins off the eigenvalue. A line \
         marked \"not a line the map explains\" comes from what the linear map leaves out: the \
         dead space (inside it the rotor drifts on the magnets' negative stiffness and is \
         pushed back, a cycle whose period depends on its amplitude) and the relay's \
         switching.\n"
    );
}

/// (d) The first-flexural peak grows with rotation frequency and with δ.
pub(super) fn statement_d(
    s: &Study,
    f: &Figures,
    w: &mut String,
    verdicts: &mut Verdicts,
    quoted: &mut Quoted,
) {
    let args = s.args;
    let model = &s.model;
    let mode = s.mode;
    let extra = &s.extra;
    let maps = &s.maps;
    let sensors = &f.sensors;
    let spec = &f.spec;
    // (d)
    let avg = |p: &[TrackedPeak], lo: f64, hi: f64| {
        mean(
            p.iter()
                .filter(|q| q.speed_hz >= lo && q.speed_hz < hi)
                .map(|q| q.amplitude),
        )
    };
    let _ = writeln!(
        w,
        "## (d) The first-flexural peak grows with rotation frequency and with δ\n\n\
         Figure: `fig6_first_flexural_peak.png` (log scale; 4 s windows, hop 1 s at the \
         paper's rate; the largest line in the band closed-loop backward − 2 Hz … forward + \
         2 Hz of mode {} from the stability map, lines within {EXCLUDE_HZ} Hz of the rotation \
         frequency excluded; near 14–18 Hz the 1× line sits inside the band and the exclusion \
         removes the mode's own neighbourhood, so read that stretch with care; one 4 s window \
         of a noise-driven line scatters by tens of per cent, hence the means over speed \
         ranges).\n",
        mode + 1
    );
    for sensor in sensors {
        let mine: Vec<&SensorSpec> = spec.iter().filter(|s| &s.sensor == sensor).collect();
        let early: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 18.5, 19.5)).collect();
        let late: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 24.0, 25.1)).collect();
        let sup: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 16.5, 25.1)).collect();
        let grows_speed = early.iter().zip(&late).all(|(e, l)| *l > 1.2 * e);
        let grows_delta = sup.len() == 2 && sup[1] > 1.2 * sup[0];
        let obs: Vec<String> = mine
            .iter()
            .enumerate()
            .map(|(i, s)| {
                format!(
                    "δ = {:.2}: mean peak 18.5–19.5 Hz {:.3} µm, 24–25 Hz {:.3} µm (ratio {:.2}), \
                     16.5–25 Hz {:.3} µm",
                    s.delta,
                    early[i] * UM,
                    late[i] * UM,
                    late[i] / early[i],
                    sup[i] * UM
                )
            })
            .collect();
        let _ = writeln!(
            w,
            "* {sensor} sensor, with speed — criterion: mean peak 24–25 Hz > 1.2 × mean peak \
             18.5–19.5 Hz, for both δ; observed: {}; verdict: **{}**.\n\
             * {sensor} sensor, with δ — criterion: mean peak over 16.5–25 Hz for δ = 0.10 > \
             1.2 × for δ = 0.05; observed: ratio {:.2}; verdict: **{}**.",
            obs.join("; "),
            yes(grows_speed),
            sup.get(1).copied().unwrap_or(f64::NAN) / sup[0],
            yes(grows_delta)
        );
        verdicts.push((
            format!("(d) first-flexural peak grows with rotation frequency, {sensor} sensor"),
            grows_speed,
        ));
        verdicts.push((
            format!("(d) first-flexural peak grows with δ, {sensor} sensor"),
            grows_delta,
        ));
    }
    // The first flexural mode under the earlier hand-picked controller damping, for contrast.
    let hand_picked = {
        let mut e = with_override(extra, "inner_damping.log_decrement", DELTAS[0]);
        e.push(Override::builtin(
            "case study",
            "controller.linear.damping",
            &toml::Value::Float(3000.0),
        ));
        load_rig(&args.rig, &e)
            .and_then(|r| LoopModel::new(&r, model, None))
            .ok()
            .and_then(|l| mode_at(&l.at_speed(23.0), mode, Whirl::Forward))
            .inspect(|m| quoted.hand_picked_log_decrement_23hz = Some(m.log_decrement))
            .map_or(
                "the rig's law has no linear damping to compare".to_string(),
                |m| {
                    format!(
                        "with the earlier hand-picked 3000 N·s/m its Λ at 23 Hz is {:.3}, see \
                     `amb-hil stability --set controller.linear.damping=3000`",
                        m.log_decrement
                    )
                },
            )
    };
    // What the map predicts for a noise-driven line: amplitude ∝ 1/√(ζ·ω³) of a mode under
    // white force noise (variance ∝ 1/(ζ ω³)); with the same excitation the ratio 25/19 Hz.
    let predicted = |map: &[SpeedPoint]| {
        let (a, b) = (
            mode_at(point_at(map, 19.0), mode, Whirl::Forward),
            mode_at(point_at(map, 25.0), mode, Whirl::Forward),
        );
        match (a, b) {
            (Some(a), Some(b)) if a.damping_ratio > 0.0 && b.damping_ratio > 0.0 => {
                (a.damping_ratio * a.frequency_hz.powi(3)
                    / (b.damping_ratio * b.frequency_hz.powi(3)))
                .sqrt()
            }
            _ => f64::NAN,
        }
    };
    quoted.flex_log_decrement_23hz = lam(mode, &maps[0], 23.0);
    quoted.flex_log_decrement_drop_23hz = lam(mode, &maps[0], 23.0) - lam(mode, &maps[1], 23.0);
    let _ = writeln!(
        w,
        "\nExplanation. The amplitude-independent law of the paper (α = 1) gives inner damping \
         a fixed sign and size above the critical speed: the first-harmonic term is \
         −(δ/2π)·ω·sign(1 − ν/ω), independent of how far above. So in this model the \
         supercritical forward flexural whirl has about the same damping at 19 and at 25 Hz \
         (Λ {:.4} → {:.4} for δ = 0.05, {:.4} → {:.4} for δ = 0.10, the change from the \
         gyroscopic shift and the controller's phase at the new frequency), and a line driven \
         by the same broadband excitation keeps its height: the map predicts a 25/19 Hz ratio \
         of √(ζ₁₉ω₁₉³/(ζ₂₅ω₂₅³)) = {:.2} (δ = 0.05) and {:.2} (δ = 0.10). With δ it grows \
         by √(Λ₀.₀₅/Λ₀.₁₀) = {:.2} at 23 Hz: the designed controller damps mode {} through \
         the bearings (Λ ≈ {:.1}; it has a large share of its strain energy in the \
         supports), far more than inner damping removes (δ = 0.05 more takes {:.3} off Λ), \
         so neither trend can show within the scatter of a noise-driven line. What could \
         make it grow with speed and δ in the paper's setting: a lighter-damped first \
         flexural mode (a controller with less damping there: {}), an \
         excitation that grows with speed (the relay's switching driven by a growing 1× \
         current, or a dead space crossed at the 1× frequency), an amplitude-dependent \
         inner damping (α ≠ 1, eq. 2), or a mode close to zero damping, where a small drift \
         of Λ with speed changes the height by a large factor.\n",
        lam(mode, &maps[0], 19.0),
        lam(mode, &maps[0], 25.0),
        lam(mode, &maps[1], 19.0),
        lam(mode, &maps[1], 25.0),
        predicted(&maps[0]),
        predicted(&maps[1]),
        (lam(mode, &maps[0], 23.0) / lam(mode, &maps[1], 23.0)).sqrt(),
        mode + 1,
        lam(mode, &maps[0], 23.0),
        lam(mode, &maps[0], 23.0) - lam(mode, &maps[1], 23.0),
        hand_picked,
    );
}

/// The ISO 14839-2 zones of the run-ups, the notes, the diverged runs and the verdicts.
pub(super) fn closing(s: &Study, w: &mut String, verdicts: &Verdicts) {
    let rig = &s.rig;
    let loops = &s.loops;
    let jobs = s.jobs;
    let runs = &s.runs;
    let diverged = &s.diverged;
    // ISO 14839-2 at every sensor over each run-up (the summaries' verdicts).
    let _ = writeln!(
        w,
        "## Vibration zones (ISO 14839-2)\n\n\
         Each sensor's largest radius over the run-up against the smallest touchdown clearance \
         C_min, zone limits A/B, B/C, C/D at {} × C_min. {}\n\n\
         | run | sensor | largest radius | × C_min | zone |\n|---|---|---|---|---|",
        amb_rig::zones::VIBRATION_LIMITS
            .map(|l| l.to_string())
            .join(", "),
        amb_rig::zones::VIBRATION_SOURCE
    );
    for (r, d) in runs.iter().zip(DELTAS) {
        for (sensor, v) in &r.summary.vibration_zones {
            let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            let _ = writeln!(
                w,
                "| δ = {d:.2} | {sensor} | {:.1} µm | {:.3} | {} |",
                f("peak_m") * UM,
                f("fraction_of_clearance"),
                v["zone"].as_str().unwrap_or("?")
            );
        }
    }
    let _ = writeln!(w);
    let _ = writeln!(
        w,
        "## Notes\n\n\
         * The controller's computation delay is one sample ({:.0} µs at {} Hz) and the \
         forces are held over each half-substep (the relay's switching instants are solved \
         exactly): the figures depend on the polling rate; compare with a run at \
         `--set loop.rate_hz=10000 --set loop.substeps=1`.\n\
         * Every run is one realisation of seeded sensor noise and relay switching; single \
         spectral lines of noise-driven modes scatter by tens of per cent between windows.\n\
         * The stability map linearizes: the relay's band and the dead space are not in it \
         ({}).\n",
        1e6 / rig.loop_rate_hz,
        rig.loop_rate_hz,
        loops[0].amplifier_note
    );
    if !diverged.is_empty() {
        let _ = writeln!(
            w,
            "## Diverged runs\n\n{} of {jobs} runs stopped early: their plant state diverged, \
             so the figures and verdicts that use them are not findings.\n",
            diverged.len()
        );
        for d in diverged {
            let _ = writeln!(w, "* {d}");
        }
        let _ = writeln!(w);
    }
    let _ = writeln!(w, "## Verdicts\n\n| statement | reproduced |\n|---|---|");
    for (s, ok) in verdicts.iter() {
        let _ = writeln!(w, "| {s} | {} |", yes(*ok));
    }
}
