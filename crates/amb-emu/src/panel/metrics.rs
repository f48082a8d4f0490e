//! `GET /metrics`: the loop's counters in the Prometheus text format, read from [`Live`] at
//! each scrape by a `prometheus-client` collector (the loop never touches a metric).

use std::sync::atomic::Ordering::Relaxed;
use std::sync::Arc;

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeMetric, MetricEncoder, NoLabelSet};
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::metrics::MetricType;
use prometheus_client::registry::Registry;

use crate::runtime::histogram::Histogram;
use crate::runtime::Live;
use crate::supervision::TripCause;

/// Bucket edges of the duration histograms, s.
const EDGES_S: [f64; 13] = [
    1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2,
];

/// The registry with the loop's collector.
pub struct Metrics {
    registry: Registry,
}

impl Metrics {
    pub fn new(live: Arc<Live>) -> Metrics {
        let mut registry = Registry::with_prefix("amb_hil");
        registry.register_collector(Box::new(LoopCollector { live }));
        Metrics { registry }
    }

    /// The text exposition.
    pub fn text(&self) -> String {
        let mut out = String::new();
        // Writing into a String does not fail.
        let _ = prometheus_client::encoding::text::encode(&mut out, &self.registry);
        out
    }
}

#[derive(Debug)]
struct LoopCollector {
    live: Arc<Live>,
}

/// A histogram read off one of the loop's [`Histogram`]s.
#[derive(Debug)]
struct Buckets {
    sum_s: f64,
    count: u64,
    /// (upper edge s, samples in the bucket), not cumulative; the last edge is +∞ (f64::MAX).
    buckets: Vec<(f64, u64)>,
}

impl Buckets {
    fn of(h: &Histogram) -> Buckets {
        let edges_ns: Vec<u64> = EDGES_S.iter().map(|e| (e * 1e9) as u64).collect();
        let counts = h.counts_below(&edges_ns);
        let mut buckets: Vec<(f64, u64)> = EDGES_S
            .iter()
            .copied()
            .zip(counts.iter().copied())
            .collect();
        // The encoder writes "+Inf" for the bound f64::MAX (as its own histograms end).
        buckets.push((f64::MAX, counts[EDGES_S.len()]));
        Buckets {
            sum_s: h.mean_ns() * h.count() as f64 / 1e9,
            count: counts.iter().sum(),
            buckets,
        }
    }
}

impl EncodeMetric for Buckets {
    fn encode(&self, mut encoder: MetricEncoder) -> Result<(), std::fmt::Error> {
        encoder.encode_histogram::<NoLabelSet>(self.sum_s, self.count, &self.buckets, None)
    }
    fn metric_type(&self) -> MetricType {
        MetricType::Histogram
    }
}

impl Collector for LoopCollector {
    fn encode(&self, mut enc: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let l = &self.live;
        let counter = |enc: &mut DescriptorEncoder, name: &str, help: &str, v: u64| {
            let c = ConstCounter::new(v);
            let m = enc.encode_descriptor(name, help, None, c.metric_type())?;
            c.encode(m)
        };
        counter(
            &mut enc,
            "steps",
            "Loop periods done.",
            l.steps.load(Relaxed),
        )?;
        counter(
            &mut enc,
            "overruns",
            "Periods that missed their deadline.",
            l.overruns.load(Relaxed),
        )?;
        counter(
            &mut enc,
            "touchdown_contacts",
            "Touchdown contact onsets (per catcher, at step ends).",
            l.contacts.load(Relaxed),
        )?;
        {
            let mut fam = enc.encode_descriptor(
                "frames",
                "CAN frames by outcome.",
                None,
                MetricType::Counter,
            )?;
            for (outcome, v) in [
                ("received", l.frames_in.load(Relaxed)),
                ("sent", l.frames_out.load(Relaxed)),
                ("rejected", l.bad_frames.load(Relaxed)),
                ("kernel_dropped", l.kernel_drops.load(Relaxed)),
            ] {
                let labels = [("outcome", outcome)];
                ConstCounter::new(v).encode(fam.encode_family(&labels)?)?;
            }
        }
        {
            let mut fam = enc.encode_descriptor(
                "trips",
                "Supervision trips by cause.",
                None,
                MetricType::Counter,
            )?;
            for cause in TripCause::ALL.into_iter().skip(1) {
                let labels = [("cause", cause.name())];
                let v = l.trips_by_cause[cause as usize].load(Relaxed);
                ConstCounter::new(v).encode(fam.encode_family(&labels)?)?;
            }
        }
        for (name, help, h) in [
            (
                "wakeup_latency_seconds",
                "Wake-up latency of the loop (real time).",
                &l.latency,
            ),
            ("compute_seconds", "Work of one period.", &l.compute),
            (
                "loop_delay_seconds",
                "End-to-end loop delay tau: loop frame sent to the command answering it seen.",
                &l.loop_delay,
            ),
        ] {
            let b = Buckets::of(h);
            let m = enc.encode_descriptor(name, help, None, b.metric_type())?;
            b.encode(m)?;
        }
        {
            // rate() of it is the bus load (1 = 100 %).
            let c = ConstCounter::new(l.wire_ns.load(Relaxed) as f64 / 1e9);
            let m = enc.encode_descriptor(
                "bus_wire_seconds",
                "Worst-case time on the wire of the CAN frames received and sent.",
                None,
                c.metric_type(),
            )?;
            c.encode(m)?;
        }
        let gauge_f = |enc: &mut DescriptorEncoder, name: &str, help: &str, v: f64| {
            let g = ConstGauge::new(v);
            let m = enc.encode_descriptor(name, help, None, g.metric_type())?;
            g.encode(m)
        };
        gauge_f(
            &mut enc,
            "supervisor_state",
            "Supervisor state: 0 waiting, 1 armed, 2 tripped, 3 rearming.",
            f64::from(l.supervisor.load(Relaxed)),
        )?;
        gauge_f(
            &mut enc,
            "speed_hertz",
            "Rotor speed.",
            f64::from_bits(l.speed_hz_bits.load(Relaxed)),
        )?;
        gauge_f(
            &mut enc,
            "speed_command_hertz",
            "The drive's speed command.",
            f64::from_bits(l.speed_command_hz_bits.load(Relaxed)),
        )?;
        Ok(())
    }
}
