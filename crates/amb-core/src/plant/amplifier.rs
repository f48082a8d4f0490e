//! Current amplifiers, one per coil: `ideal` (current = reference), `linear` (first-order
//! current loop of a bandwidth, limited by the supply voltage across L·di/dt = V − R·i) and
//! `relay` (three-level switching with dead zone and hysteresis on the current error driving
//! L·di/dt = V − R·i, integrated in micro-steps fine enough for its switching). A lag of whole
//! samples between command and amplifier input ("lag in forming of control signal") and an
//! input dead zone sit in front of all three.
//!
//! Coil faults ([`CoilFault`], set by the plant from its axis faults): an open coil carries no
//! current at once (a broken circuit; its stored energy ½·L·i² goes into the arc within
//! microseconds, far below a substep); a dead amplifier (both switches off) lets the current
//! freewheel through the bridge diodes against the supply, L·di/dt = −V_s − R·i, down to zero
//! (ideal amplifier: zero at once); a reduced limit acts as the configured one (reference and
//! current clamped); a supply sag scales V_s in L·di/dt = V − R·i (ideal amplifier: no effect).

/// Electrical model of one coil with its supply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coil {
    /// Inductance L, H.
    pub inductance_h: f64,
    /// Resistance R, Ω.
    pub resistance_ohm: f64,
    /// Supply voltage V_s, V (the amplifier applies +V_s, 0 or −V_s).
    pub supply_voltage_v: f64,
}

/// Which amplifier model drives the coils.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AmplifierKind {
    /// The coil current equals the reference.
    Ideal,
    /// First-order current loop, di/dt = ω_b·(i_ref − i), with the slope limited by the
    /// supply: |L·di/dt + R·i| ≤ V_s.
    Linear {
        /// Current-loop bandwidth, Hz.
        bandwidth_hz: f64,
        /// Coil and supply.
        coil: Coil,
    },
    /// Three-level switching amplifier: on error e = i_ref − i, switches to +V_s when
    /// e > dead_zone, to −V_s when e < −dead_zone, and back to 0 V when |e| < dead_zone −
    /// hysteresis (clamped at 0).
    Relay {
        /// Coil and supply.
        coil: Coil,
        /// Half-width of the error band with no switching, A.
        dead_zone_a: f64,
        /// Hysteresis between switching on and off, A.
        hysteresis_a: f64,
        /// Micro-steps per coil advance for the switching logic (the plant advances coils
        /// twice per substep: to its midpoint and to its end).
        micro_steps: usize,
    },
}

/// Settings shared by every coil amplifier of the rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmplifierConfig {
    /// The model.
    pub kind: AmplifierKind,
    /// Samples of lag between the command and the amplifier input (0 = none).
    pub lag_samples: usize,
    /// Half-width of the dead zone on the control-current command i_c, A.
    pub input_dead_zone_a: f64,
    /// Current limit of every coil, A (coil currents stay in 0 … max).
    pub max_current_a: f64,
}

/// Dead zone of half-width `d`: 0 inside ±d, shifted by d outside.
#[inline]
pub fn dead_zone(u: f64, d: f64) -> f64 {
    if u > d {
        u - d
    } else if u < -d {
        u + d
    } else {
        0.0
    }
}

/// What is wrong with one coil and its amplifier; `Default` = healthy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoilFault {
    /// The coil's circuit is open: no current whatever the amplifier does.
    pub open: bool,
    /// The amplifier is dead: its switches are off, the current freewheels down to zero.
    pub amplifier_dead: bool,
    /// Reduced current limit, A (None = the configured limit; a larger value has no effect).
    pub current_limit_a: Option<f64>,
    /// Supply voltage as a share of nominal, 1.0 = healthy.
    pub supply_scale: f64,
}

impl CoilFault {
    /// No fault.
    pub const HEALTHY: CoilFault = CoilFault {
        open: false,
        amplifier_dead: false,
        current_limit_a: None,
        supply_scale: 1.0,
    };
}

