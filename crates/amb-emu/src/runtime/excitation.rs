//! The excitation hook of the loop: a disturbance added to one sensor reading the controller
//! receives, for a commissioning measurement (`amb-hil commission sensitivity`, ISO 14839-3).
//!
//! An [`Injection`] is a schedule of segments, one axis and one table at a time: during
//! segment j (`len` steps from `start_step`) the reading `values.displacement_m[reading]` of
//! its axis gets d = table[(step − start) mod table length] added after the plant's outputs
//! and the sensor faults, just before encoding — the summing point of ISO 14839-3, fig. 1:
//! what the controller receives is the sensor signal plus the excitation. A multisine or a
//! chirp is one table (one period) shared by every axis's segment; a stepped sine is one
//! table per frequency (a block of whole periods), a segment per axis and frequency. The
//! tables are stored one after the other in one slice.
//!
//! The loop records, per step of a segment, the value sent (the output of the sensitivity
//! G_s = output / input; the input is the table itself), and per segment the largest
//! |displacement| of any reading without the excitation and the largest |control current|
//! commanded, so the caller can check the linear range and zone A per segment (per frequency
//! for a stepped sine).
//!
//! Everything is sized in [`Injection::new`]; [`Injection::apply`] indexes preallocated
//! slices: no allocation, no lock, no logging, bounded work (a binary search over the
//! segments, one addition and a few compares per reading and axis per step).

use amb_core::plant::AxisCommand;

/// One axis's turn with one table: the excitation `table` goes into `reading` for `len`
/// steps from step `start_step`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// Index into `EmulatorValues::displacement_m` (2·sensor + 0 for x, + 1 for y).
    pub reading: usize,
    /// First plant step of the segment.
    pub start_step: u64,
    /// Steps in the segment (> 0).
    pub len: usize,
    /// Which of the injection's tables (index into the `tables_m` given to [`Injection::new`]).
    pub table: usize,
}

/// A schedule of excitation segments and what the loop recorded during them.
#[derive(Debug, Clone)]
pub struct Injection {
    /// Every table, one after the other, m.
    tables_m: Box<[f64]>,
    /// Per table: (offset into `tables_m`, length).
    table_spans: Box<[(usize, usize)]>,
    segments: Box<[Segment]>,
    /// Per segment: offset of its recording in `sent_m`.
    sent_at: Box<[usize]>,
    sent_m: Box<[f64]>,
    peak_plant_m: Box<[f64]>,
    peak_control_a: Box<[f64]>,
    recorded: usize,
}

impl Injection {
    /// `tables_m`: the excitation tables, m (each non-empty, one period or block each);
    /// `segments`: in order of start step, each non-empty, naming an existing table and not
    /// overlapping the next. Returns `None` when these conditions fail.
    pub fn new(tables_m: Vec<Vec<f64>>, segments: Vec<Segment>) -> Option<Self> {
        let ordered = segments
            .windows(2)
            .all(|w| w[0].start_step + w[0].len as u64 <= w[1].start_step);
        let valid = segments
            .iter()
            .all(|s| s.len > 0 && s.table < tables_m.len());
        if segments.is_empty() || tables_m.iter().any(Vec::is_empty) || !ordered || !valid {
            return None;
        }
        let mut table_spans = Vec::with_capacity(tables_m.len());
        let mut offset = 0;
        for t in &tables_m {
            table_spans.push((offset, t.len()));
            offset += t.len();
        }
        let mut sent_at = Vec::with_capacity(segments.len());
        let mut n = 0;
        for s in &segments {
            sent_at.push(n);
            n += s.len;
        }
        Some(Injection {
            tables_m: tables_m.concat().into(),
            table_spans: table_spans.into(),
            sent_at: sent_at.into(),
            sent_m: vec![0.0; n].into(),
            peak_plant_m: vec![0.0; segments.len()].into(),
            peak_control_a: vec![0.0; segments.len()].into(),
            segments: segments.into(),
            recorded: 0,
        })
    }

    /// Table `t`, m.
    pub fn table_m(&self, t: usize) -> &[f64] {
        let (o, n) = self.table_spans[t];
        &self.tables_m[o..o + n]
    }

    /// The segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The step after the last segment.
    pub fn end_step(&self) -> u64 {
        self.segments
            .last()
            .map_or(0, |s| s.start_step + s.len as u64)
    }

    /// The readings sent during segment `j` (excitation included), m, one per step.
    pub fn sent_m(&self, j: usize) -> &[f64] {
        let o = self.sent_at[j];
        &self.sent_m[o..o + self.segments[j].len]
    }

