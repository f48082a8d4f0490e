//! The excitation hook of the loop: a disturbance added to one sensor reading the controller
//! receives, for a commissioning measurement (`amb-hil commission sensitivity`, ISO 14839-3).
//!
//! An [`Injection`] is a schedule of segments, one axis at a time: during segment j the
//! reading `values.displacement_m[reading]` of its axis gets d = signal[(step − start) mod
//! period] added after the plant's outputs and the sensor faults, just before encoding — the
//! summing point of ISO 14839-3, fig. 1: what the controller receives is the sensor signal
//! plus the excitation. The loop records, per step of a segment, the value sent (the output
//! of the sensitivity G_s = output / input; the input is the table itself), and over every
//! segment the largest |displacement| of any reading without the excitation and the largest
//! |control current| commanded, so the caller can check the linear range and zone A.
//!
//! Everything is sized in [`Injection::new`]; [`Injection::apply`] indexes preallocated
//! slices: no allocation, no lock, no logging, bounded work (one addition and a few compares
//! per step).

use crate::plant::AxisCommand;

/// One axis's turn: the excitation goes into `reading` from step `start` for the
/// injection's segment length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// Index into `EmulatorValues::displacement_m` (2·sensor + 0 for x, + 1 for y).
    pub reading: usize,
    /// First plant step of the segment.
    pub start_step: u64,
}

/// A schedule of excitation segments and what the loop recorded during them.
#[derive(Debug, Clone)]
pub struct Injection {
    signal_m: Box<[f64]>,
    segments: Box<[Segment]>,
    segment_len: usize,
    sent_m: Box<[f64]>,
    peak_plant_m: f64,
    peak_control_a: f64,
    recorded: usize,
}

impl Injection {
    /// `signal_m`: one period of the excitation, m (non-empty); `segments`: in order of start
    /// step, each `segment_len` steps long and not overlapping the next. Returns `None` when
    /// these conditions fail.
    pub fn new(signal_m: Vec<f64>, segments: Vec<Segment>, segment_len: usize) -> Option<Self> {
        let ordered = segments
            .windows(2)
            .all(|w| w[0].start_step + segment_len as u64 <= w[1].start_step);
        if signal_m.is_empty() || segment_len == 0 || !ordered {
            return None;
        }
        let n = segments.len() * segment_len;
        Some(Injection {
            signal_m: signal_m.into(),
            segments: segments.into(),
            segment_len,
            sent_m: vec![0.0; n].into(),
            peak_plant_m: 0.0,
            peak_control_a: 0.0,
            recorded: 0,
        })
    }

    /// One period of the excitation, m.
    pub fn signal_m(&self) -> &[f64] {
        &self.signal_m
    }

    /// The segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Steps per segment.
    pub fn segment_len(&self) -> usize {
        self.segment_len
    }

    /// The step after the last segment.
    pub fn end_step(&self) -> u64 {
        self.segments
            .last()
            .map_or(0, |s| s.start_step + self.segment_len as u64)
    }

    /// The readings sent during segment `j` (excitation included), m, one per step.
    pub fn sent_m(&self, j: usize) -> &[f64] {
        &self.sent_m[j * self.segment_len..(j + 1) * self.segment_len]
    }

    /// The excitation of step `i` of a segment, m.
    pub fn input_m(&self, i: usize) -> f64 {
        self.signal_m[i % self.signal_m.len()]
    }

    /// Largest |reading| without the excitation over all segments, m.
    pub fn peak_plant_m(&self) -> f64 {
        self.peak_plant_m
    }

    /// Largest |control current| commanded over all segments, A.
    pub fn peak_control_a(&self) -> f64 {
        self.peak_control_a
    }

    /// Steps recorded so far (all segments together).
    pub fn recorded(&self) -> usize {
        self.recorded
    }

    /// At plant step `step`: adds the excitation to its reading in `displacement_m` (if a
    /// segment is on) and records. `commands`: what the plant applied this step.
    /// Allocation-free.
    #[inline]
    pub fn apply(&mut self, step: u64, displacement_m: &mut [f64], commands: &[AxisCommand]) {
        // Segments are ordered; a binary search is bounded (log n) work.
        let j = self.segments.partition_point(|s| s.start_step <= step);
        if j == 0 {
            return;
        }
        let seg = self.segments[j - 1];
        let i = (step - seg.start_step) as usize;
        if i >= self.segment_len || seg.reading >= displacement_m.len() {
            return;
        }
        for &x in displacement_m.iter() {
            self.peak_plant_m = self.peak_plant_m.max(x.abs());
        }
        for c in commands {
            self.peak_control_a = self.peak_control_a.max(c.control_a.abs());
        }
        let d = self.signal_m[i % self.signal_m.len()];
        displacement_m[seg.reading] += d;
        self.sent_m[(j - 1) * self.segment_len + i] = displacement_m[seg.reading];
        self.recorded += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The excitation lands on the segment's reading only, in its steps only, periodic in
    /// the table; the recording is the sent value, the peaks exclude the excitation.
    #[test]
    fn adds_to_one_reading_per_segment() {
        let seg = |reading, start_step| Segment {
            reading,
            start_step,
        };
        let mut inj = Injection::new(vec![1.0, 2.0, 3.0], vec![seg(1, 10), seg(2, 20)], 5)
            .expect("valid schedule");
        for step in 0..30u64 {
            let mut v = [0.5, 0.5, -0.25, 0.0];
            let cmd = |c| AxisCommand {
                bias_a: 3.0,
                control_a: c,
            };
            inj.apply(step, &mut v, &[cmd(0.1), cmd(-0.7)]);
            let on = |r: usize, s0: u64| r < 4 && (s0..s0 + 5).contains(&step);
            for (r, x) in v.iter().enumerate() {
                let base = [0.5, 0.5, -0.25, 0.0][r];
                let d = if on(r, if r == 1 { 10 } else { 20 }) && (r == 1 || r == 2) {
                    let s0 = if r == 1 { 10 } else { 20 };
                    [1.0, 2.0, 3.0][((step - s0) % 3) as usize]
                } else {
                    0.0
                };
                assert_eq!(*x, base + d, "step {step} reading {r}");
            }
        }
        assert_eq!(inj.recorded(), 10);
        assert_eq!(inj.sent_m(0), &[1.5, 2.5, 3.5, 1.5, 2.5]);
        assert_eq!(inj.sent_m(1), &[0.75, 1.75, 2.75, 0.75, 1.75]);
        assert_eq!(inj.peak_plant_m(), 0.5);
        assert_eq!(inj.peak_control_a(), 0.7);
        assert_eq!(inj.end_step(), 25);
    }

    #[test]
    fn refuses_overlapping_or_empty_schedules() {
        let seg = |start_step| Segment {
            reading: 0,
            start_step,
        };
        assert!(Injection::new(vec![1.0], vec![seg(0), seg(3)], 5).is_none());
        assert!(Injection::new(vec![], vec![seg(0)], 5).is_none());
        assert!(Injection::new(vec![1.0], vec![seg(0)], 0).is_none());
    }
}