impl Default for CoilFault {
    fn default() -> Self {
        CoilFault::HEALTHY
    }
}

/// State of one coil and its amplifier, with per-substep constants precomputed.
#[derive(Debug, Clone, Copy)]
pub struct CoilAmplifier {
    kind: AmplifierKind,
    max_current_a: f64,
    /// Current limit in force: the configured one or a fault's smaller one, A.
    limit_a: f64,
    /// Supply as a share of nominal (1.0 healthy).
    supply_scale: f64,
    open: bool,
    dead: bool,
    /// Coil current, A.
    pub current_a: f64,
    /// Relay output level −1, 0, +1 (0 for other kinds).
    pub level: i8,
    /// Switching events counted (relay).
    pub switches: u64,
    /// exp(−R·Δt/L) over one micro-step (relay) or substep (linear).
    decay: f64,
    /// Micro-step, s.
    dt_micro_s: f64,
}

impl CoilAmplifier {
    /// A coil at current `initial_a`, advanced in plant substeps of `substep_s` seconds.
    pub fn new(config: &AmplifierConfig, substep_s: f64, initial_a: f64) -> Self {
        let (decay, dt_micro_s) = match config.kind {
            AmplifierKind::Ideal => (0.0, substep_s),
            AmplifierKind::Linear { coil, .. } => (
                (-coil.resistance_ohm * substep_s / coil.inductance_h).exp(),
                substep_s,
            ),
            AmplifierKind::Relay {
                coil, micro_steps, ..
            } => {
                let dt = substep_s / micro_steps.max(1) as f64;
                ((-coil.resistance_ohm * dt / coil.inductance_h).exp(), dt)
            }
        };
        CoilAmplifier {
            kind: config.kind,
            max_current_a: config.max_current_a,
            limit_a: config.max_current_a,
            supply_scale: 1.0,
            open: false,
            dead: false,
            current_a: initial_a.clamp(0.0, config.max_current_a),
            level: 0,
            switches: 0,
            decay,
            dt_micro_s,
        }
    }

    /// Applies a coil fault (between steps); [`CoilFault::HEALTHY`] restores the configured
    /// amplifier exactly. The current is left as it is: the next [`CoilAmplifier::advance`]
    /// moves it as the faulty circuit does.
    pub fn set_fault(&mut self, fault: CoilFault) {
        self.open = fault.open;
        self.dead = fault.amplifier_dead;
        self.limit_a = fault
            .current_limit_a
            .map_or(self.max_current_a, |l| l.clamp(0.0, self.max_current_a));
        self.supply_scale = fault.supply_scale;
    }

    /// Current limit in force, A.
    pub fn limit_a(&self) -> f64 {
        self.limit_a
    }

    /// The current this coil holds at steady state for the reference `reference_a`, A: the
    /// reference within 0 … limit, at most what the (sagged) supply drives through R, and
    /// zero with the coil open or the amplifier dead. (For the relay amplifier the steady
    /// state is a switching cycle around the reference; this is its centre.)
    pub fn steady_current_a(&self, reference_a: f64) -> f64 {
        if self.open || self.dead {
            return 0.0;
        }
        let i = reference_a.clamp(0.0, self.limit_a);
        match self.kind {
            AmplifierKind::Ideal => i,
            AmplifierKind::Linear { coil, .. } | AmplifierKind::Relay { coil, .. } => {
                i.min(coil.supply_voltage_v * self.supply_scale / coil.resistance_ohm)
            }
        }
    }

    /// Puts the coil at its steady current for `reference_a` (a static initial state), the
    /// relay at rest (level 0).
    pub fn set_steady(&mut self, reference_a: f64) {
        self.current_a = self.steady_current_a(reference_a);
        self.level = 0;
    }