    /// The excitation of step `i` of segment `j`, m.
    pub fn input_m(&self, j: usize, i: usize) -> f64 {
        let t = self.table_m(self.segments[j].table);
        t[i % t.len()]
    }

    /// Largest |reading| without the excitation over all segments, m.
    pub fn peak_plant_m(&self) -> f64 {
        self.peak_plant_m.iter().fold(0.0, |m, &x| m.max(x))
    }

    /// Largest |control current| commanded over all segments, A.
    pub fn peak_control_a(&self) -> f64 {
        self.peak_control_a.iter().fold(0.0, |m, &x| m.max(x))
    }

    /// Largest |reading| without the excitation during segment `j`, m.
    pub fn segment_peak_plant_m(&self, j: usize) -> f64 {
        self.peak_plant_m[j]
    }

    /// Largest |control current| commanded during segment `j`, A.
    pub fn segment_peak_control_a(&self, j: usize) -> f64 {
        self.peak_control_a[j]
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
        let j = j - 1;
        let seg = self.segments[j];
        let i = (step - seg.start_step) as usize;
        if i >= seg.len || seg.reading >= displacement_m.len() {
            return;
        }
        let mut peak = self.peak_plant_m[j];
        for &x in displacement_m.iter() {
            peak = peak.max(x.abs());
        }
        self.peak_plant_m[j] = peak;
        let mut peak = self.peak_control_a[j];
        for c in commands {
            peak = peak.max(c.control_a.abs());
        }
        self.peak_control_a[j] = peak;
        let (o, n) = self.table_spans[seg.table];
        let d = self.tables_m[o + i % n];
        displacement_m[seg.reading] += d;
        self.sent_m[self.sent_at[j] + i] = displacement_m[seg.reading];
        self.recorded += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(reading: usize, start_step: u64, len: usize, table: usize) -> Segment {
        Segment {
            reading,
            start_step,
            len,
            table,
        }
    }

    /// The excitation lands on the segment's reading only, in its steps only, periodic in
    /// the table; the recording is the sent value, the peaks exclude the excitation.
    #[test]
    fn adds_to_one_reading_per_segment() {
        let mut inj = Injection::new(
            vec![vec![1.0, 2.0, 3.0]],
            vec![seg(1, 10, 5, 0), seg(2, 20, 5, 0)],
        )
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

    /// Several tables, segments of different lengths: each segment plays its own table from
    /// its start, records into its own slice, and keeps its own peaks.
    #[test]
    fn each_segment_plays_its_own_table() {
        let tables = vec![vec![1.0, -1.0], vec![10.0, 20.0, 30.0]];
        let mut inj = Injection::new(
            tables,
            vec![seg(0, 2, 3, 1), seg(0, 5, 4, 0), seg(1, 9, 2, 1)],
        )
        .expect("valid schedule");
        for step in 0..12u64 {
            let mut v = [0.0, 0.0];
            let plant = if step < 5 { 0.25 } else { -0.5 };
            v[0] = plant;
            let c = AxisCommand {
                bias_a: 3.0,
                control_a: step as f64 * 0.1,
            };
            inj.apply(step, &mut v, &[c]);
        }
        assert_eq!(inj.sent_m(0), &[10.25, 20.25, 30.25]);
        assert_eq!(inj.sent_m(1), &[0.5, -1.5, 0.5, -1.5]);
        assert_eq!(inj.sent_m(2), &[10.0, 20.0]);
        assert_eq!(inj.input_m(1, 3), -1.0);
        assert_eq!(inj.input_m(2, 4), 20.0);
        assert_eq!(inj.table_m(1), &[10.0, 20.0, 30.0]);
        assert_eq!(inj.segment_peak_plant_m(0), 0.25);
        assert_eq!(inj.segment_peak_plant_m(1), 0.5);
        assert!((inj.segment_peak_control_a(1) - 0.8).abs() < 1e-12);
        assert!((inj.peak_control_a() - 1.0).abs() < 1e-12);
        assert_eq!(inj.recorded(), 9);
        assert_eq!(inj.end_step(), 11);
    }

    #[test]
    fn refuses_overlapping_or_empty_schedules() {
        let one = || vec![vec![1.0]];
        assert!(Injection::new(one(), vec![seg(0, 0, 5, 0), seg(0, 3, 5, 0)]).is_none());
        assert!(Injection::new(vec![vec![]], vec![seg(0, 0, 5, 0)]).is_none());
        assert!(Injection::new(one(), vec![seg(0, 0, 0, 0)]).is_none());
        assert!(Injection::new(one(), vec![seg(0, 0, 5, 1)]).is_none());
        assert!(Injection::new(one(), vec![]).is_none());
    }
}
