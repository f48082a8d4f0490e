//! Fault injection: what goes wrong in a commissioning rehearsal, played by the emulator.
//! The fault layer sits between the plant's outputs and the codec (sensor faults on the
//! readings the controller receives), between the codec and the bus (bus faults on the frames
//! the emulator sends), and between the bus and the plant's inputs (controller loss: the
//! commands are ignored).
//!
//! Faults come from a scenario's `[[fault]]` entries ([`spec`]) and start at a time, at a
//! speed, or when the operator says so at run time ([`FaultSet::command`]). Every start and
//! end is an event with its step ([`FaultLog`]), the active set is a bit mask in
//! `EMU_STATUS.FaultsActive` and in the telemetry, and `FaultFlags` bit 7 says that one is
//! active. Per period the set allocates nothing; its random choices are seeded.

use rand_core::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::runtime::Live;
use crate::Result;
use amb_can::codec::{decode_raw, encode_raw};
use amb_can::crc;
use amb_can::mapping::{EmulatorEndpoint, EmulatorValues};
use amb_can::Frame;
use amb_core::plant::faults::AxisFault;
use amb_core::plant::{AxisCommand, Plant};
use amb_rig::config::Rig;
use amb_rig::fault_spec::spec_error;

mod targets;
pub use amb_rig::fault_spec::{FaultKind, FaultSpec, Trigger, MAX_FAULTS};

/// Most events recorded one by one (the rest are counted).
pub const MAX_EVENTS: usize = 1024;

/// One start or end of a fault.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FaultEvent {
    /// Step at which it happened.
    pub step: u64,
    /// Time, s.
    pub time_s: f64,
    /// Index of the fault in the scenario.
    pub fault: usize,
    /// Started (true) or ended.
    pub active: bool,
}

/// One fault in the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FaultReport {
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: String,
    /// Target.
    pub target: String,
    /// Times it started.
    pub activations: u64,
    /// Steps it was active.
    pub active_steps: u64,
    /// Frames it dropped, delayed, duplicated, corrupted or added (bus faults).
    pub frames_affected: u64,
    /// Frames ignored (controller loss).
    pub frames_ignored: u64,
}

/// What the fault injection did over a run.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FaultLog {
    /// Per fault.
    pub faults: Vec<FaultReport>,
    /// Every start and end, in order.
    pub events: Vec<FaultEvent>,
    /// Events beyond [`MAX_EVENTS`], not listed.
    pub events_not_listed: u64,
}

/// A run-time request (the control socket, stdin), resolved to indices before it reaches the
/// loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Start fault `i`.
    Start(usize),
    /// End fault `i`.
    Clear(usize),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Act {
    /// Sensor readings, bit k = reading k (2·sensor + axis).
    Sensor { mask: u64 },
    /// Frames with this id.
    Bus { id: u32, all: bool, out: usize },
    /// AMB axes, bit a = axis a; `side` 0/1 = the + / − coil (coil faults).
    Axis { mask: u64, side: usize },
    /// Fault unbalance or load station `j` of the plant (in `[[fault]]` order).
    Station { j: usize },
    /// The frame's acceleration.
    Base,
    /// Touchdown bearing `j`.
    Touchdown { j: usize },
    /// No target.
    None,
}

/// Whether a kind acts on the plant (between steps) rather than on values or frames.
fn acts_on_plant(k: &FaultKind) -> bool {
    matches!(
        k,
        FaultKind::CoilOpen
            | FaultKind::AmplifierDead
            | FaultKind::CurrentLimit { .. }
            | FaultKind::SupplySag { .. }
            | FaultKind::Unbalance { .. }
            | FaultKind::Impulse { .. }
            | FaultKind::BaseExcitation { .. }
            | FaultKind::Rub { .. }
            | FaultKind::DriveTrip
    )
}

#[derive(Debug, Clone)]
struct Fault {
    spec: FaultSpec,
    act: Act,
    start_step: Option<u64>,
    duration_steps: Option<u64>,
    active_since: Option<u64>,
    fired: bool,
    rng: Xoshiro256PlusPlus,
    /// Dropout: the last reading per sensor channel.
    held: Box<[f64]>,
    /// Delay: frames of the last `periods` periods.
    ring: Box<[Option<Frame>]>,
    ring_at: usize,
    activations: u64,
    active_steps: u64,
    frames_affected: u64,
    frames_ignored: u64,
}