    /// Advances the coil by one plant substep towards the reference current `reference_a`.
    #[inline]
    pub fn advance(&mut self, reference_a: f64) {
        let reference_a = reference_a.clamp(0.0, self.limit_a);
        if self.open {
            self.current_a = 0.0;
            return;
        }
        if self.dead {
            self.freewheel();
            return;
        }
        match self.kind {
            AmplifierKind::Ideal => self.current_a = reference_a,
            AmplifierKind::Linear { bandwidth_hz, coil } => {
                // Wanted slope of the first-order loop, then the voltage it needs, limited.
                let wb = 2.0 * std::f64::consts::PI * bandwidth_hz;
                let di = (reference_a - self.current_a) * (1.0 - (-wb * self.dt_micro_s).exp());
                let v_needed =
                    coil.inductance_h * di / self.dt_micro_s + coil.resistance_ohm * self.current_a;
                let supply = coil.supply_voltage_v * self.supply_scale;
                let v = v_needed.clamp(-supply, supply);
                if v == v_needed {
                    self.current_a += di;
                } else {
                    self.current_a = self.exact(v, coil, self.decay);
                }
            }
            AmplifierKind::Relay {
                coil,
                dead_zone_a,
                hysteresis_a,
                micro_steps,
            } => {
                let off_band = (dead_zone_a - hysteresis_a).max(0.0);
                let i_on = coil.supply_voltage_v * self.supply_scale / coil.resistance_ohm;
                for _ in 0..micro_steps.max(1) {
                    let e = reference_a - self.current_a;
                    let level = match self.level {
                        0 if e > dead_zone_a => 1,
                        0 if e < -dead_zone_a => -1,
                        1 if e < off_band => {
                            if e < -dead_zone_a {
                                -1
                            } else {
                                0
                            }
                        }
                        -1 if e > -off_band => {
                            if e > dead_zone_a {
                                1
                            } else {
                                0
                            }
                        }
                        l => l,
                    };
                    if level != self.level {
                        self.switches += 1;
                        self.level = level;
                    }
                    // i_∞ = level·V_s/R = level·(V_s/R) exactly for level ∈ {−1, 0, 1}; the
                    // division is hoisted out of the micro-step loop.
                    let i_inf = f64::from(self.level) * i_on;
                    self.current_a = i_inf + (self.current_a - i_inf) * self.decay;
                }
            }
        }
        self.current_a = self.current_a.clamp(0.0, self.limit_a);
    }

    /// A dead amplifier: the current freewheels through the bridge diodes against the supply,
    /// L·di/dt = −V − R·i (exact over each interval, stopping at zero: the diodes block).
    fn freewheel(&mut self) {
        self.level = 0;
        let (coil, intervals) = match self.kind {
            AmplifierKind::Ideal => {
                self.current_a = 0.0;
                return;
            }
            AmplifierKind::Linear { coil, .. } => (coil, 1),
            AmplifierKind::Relay {
                coil, micro_steps, ..
            } => (coil, micro_steps.max(1)),
        };
        let i_inf = -coil.supply_voltage_v * self.supply_scale / coil.resistance_ohm;
        for _ in 0..intervals {
            self.current_a = (i_inf + (self.current_a - i_inf) * self.decay).max(0.0);
        }
    }

    /// Exact solution of L·di/dt = V − R·i over one step with decay e^{−RΔt/L}.
    #[inline]
    fn exact(&self, v: f64, coil: Coil, decay: f64) -> f64 {
        let i_inf = v / coil.resistance_ohm;
        i_inf + (self.current_a - i_inf) * decay
    }
}

/// A ring buffer delaying the command by a whole number of samples, allocated once.
#[derive(Debug, Clone)]
pub struct SampleLag {
    buffer: Box<[f64]>,
    head: usize,
}

impl SampleLag {
    /// A lag of `samples` (0 = pass-through) starting from `initial`.
    pub fn new(samples: usize, initial: f64) -> Self {
        SampleLag {
            buffer: vec![initial; samples].into_boxed_slice(),
            head: 0,
        }
    }

    /// Fills the whole lag with `value` (a steady command: every delayed sample equals it).
    pub fn fill(&mut self, value: f64) {
        self.buffer.fill(value);
    }

