//! A fixed-bucket histogram of durations (ns), allocated once: record is O(1) and
//! allocation-free, percentiles are read from the buckets (upper bucket edge, so a reported
//! percentile is never below the true one by more than one bucket), min, max and mean exact.
//! Samples above the range (`buckets · bucket_ns`) are counted, not bucketed: a percentile
//! among them is reported as the exact maximum — an upper bound, not a measured figure — and
//! [`Percentiles`] says so (`range_us`, `above_range`, [`Percentiles::text`]).
//!
//! Single writer, any readers: the loop thread records with relaxed loads and stores (no
//! lock, no read-modify-write bus lock), and the status thread reads quantiles from the same
//! buckets while the loop runs — so the O(buckets) scan of a quantile never runs on the loop
//! thread. A reader may see a sample in the count but not yet in its bucket; quantiles read
//! during the run are figures for a status line, the summary reads them after the loop.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// Duration histogram with `buckets` buckets of `bucket_ns` and an overflow count.
#[derive(Debug)]
pub struct Histogram {
    bucket_ns: u64,
    counts: Box<[AtomicU64]>,
    overflow: AtomicU64,
    n: AtomicU64,
    sum_ns: AtomicU64,
    min_ns: AtomicU64,
    max_ns: AtomicU64,
}

/// `x += by` for the single writer.
#[inline]
fn bump(x: &AtomicU64, by: u64) {
    x.store(x.load(Relaxed).wrapping_add(by), Relaxed);
}

/// The figures of a [`Histogram`], µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Smallest, µs.
    pub min: f64,
    /// Mean, µs.
    pub mean: f64,
    /// 50th percentile, µs.
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// 99.9th percentile, µs.
    pub p999: f64,
    /// Largest, µs.
    pub max: f64,
    /// Top of the histogram's range, µs. Every bucket edge is at most this, so a percentile
    /// above it is one whose sample lies beyond the range: it is reported as `max`, an upper
    /// bound of the true value, which lies between `range_us` and `max`.
    pub range_us: f64,
    /// Samples above the range (not in any bucket).
    pub above_range: u64,
}

impl Percentiles {
    /// Whether `value_us` (one of the percentiles) lies beyond the range: then it is the
    /// maximum, not a figure read from the buckets.
    pub fn beyond_range(&self, value_us: f64) -> bool {
        value_us > self.range_us
    }

    /// A percentile as text: `12.3 µs`, or beyond the range `> 10000.0 µs (max 26800.0 µs)`.
    pub fn text(&self, value_us: f64) -> String {
        if self.beyond_range(value_us) {
            format!("> {:.1} µs (max {:.1} µs)", self.range_us, self.max)
        } else {
            format!("{value_us:.1} µs")
        }
    }

    /// One line when samples fell above the range (`what`: "wake-up latency"), else None.
    pub fn range_note(&self, what: &str) -> Option<String> {
        (self.above_range > 0).then(|| {
            format!(
                "{what}: {} of {} samples above the histogram's {:.1} µs range (max {:.1} µs); \
                 percentiles beyond it read the maximum",
                self.above_range, self.count, self.range_us, self.max
            )
        })
    }
}

impl Histogram {
    /// `buckets` buckets of `bucket_ns` each (range `buckets · bucket_ns`; above: overflow).
    pub fn new(bucket_ns: u64, buckets: usize) -> Self {
        Histogram {
            bucket_ns: bucket_ns.max(1),
            counts: (0..buckets.max(1)).map(|_| AtomicU64::new(0)).collect(),
            overflow: AtomicU64::new(0),
            n: AtomicU64::new(0),
            sum_ns: AtomicU64::new(0),
            min_ns: AtomicU64::new(u64::MAX),
            max_ns: AtomicU64::new(0),
        }
    }

    /// Adds one sample (one writer thread only).
    #[inline]
    pub fn record(&self, ns: u64) {
        let b = (ns / self.bucket_ns) as usize;
        match self.counts.get(b) {
            Some(c) => bump(c, 1),
            None => bump(&self.overflow, 1),
        }
        bump(&self.sum_ns, ns);
        if ns < self.min_ns.load(Relaxed) {
            self.min_ns.store(ns, Relaxed);
        }
        if ns > self.max_ns.load(Relaxed) {
            self.max_ns.store(ns, Relaxed);
        }
        bump(&self.n, 1);
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.n.load(Relaxed)
    }

    /// Top of the range, ns: samples at or above it are counted in the overflow.
    pub fn range_ns(&self) -> u64 {
        self.bucket_ns * self.counts.len() as u64
    }

    /// Samples above the range.
    pub fn above_range(&self) -> u64 {
        self.overflow.load(Relaxed)
    }

    /// Largest sample, ns (0 when empty).
    pub fn max_ns(&self) -> u64 {
        self.max_ns.load(Relaxed)
    }

    /// Mean, ns (0 when empty). The sum wraps after 584 years of latency: not a concern.
    pub fn mean_ns(&self) -> f64 {
        let n = self.count();
        if n == 0 {
            0.0
        } else {
            self.sum_ns.load(Relaxed) as f64 / n as f64
        }
    }