/// The compiled faults of a run.
#[derive(Debug, Clone)]
pub struct FaultSet {
    faults: Box<[Fault]>,
    events: Vec<FaultEvent>,
    events_not_listed: u64,
    active_mask: u32,
    ignore: bool,
    extra_frames: usize,
    counter_plans: Box<[Option<(amb_can::codec::SignalPlan, bool)>]>,
    /// A plant fault started or ended: recompute what the plant gets.
    plant_dirty: bool,
    /// A base excitation was active last step.
    base_active: bool,
    axes: usize,
    touchdowns: usize,
}

impl Fault {
    /// A fault of `s` acting on `act`, its times in steps at `rate_hz`, its buffers sized for
    /// `channels` sensor readings and its delay ring.
    fn new(s: &FaultSpec, act: Act, rate_hz: f64, channels: usize) -> Fault {
        let periods = match s.kind {
            FaultKind::BusDelay { periods } => periods,
            _ => 0,
        };
        Fault {
            start_step: match s.trigger {
                Trigger::AtTime(t) => Some((t * rate_hz).round() as u64),
                Trigger::AtSpeed(_) | Trigger::Manual => None,
            },
            duration_steps: s.duration_s.map(|d| ((d * rate_hz).round() as u64).max(1)),
            active_since: None,
            fired: false,
            rng: Xoshiro256PlusPlus::seed_from_u64(s.seed),
            held: vec![f64::NAN; channels].into(),
            ring: vec![None; periods].into(),
            ring_at: 0,
            activations: 0,
            active_steps: 0,
            frames_affected: 0,
            frames_ignored: 0,
            act,
            spec: s.clone(),
        }
    }
}

impl FaultSet {
    /// Resolves the faults' targets against the rig, its plant (built with [`register`]) and
    /// the emulator's messages.
    pub fn new(
        specs: &[FaultSpec],
        rig: &Rig,
        plant: &Plant,
        endpoint: &EmulatorEndpoint,
        rate_hz: f64,
    ) -> Result<FaultSet> {
        let channels = 2 * rig.sensors.len();
        let mut faults = Vec::new();
        let mut extra_frames = 0;
        let (mut unbalances, mut loads) = (0, 0);
        let axes = plant.axes();
        let touchdowns = plant.outputs().contact.len();
        let bearings: Vec<&str> = rig.bearings.iter().map(|b| b.name.as_str()).collect();
        for s in specs {
            let act = match &s.kind {
                FaultKind::SensorStuck { .. }
                | FaultKind::SensorOffset { .. }
                | FaultKind::SensorGain { .. }
                | FaultKind::SensorNoise { .. }
                | FaultKind::SensorDropout
                | FaultKind::SensorSaturation { .. }
                | FaultKind::SensorSignFlip => targets::sensor(s, rig)?,
                FaultKind::BusBabble {
                    id,
                    frames_per_period,
                } => {
                    extra_frames += frames_per_period;
                    Act::Bus {
                        id: *id,
                        all: false,
                        out: usize::MAX,
                    }
                }
                FaultKind::BusDrop { .. }
                | FaultKind::BusDelay { .. }
                | FaultKind::BusDuplicate
                | FaultKind::BusCounter { .. }
                | FaultKind::BusCrc
                | FaultKind::BusStop => {
                    if matches!(s.kind, FaultKind::BusDuplicate) {
                        extra_frames += endpoint.max_frames();
                    }
                    targets::message(s, endpoint)?
                }
                FaultKind::ControllerLoss => Act::None,
                FaultKind::DriveTrip => {
                    if !matches!(s.target.as_str(), "" | "drive") {
                        return Err(spec_error(
                            s,
                            format!("`{}`: drive.trip takes no target (or `drive`)", s.target),
                        ));
                    }
                    Act::None
                }
                FaultKind::CoilOpen
                | FaultKind::AmplifierDead
                | FaultKind::CurrentLimit { .. }
                | FaultKind::SupplySag { .. } => targets::coils(s, &bearings, axes)?,
                FaultKind::Unbalance { .. } => {
                    unbalances += 1;
                    Act::Station { j: unbalances - 1 }
                }
                FaultKind::Impulse { .. } => {
                    loads += 1;
                    Act::Station { j: loads - 1 }
                }
                FaultKind::BaseExcitation { .. } => Act::Base,
                FaultKind::Rub { .. } => targets::touchdown(s, touchdowns)?,
            };
            faults.push(Fault::new(s, act, rate_hz, channels));
        }
        let counter_plans = (0..endpoint.outputs())
            .map(|i| endpoint.output_counter(i))
            .collect();
        Ok(FaultSet {
            faults: faults.into(),
            plant_dirty: false,
            base_active: false,
            axes,
            touchdowns,
            events: Vec::with_capacity(MAX_EVENTS),
            events_not_listed: 0,
            active_mask: 0,
            ignore: false,
            extra_frames,
            counter_plans,
        })
    }