    /// Pushes the newest command and returns the one `samples` steps old.
    #[inline]
    pub fn push(&mut self, value: f64) -> f64 {
        if self.buffer.is_empty() {
            return value;
        }
        let out = std::mem::replace(&mut self.buffer[self.head], value);
        self.head = (self.head + 1) % self.buffer.len();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const COIL: Coil = Coil {
        inductance_h: 0.02,
        resistance_ohm: 1.0,
        supply_voltage_v: 150.0,
    };

    fn config(kind: AmplifierKind) -> AmplifierConfig {
        AmplifierConfig {
            kind,
            lag_samples: 0,
            input_dead_zone_a: 0.0,
            max_current_a: 10.0,
        }
    }

    #[test]
    fn dead_zone_is_zero_inside_and_shifted_outside() {
        assert_eq!(dead_zone(0.05, 0.1), 0.0);
        assert_eq!(dead_zone(-0.1, 0.1), 0.0);
        assert!((dead_zone(0.3, 0.1) - 0.2).abs() < 1e-15);
        assert!((dead_zone(-0.3, 0.1) + 0.2).abs() < 1e-15);
    }

    /// First-order loop: after one time constant 1/ω_b a small step reaches 1 − e⁻¹ within 1%.
    #[test]
    fn linear_amplifier_is_first_order_with_its_bandwidth() {
        let bw = 500.0;
        let cfg = config(AmplifierKind::Linear {
            bandwidth_hz: bw,
            coil: COIL,
        });
        let dt = 1e-5;
        let mut a = CoilAmplifier::new(&cfg, dt, 2.0);
        let tau = 1.0 / (2.0 * std::f64::consts::PI * bw);
        for _ in 0..(tau / dt).round() as usize {
            a.advance(2.1);
        }
        let frac = (a.current_a - 2.0) / 0.1;
        assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 0.01, "{frac}");
    }

    /// A large step is slew-limited by the supply: di/dt ≤ (V_s − R·i)/L.
    #[test]
    fn linear_amplifier_slope_is_voltage_limited() {
        let cfg = config(AmplifierKind::Linear {
            bandwidth_hz: 5000.0,
            coil: COIL,
        });
        let dt = 1e-5;
        let mut a = CoilAmplifier::new(&cfg, dt, 0.0);
        a.advance(9.0);
        let max_step = COIL.supply_voltage_v / COIL.inductance_h * dt;
        assert!(a.current_a <= max_step * (1.0 + 1e-9) && a.current_a > 0.9 * max_step);
    }

    /// Relay: the current settles into the band ±(dead zone) around the reference and keeps
    /// switching; with no hysteresis and a zero dead zone it chatters at every micro-step.
    #[test]
    fn relay_amplifier_holds_current_in_its_band() {
        let kind = AmplifierKind::Relay {
            coil: COIL,
            dead_zone_a: 0.05,
            hysteresis_a: 0.02,
            micro_steps: 20,
        };
        let mut a = CoilAmplifier::new(&config(kind), 1e-4, 0.0);
        for _ in 0..200 {
            a.advance(3.0);
        }
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let before = a.switches;
        for _ in 0..200 {
            a.advance(3.0);
            lo = lo.min(a.current_a);
            hi = hi.max(a.current_a);
        }
        // One micro-step of full voltage overshoots the band by at most V·Δt/L.
        let overshoot = COIL.supply_voltage_v * 5e-6 / COIL.inductance_h;
        assert!(
            lo > 3.0 - 0.05 - overshoot && hi < 3.0 + 0.05 + overshoot,
            "{lo} … {hi}"
        );
        assert!(a.switches > before, "keeps switching");
    }

    #[test]
    fn sample_lag_delays_by_whole_samples() {
        let mut lag = SampleLag::new(2, 0.0);
        assert_eq!(lag.push(1.0), 0.0);
        assert_eq!(lag.push(2.0), 0.0);
        assert_eq!(lag.push(3.0), 1.0);
        assert_eq!(lag.push(4.0), 2.0);
        let mut none = SampleLag::new(0, 0.0);
        assert_eq!(none.push(5.0), 5.0);
    }
}