    /// The `q`-quantile (0 … 1), ns: the upper edge of the bucket holding the sample of rank
    /// ⌈q·n⌉, capped at the maximum (overflow samples report the maximum).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        let n = self.count();
        if n == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c.load(Relaxed);
            if seen >= rank {
                return ((i as u64 + 1) * self.bucket_ns).min(self.max_ns());
            }
        }
        self.max_ns()
    }

    /// Samples per interval of `edges_ns` (ascending): below the first edge, between each two,
    /// and at or above the last (the overflow with them); `edges_ns.len() + 1` counts. An
    /// edge inside a bucket counts the bucket below it when the bucket's lower edge is below
    /// it: read on the status thread, never the loop's.
    pub fn counts_below(&self, edges_ns: &[u64]) -> Vec<u64> {
        let mut out = vec![0u64; edges_ns.len() + 1];
        for (i, c) in self.counts.iter().enumerate() {
            let lower = i as u64 * self.bucket_ns;
            let k = edges_ns.partition_point(|&e| e <= lower);
            out[k] += c.load(Relaxed);
        }
        out[edges_ns.len()] += self.overflow.load(Relaxed);
        out
    }

    /// Min, mean, p50, p99, p99.9, max in µs.
    pub fn percentiles(&self) -> Percentiles {
        let us = |ns: u64| ns as f64 / 1000.0;
        let n = self.count();
        Percentiles {
            count: n,
            min: if n == 0 {
                0.0
            } else {
                us(self.min_ns.load(Relaxed))
            },
            mean: self.mean_ns() / 1000.0,
            p50: us(self.quantile_ns(0.5)),
            p99: us(self.quantile_ns(0.99)),
            p999: us(self.quantile_ns(0.999)),
            max: us(self.max_ns()),
            range_us: us(self.range_ns()),
            above_range: self.above_range(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1 … 1000 µs uniformly (each just below the whole µs) into `buckets` 1 µs buckets.
    fn uniform(buckets: usize) -> Histogram {
        let h = Histogram::new(1_000, buckets);
        for us in 1..=1000u64 {
            h.record(us * 1000 - 1);
        }
        h
    }

    #[test]
    fn percentiles_of_a_known_distribution() {
        // p50 = 500 µs, p99 = 990 µs, but the range is only 100 µs.
        let p = uniform(100).percentiles();
        assert_eq!(p.count, 1000);
        assert_eq!(p.min, 0.999);
        assert_eq!(p.max, 999.999);
        assert_eq!(
            p.p50, 999.999,
            "rank 500 is in the overflow: reported as the max"
        );
        let p = uniform(2_000).percentiles();
        assert_eq!(p.p50, 500.0);
        assert_eq!(p.p99, 990.0);
        assert_eq!(p.p999, 999.0);
        assert!((p.mean - 500.499).abs() < 1e-9);
    }

    #[test]
    fn empty_and_single() {
        let h = Histogram::new(100, 10);
        let empty = Percentiles {
            range_us: 1.0,
            ..Percentiles::default()
        };
        assert_eq!(h.percentiles(), empty);
        let h = Histogram::new(100, 10);
        h.record(250);
        let p = h.percentiles();
        assert_eq!((p.min, p.p50, p.p99, p.max), (0.25, 0.25, 0.25, 0.25));
    }

    /// Samples beyond the 10 ms range of the loop's histograms (100 ns × 100 000): the
    /// overflow count and the exact maximum are in the figures, a percentile among them reads
    /// the maximum and says it is beyond the range — never a figure that looks measured — and
    /// one in range is unchanged.
    #[test]
    fn samples_beyond_the_range_are_said_not_hidden() {
        let h = Histogram::new(100, 100_000);
        for _ in 0..980 {
            h.record(49_950);
        }
        for k in 0..20 {
            h.record(12_000_000 + k * 1_000_000);
        }
        let p = h.percentiles();
        assert_eq!(p.range_us, 10_000.0);
        assert_eq!(p.above_range, 20);
        assert_eq!(p.max, 31_000.0, "the exact largest sample");
        assert_eq!(p.p50, 50.0);
        assert!(!p.beyond_range(p.p50));
        assert_eq!(p.text(p.p50), "50.0 µs");
        assert_eq!(p.p99, 31_000.0, "rank 990 lies above the range");
        assert!(p.beyond_range(p.p99) && p.beyond_range(p.p999));
        assert_eq!(p.text(p.p99), "> 10000.0 µs (max 31000.0 µs)");
        let note = p.range_note("wake-up latency").unwrap();
        assert!(
            note.starts_with("wake-up latency: 20 of 1000 samples above the histogram's 10000.0 µs range (max 31000.0 µs)"),
            "{note}"
        );
        // At the range's edge a sample is already above it; below, it is in the last bucket.
        let h = Histogram::new(100, 100_000);
        h.record(9_999_999);
        assert_eq!(
            (h.above_range(), h.percentiles().range_note("x")),
            (0, None)
        );
        h.record(10_000_000);
        assert_eq!(h.above_range(), 1);
    }
}