    /// No faults at all.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// Index of the fault named `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.faults.iter().position(|f| f.spec.name == name)
    }

    /// Names of the faults, in order.
    pub fn names(&self) -> Vec<String> {
        self.faults.iter().map(|f| f.spec.name.clone()).collect()
    }

    /// Frame slots one period needs: the encoder's `n` plus what the bus faults add.
    pub fn frame_capacity(&self, n: usize) -> usize {
        n + self.extra_frames
    }

    /// Whether any fault is active.
    pub fn any_active(&self) -> bool {
        self.active_mask != 0
    }

    /// Bit i = fault i active.
    pub fn active_mask(&self) -> u32 {
        self.active_mask
    }

    /// Whether the controller's frames are ignored now (controller loss).
    pub fn commands_ignored(&self) -> bool {
        self.ignore
    }

    fn event(&mut self, step: u64, fault: usize, active: bool, rate_hz: f64) {
        if self.events.len() < self.events.capacity() {
            self.events.push(FaultEvent {
                step,
                time_s: step as f64 / rate_hz,
                fault,
                active,
            });
        } else {
            self.events_not_listed += 1;
        }
    }

    fn set_active(&mut self, i: usize, step: u64, on: bool, rate_hz: f64) {
        let f = &mut self.faults[i];
        if f.active_since.is_some() == on {
            return;
        }
        if on {
            f.active_since = Some(step);
            f.activations += 1;
            f.fired = true;
            f.held.fill(f64::NAN);
            f.ring.fill(None);
        } else {
            f.active_since = None;
        }
        if acts_on_plant(&f.spec.kind) {
            self.plant_dirty = true;
        }
        self.event(step, i, on, rate_hz);
        self.refresh();
    }

    fn refresh(&mut self) {
        self.active_mask = 0;
        self.ignore = false;
        for (i, f) in self.faults.iter().enumerate() {
            if f.active_since.is_some() {
                self.active_mask |= 1 << i;
                if f.spec.kind == FaultKind::ControllerLoss {
                    self.ignore = true;
                }
            }
        }
    }

    /// A run-time request at `step`.
    pub fn command(&mut self, c: Command, step: u64, rate_hz: f64) {
        match c {
            Command::Start(i) if i < self.faults.len() => self.set_active(i, step, true, rate_hz),
            Command::Clear(i) if i < self.faults.len() => self.set_active(i, step, false, rate_hz),
            Command::Start(_) | Command::Clear(_) => {}
        }
    }

    /// Starts and ends faults by their triggers at `step` (rotor at `speed_hz`).
    pub fn update(&mut self, step: u64, speed_hz: f64, rate_hz: f64) {
        for i in 0..self.faults.len() {
            let f = &self.faults[i];
            let start = !f.fired
                && match f.spec.trigger {
                    Trigger::AtTime(_) => f.start_step.is_some_and(|s| step >= s),
                    Trigger::AtSpeed(hz) => speed_hz >= hz,
                    Trigger::Manual => false,
                };
            let end = f.active_since.is_some_and(|since| {
                let series_end = match &f.spec.kind {
                    FaultKind::BaseExcitation { series, .. } => {
                        series.last().map(|l| since + (l.0 * rate_hz).ceil() as u64)
                    }
                    _ => None,
                };
                f.duration_steps
                    .map(|d| since + d)
                    .into_iter()
                    .chain(series_end)
                    .any(|end| step >= end)
            });
            if start {
                self.set_active(i, step, true, rate_hz);
            } else if end {
                self.set_active(i, step, false, rate_hz);
            }
        }
        for f in self.faults.iter_mut() {
            if f.active_since.is_some() {
                f.active_steps += 1;
            }
        }
    }

    /// Before the plant step: triggers, and the faults that act on the plant's inputs.
    pub fn apply_plant(
        &mut self,
        step: u64,
        plant: &mut Plant,
        _axes: &mut [AxisCommand],
        live: &Live,
    ) {
        if self.faults.is_empty() {
            return;
        }
        let rate = 1.0 / plant.step_s();
        let before = self.events.len() as u64 + self.events_not_listed;
        self.update(step, plant.speed_rad_s() / std::f64::consts::TAU, rate);
        let after = self.events.len() as u64 + self.events_not_listed;
        if after != before {
            live.fault_events
                .store(after, std::sync::atomic::Ordering::Relaxed);
        }
        if self.plant_dirty {
            self.plant_dirty = false;
            self.apply_plant_faults(plant);
        }
        self.apply_base(step, plant, rate);
    }

    /// Sets what the active plant faults make of each axis, load, unbalance and catcher
    /// (healthy where none is active). The values were validated at start-up, so the
    /// plant's checks cannot refuse them.
    fn apply_plant_faults(&self, plant: &mut Plant) {
        for a in 0..self.axes {
            let mut af = AxisFault::HEALTHY;
            for f in self.faults.iter().filter(|f| f.active_since.is_some()) {
                let Act::Axis { mask, side } = f.act else {
                    continue;
                };
                if mask & (1 << a) == 0 {
                    continue;
                }
                match f.spec.kind {
                    FaultKind::CoilOpen => af.coil_open[side] = true,
                    FaultKind::AmplifierDead => af.amplifier_dead = true,
                    FaultKind::CurrentLimit { limit_a } => {
                        af.current_limit_a =
                            Some(af.current_limit_a.map_or(limit_a, |l| l.min(limit_a)));
                    }
                    FaultKind::SupplySag { supply_scale } => {
                        af.supply_scale = af.supply_scale.min(supply_scale)
                    }
                    _ => {}
                }
            }
            let _ = plant.set_axis_fault(a, af);
        }
        for j in 0..self.touchdowns {
            let (mut dx, mut dy) = (0.0, 0.0);
            for f in self.faults.iter().filter(|f| f.active_since.is_some()) {
                if let (
                    Act::Touchdown { j: k },
                    FaultKind::Rub {
                        offset_m,
                        direction_rad,
                    },
                ) = (f.act, &f.spec.kind)
                {
                    if k == j {
                        dx += offset_m * direction_rad.cos();
                        dy += offset_m * direction_rad.sin();
                    }
                }
            }
            let _ = plant.set_touchdown_offset(j, dx, dy);
        }
        plant.set_drive_tripped(
            self.faults
                .iter()
                .any(|f| f.active_since.is_some() && f.spec.kind == FaultKind::DriveTrip),
        );
        for f in self.faults.iter() {
            let on = f.active_since.is_some();
            match (f.act, &f.spec.kind) {
                (Act::Station { j }, FaultKind::Unbalance { .. }) => {
                    let _ = plant.set_fault_unbalance(j, if on { 1.0 } else { 0.0 });
                }
                (
                    Act::Station { j },
                    FaultKind::Impulse {
                        force_n,
                        direction_rad,
                    },
                ) => {
                    let f = if on { *force_n } else { 0.0 };
                    let _ = plant.set_load(j, f * direction_rad.cos(), f * direction_rad.sin());
                }
                _ => {}
            }
        }
    }

    /// The frame's acceleration this step: the sum of the active base excitations.
    fn apply_base(&mut self, step: u64, plant: &mut Plant, rate_hz: f64) {
        let (mut ax, mut ay) = (0.0, 0.0);
        let mut any = false;
        for f in self.faults.iter() {
            let (Some(since), FaultKind::BaseExcitation { sine, series }) =
                (f.active_since, &f.spec.kind)
            else {
                continue;
            };
            any = true;
            let t = (step - since) as f64 / rate_hz;
            if let Some((amp, hz, dir)) = sine {
                let a = amp * (std::f64::consts::TAU * hz * t).sin();
                ax += a * dir.cos();
                ay += a * dir.sin();
            } else if let Some(k) = series.windows(2).position(|w| t < w[1].0) {
                let (a, b) = (series[k], series[k + 1]);
                let u = ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
                ax += a.1 + u * (b.1 - a.1);
                ay += a.2 + u * (b.2 - a.2);
            }
        }
        if any || self.base_active {
            let _ = plant.set_base_acceleration(ax, ay);
        }
        self.base_active = any;
    }

    /// Sensor faults on the readings about to be encoded.
    pub fn apply_sensors(&mut self, _step: u64, v: &mut EmulatorValues) {
        if self.active_mask == 0 {
            return;
        }
        for f in self.faults.iter_mut() {
            let Act::Sensor { mask } = f.act else {
                continue;
            };
            if f.active_since.is_none() {
                continue;
            }
            for (k, x) in v.displacement_m.iter_mut().enumerate() {
                if mask & (1 << k) == 0 {
                    continue;
                }
                *x = match f.spec.kind {
                    FaultKind::SensorStuck { value_m } => value_m,
                    FaultKind::SensorOffset { offset_m } => *x + offset_m,
                    FaultKind::SensorGain { gain } => gain * *x,
                    FaultKind::SensorNoise { noise_m } => {
                        let z: f64 = StandardNormal.sample(&mut f.rng);
                        *x + noise_m * z
                    }
                    FaultKind::SensorDropout => {
                        if f.held[k].is_nan() {
                            f.held[k] = *x;
                        }
                        f.held[k]
                    }
                    FaultKind::SensorSaturation { limit_m } => x.clamp(-limit_m, limit_m),
                    FaultKind::SensorSignFlip => -*x,
                    _ => *x,
                };
            }
        }
    }

    /// Bus faults on the `n` frames about to be sent (`frames` has
    /// [`FaultSet::frame_capacity`] slots); returns how many to send.
    pub fn apply_bus(&mut self, _step: u64, frames: &mut [Frame], mut n: usize) -> usize {
        if self.active_mask == 0 {
            return n;
        }
        for fi in 0..self.faults.len() {
            let f = &mut self.faults[fi];
            let Act::Bus { id, all, out } = f.act else {
                continue;
            };
            if f.active_since.is_none() {
                continue;
            }
            match f.spec.kind {
                FaultKind::BusBabble {
                    id,
                    frames_per_period,
                } => {
                    for _ in 0..frames_per_period {
                        if n >= frames.len() {
                            break;
                        }
                        let mut data = [0u8; 8];
                        f.rng.fill_bytes(&mut data);
                        if let Some(b) = Frame::classic(id, false, &data) {
                            frames[n] = b;
                            n += 1;
                            f.frames_affected += 1;
                        }
                    }
                }
                FaultKind::BusStop | FaultKind::BusDrop { .. } => {
                    let mut k = 0;
                    for j in 0..n {
                        let hit = all || frames[j].id == id;
                        let remove = hit
                            && match f.spec.kind {
                                FaultKind::BusDrop { share } => {
                                    let u = (f.rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
                                    u < share
                                }
                                _ => true,
                            };
                        if remove {
                            f.frames_affected += 1;
                        } else {
                            frames[k] = frames[j];
                            k += 1;
                        }
                    }
                    n = k;
                }
                FaultKind::BusDelay { .. } => {
                    let len = f.ring.len();
                    let mut k = 0;
                    for j in 0..n {
                        if frames[j].id == id {
                            let late = f.ring[f.ring_at].replace(frames[j]);
                            f.ring_at = (f.ring_at + 1) % len;
                            f.frames_affected += 1;
                            if let Some(late) = late {
                                frames[k] = late;
                                k += 1;
                            }
                        } else {
                            frames[k] = frames[j];
                            k += 1;
                        }
                    }
                    n = k;
                }
                FaultKind::BusDuplicate => {
                    let mut j = 0;
                    while j < n {
                        if frames[j].id == id && n < frames.len() {
                            frames.copy_within(j..n, j + 1);
                            n += 1;
                            j += 1;
                            f.frames_affected += 1;
                        }
                        j += 1;
                    }
                }
                FaultKind::BusCounter { jump } => {
                    if let Some((plan, sealed)) = &self.counter_plans[out] {
                        for fr in frames[..n].iter_mut().filter(|fr| fr.id == id) {
                            let len = usize::from(fr.len);
                            let data = &mut fr.data[..len];
                            let c = decode_raw(plan, data).unwrap_or(0);
                            let _ = encode_raw(plan, c.wrapping_add(jump), data);
                            if *sealed {
                                crc::seal(data);
                            }
                            f.frames_affected += 1;
                        }
                    }
                }
                FaultKind::BusCrc => {
                    for fr in frames[..n].iter_mut().filter(|fr| fr.id == id) {
                        let len = usize::from(fr.len);
                        if len > 0 {
                            fr.data[len - 1] ^= 0xFF;
                            f.frames_affected += 1;
                        }
                    }
                }
                _ => {}
            }
        }
        n
    }

    /// Counts a frame ignored by a controller-loss fault.
    pub fn count_ignored(&mut self) {
        for f in self.faults.iter_mut() {
            if f.active_since.is_some() && f.spec.kind == FaultKind::ControllerLoss {
                f.frames_ignored += 1;
            }
        }
    }

    /// The log of the run so far.
    pub fn log(&self, _rate_hz: f64) -> FaultLog {
        FaultLog {
            faults: self
                .faults
                .iter()
                .map(|f| FaultReport {
                    name: f.spec.name.clone(),
                    kind: f.spec.kind.name().into(),
                    target: f.spec.target.clone(),
                    activations: f.activations,
                    active_steps: f.active_steps,
                    frames_affected: f.frames_affected,
                    frames_ignored: f.frames_ignored,
                })
                .collect(),
            events: self.events.clone(),
            events_not_listed: self.events_not_listed,
        }
    }
}
