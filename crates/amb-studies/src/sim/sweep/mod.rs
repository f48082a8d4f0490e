//! Parameter sweeps: the cartesian product of `--set KEY=V1,V2,…` value lists, the split of
//! its variants into shards (`--shard K/N`: variants i with i mod N = K−1), the identity of a
//! sweep (a hash of its content) and the merge of shard outputs back into one table. Pure
//! bookkeeping; running the variants lives in `run` (this module's `run.rs`).
//!
//! Variant numbering: the first `--set` varies slowest (row-major, like nested loops in the
//! order given), so variant i of axes with lengths n₀…n_{m−1} has value index
//! jₐ = (i / ∏_{b>a} n_b) mod nₐ on axis a.

pub mod run;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};
use amb_rig::config::overrides::{self, Override};

/// One swept key and its values (TOML, as typed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// Dotted rig key.
    pub key: String,
    /// The values, in the order given.
    pub values: Vec<toml::Value>,
    /// The values as typed (what errors and rows show; absent in older files: then the
    /// values' TOML rendering).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub texts: Vec<String>,
}

impl Axis {
    /// Value `j` as typed.
    pub fn text(&self, j: usize) -> String {
        self.texts
            .get(j)
            .cloned()
            .unwrap_or_else(|| self.values[j].to_string())
    }
}

/// Parses `KEY=V1,V2,…` (scalar values; commas separate them).
pub fn parse_axis(text: &str) -> Result<Axis> {
    let (k, v) = text
        .split_once('=')
        .ok_or_else(|| Error::Usage(format!("--set `{text}`: expected KEY=V1,V2,…")))?;
    let key = k.trim().to_string();
    overrides::check_key(&key).map_err(|m| Error::Usage(format!("--set `{text}`: {m}")))?;
    let usage = |m: String| Error::Usage(format!("--set {key}: {m}"));
    let texts = v
        .split(',')
        .map(|s| overrides::flag_value(s.trim()).map_err(usage))
        .collect::<Result<Vec<_>>>()?;
    let values = texts
        .iter()
        .map(|s| overrides::parse_value(s).map_err(usage))
        .collect::<Result<Vec<_>>>()?;
    Ok(Axis { key, values, texts })
}

/// Parses every `--set KEY=V1,V2,…`; a key given twice is refused (its variants would be
/// run with one value and labelled with another).
pub fn parse_axes(texts: &[String]) -> Result<Vec<Axis>> {
    let mut axes: Vec<Axis> = Vec::with_capacity(texts.len());
    for t in texts {
        let axis = parse_axis(t)?;
        if axes.iter().any(|a| a.key == axis.key) {
            return Err(Error::Usage(format!(
                "--set {}: the key is given twice; give all its values in one --set {}=V1,V2,…",
                axis.key, axis.key
            )));
        }
        axes.push(axis);
    }
    Ok(axes)
}

/// Number of variants of the product (1 for no axes: the scenario as it is).
pub fn variant_count(axes: &[Axis]) -> usize {
    axes.iter().map(|a| a.values.len()).product()
}

/// The overrides of variant `index` (see the module doc for the numbering), as `--set`
/// flags of one value each.
pub fn variant(axes: &[Axis], index: usize) -> Vec<Override> {
    let mut rest = index;
    let mut out: Vec<Override> = Vec::with_capacity(axes.len());
    for axis in axes.iter().rev() {
        let n = axis.values.len();
        out.push(Override {
            key: axis.key.clone(),
            text: axis.text(rest % n),
            origin: overrides::Origin::Flag,
        });
        rest /= n;
    }
    out.reverse();
    out
}

/// `f` over `items` on up to `jobs` scoped threads (each pulls the next item), results in
/// the order of `items`. A panicking `f` panics the caller.
pub fn parallel_map<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(items.len()));
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else {
                    break;
                };
                let r = f(item);
                out.lock().unwrap_or_else(|e| e.into_inner()).push((i, r));
            });
        }
    });
    let mut out = out.into_inner().unwrap_or_else(|e| e.into_inner());
    out.sort_by_key(|p| p.0);
    out.into_iter().map(|p| p.1).collect()
}

/// A slice of a sweep: the `k`-th (1-based) of `n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1 … n.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// Parses `K/N` with 1 ≤ K ≤ N.
    pub fn parse(text: &str) -> Result<Shard> {
        let bad = || Error::Usage(format!("--shard `{text}`: expected K/N with 1 ≤ K ≤ N"));
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }

    /// Variant indices of this shard among `total`: i with i mod n = k − 1.
    pub fn indices(&self, total: usize) -> Vec<usize> {
        (self.k - 1..total).step_by(self.n).collect()
    }
}

/// What identifies a sweep: the same rig, scenario and axes give the same variants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepMeta {
    /// [`sweep_id`] of the rig, the scenario and the axes: what `merge` compares.
    pub id: String,
    /// Rig file as given (a label: `./hil/rsm.toml` and `hil/rsm.toml` are one sweep).
    pub rig: String,
    /// Scenario name (a label).
    pub scenario: String,
    /// Swept keys and values.
    pub axes: Vec<Axis>,
    /// Variants of the whole product.
    pub variants: usize,
}

/// The identity of a sweep, 16 hex digits: FNV-1a (64 bit) of the rig file's and the
/// scenario file's content as parsed TOML — every value, with the scenario's `[set]`
/// overrides of the rig; comments, layout and key order do not count, nor the paths the
/// files were given by — and of the axes (keys, values as typed, in order), which determine
/// the variant list. Shards of one sweep made on different machines have the same id; an
/// edited rig or scenario, or other values, give another.
///
/// FNV-1a is not a cryptographic hash: it tells accidents apart (two different sweeps share
/// an id with probability about 2⁻⁶⁴), not forgeries.
pub fn sweep_id(rig: &toml::Value, scenario: &toml::Value, axes: &[Axis]) -> String {
    // serde_json writes tables in key order (toml's map is sorted) and floats as the
    // shortest text that reads back to the same bits, so equal content gives equal bytes.
    let canonical = serde_json::json!({
        "rig": rig,
        "scenario": scenario,
        "axes": axes
            .iter()
            .map(|a| {
                let texts: Vec<String> = (0..a.values.len()).map(|j| a.text(j)).collect();
                serde_json::json!({ "key": a.key, "values": a.values, "texts": texts })
            })
            .collect::<Vec<_>>(),
    });
    format!("{:016x}", fnv1a_64(canonical.to_string().as_bytes()))
}

/// FNV-1a, 64 bit (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
fn fnv1a_64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// What happened in one variant, worst first when several apply (a diverged run that also
/// touched down is `non-finite`). `not-run` and `non-finite` fail the sweep; `touchdown` is
/// a result (the rotor reached a catcher bearing: see `contact_events` and the peaks).
/// Offline runs have no supervisor, so nothing trips there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Ran to the end without touching a catcher bearing.
    Ok,
    /// Ran to the end; the rotor touched a catcher bearing at least once.
    Touchdown,
    /// The plant state became NaN or infinite; the run stopped there.
    NonFinite,
    /// The plant refused a step for another reason (see `fault`); the run stopped there.
    Stopped,
    /// The variant did not start (its configuration or model was refused).
    NotRun,
}

impl Outcome {
    /// The word in `sweep.csv` and `sweep.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Ok => "ok",
            Outcome::Touchdown => "touchdown",
            Outcome::NonFinite => "non-finite",
            Outcome::Stopped => "stopped",
            Outcome::NotRun => "not-run",
        }
    }

    /// True for the outcomes that fail a sweep (exit 1).
    pub fn failed(self) -> bool {
        match self {
            Outcome::Ok | Outcome::Touchdown => false,
            Outcome::NonFinite | Outcome::Stopped | Outcome::NotRun => true,
        }
    }

    /// All outcomes, best first.
    pub const ALL: [Outcome; 5] = [
        Outcome::Ok,
        Outcome::Touchdown,
        Outcome::NonFinite,
        Outcome::Stopped,
        Outcome::NotRun,
    ];
}

/// One variant's summary row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Variant index in the product.
    pub variant: usize,
    /// The swept values, one per axis (TOML text).
    pub values: Vec<String>,
    /// What happened (the field to filter a sweep by).
    pub outcome: Outcome,
    /// Plant steps taken.
    pub steps: u64,
    /// Wall-clock time, s.
    pub wall_s: f64,
    /// Simulated / wall time.
    pub real_time_factor: f64,
    /// (sensor name, largest radius m).
    pub peak_displacement_m: Vec<(String, f64)>,
    /// Touchdown contacts begun.
    pub contact_events: u64,
    /// Why the run stopped early (or failed to start), if it did.
    pub fault: Option<String>,
}

/// `sweep.json`: the sweep, the shard it covers and its rows (ascending variant).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepFile {
    /// The sweep.
    pub sweep: SweepMeta,
    /// The shard of this file (1/1 for a whole or merged sweep).
    pub shard: Shard,
    /// Rows.
    pub rows: Vec<SweepRow>,
}

impl SweepFile {
    /// `sweep.csv`: one header line, one line per row; sensor columns from the first row.
    pub fn csv(&self) -> String {
        let sensors: Vec<&str> = self
            .rows
            .first()
            .map(|r| r.peak_displacement_m.iter().map(|p| p.0.as_str()).collect())
            .unwrap_or_default();
        let mut s = String::from("variant");
        for a in &self.sweep.axes {
            s.push(',');
            s.push_str(&a.key);
        }
        s.push_str(",steps,wall_s,real_time_factor");
        for n in &sensors {
            s.push_str(&format!(",peak_{n}_m"));
        }
        s.push_str(",contact_events,outcome,fault\n");
        for r in &self.rows {
            s.push_str(&r.variant.to_string());
            for v in &r.values {
                s.push(',');
                s.push_str(&csv_field(&amb_rig::config::overrides::plain(v)));
            }
            s.push_str(&format!(
                ",{},{:.4},{:.2}",
                r.steps, r.wall_s, r.real_time_factor
            ));
            for n in &sensors {
                let v = r
                    .peak_displacement_m
                    .iter()
                    .find(|p| p.0 == *n)
                    .map_or(f64::NAN, |p| p.1);
                s.push_str(&format!(",{v:e}"));
            }
            s.push_str(&format!(
                ",{},{},{}\n",
                r.contact_events,
                r.outcome.as_str(),
                csv_field(r.fault.as_deref().unwrap_or(""))
            ));
        }
        s
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Joins shard files of one sweep: all must have the same sweep id (and so the same axes and
/// variant count; the rig and scenario labels may differ), no variant may appear twice and
/// every variant 0 … variants−1 must be present. Returns the whole sweep (1/1), labelled as
/// the first input.
pub fn merge(parts: &[SweepFile]) -> Result<SweepFile> {
    let first = parts
        .first()
        .ok_or_else(|| Error::Usage("sweep merge: no inputs".into()))?;
    let mut seen = vec![false; first.sweep.variants];
    let mut rows = Vec::with_capacity(first.sweep.variants);
    for (i, p) in parts.iter().enumerate() {
        let same = p.sweep.id == first.sweep.id
            && p.sweep.axes == first.sweep.axes
            && p.sweep.variants == first.sweep.variants;
        if !same {
            return Err(Error::Usage(format!(
                "sweep merge: input {} is of another sweep (id {}, {} / {}) than input 1 \
                 (id {}, {} / {}): the rig's or the scenario's content, or the swept keys or \
                 values, differ",
                i + 1,
                p.sweep.id,
                p.sweep.rig,
                p.sweep.scenario,
                first.sweep.id,
                first.sweep.rig,
                first.sweep.scenario
            )));
        }
        for r in &p.rows {
            match seen.get_mut(r.variant) {
                None => {
                    return Err(Error::Usage(format!(
                        "sweep merge: variant {} out of range (sweep has {})",
                        r.variant, first.sweep.variants
                    )))
                }
                Some(true) => {
                    return Err(Error::Usage(format!(
                        "sweep merge: variant {} appears twice (input {})",
                        r.variant,
                        i + 1
                    )))
                }
                Some(s) => *s = true,
            }
            rows.push(r.clone());
        }
    }
    let missing: Vec<usize> = (0..seen.len()).filter(|&i| !seen[i]).collect();
    if !missing.is_empty() {
        let list: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
        return Err(Error::Usage(format!(
            "sweep merge: {} variant(s) missing: {}{}",
            missing.len(),
            list.join(", "),
            if missing.len() > 10 { ", …" } else { "" }
        )));
    }
    rows.sort_by_key(|r| r.variant);
    Ok(SweepFile {
        sweep: first.sweep.clone(),
        shard: Shard::ALL,
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes() -> Vec<Axis> {
        vec![
            parse_axis("inner_damping.log_decrement=0.05,0.1").unwrap(),
            parse_axis("amplifier.dead_zone = 0.05, 0.1, 0.2").unwrap(),
        ]
    }

    /// Row-major numbering: variant i = 3·j₀ + j₁ for axis lengths (2, 3).
    #[test]
    fn product_is_row_major() {
        let a = axes();
        assert_eq!(variant_count(&a), 6);
        assert_eq!(variant_count(&[]), 1);
        assert!(variant(&[], 0).is_empty());
        for i in 0..6 {
            let v = variant(&a, i);
            assert_eq!(v[0].value().unwrap(), a[0].values[i / 3]);
            assert_eq!(v[1].value().unwrap(), a[1].values[i % 3]);
            assert_eq!(v[1].key, "amplifier.dead_zone");
        }
        // All distinct.
        let all: Vec<_> = (0..6).map(|i| variant(&a, i)).collect();
        for i in 0..6 {
            for j in 0..i {
                assert_ne!(all[i], all[j]);
            }
        }
    }

    /// The shards K/N of any total partition 0 … total−1, each of size ⌈total/N⌉ or ⌊total/N⌋.
    #[test]
    fn shards_partition_the_variants() {
        for total in [0, 1, 5, 6, 17] {
            for n in 1..=7 {
                let mut all: Vec<usize> = (1..=n)
                    .flat_map(|k| {
                        let ix = Shard { k, n }.indices(total);
                        assert!(ix.len() == total / n || ix.len() == total.div_ceil(n));
                        assert!(ix.iter().all(|i| i % n == k - 1));
                        ix
                    })
                    .collect();
                all.sort();
                assert_eq!(all, (0..total).collect::<Vec<_>>());
            }
        }
        assert_eq!(Shard::parse("2/3").unwrap(), Shard { k: 2, n: 3 });
        for bad in ["0/3", "4/3", "1/0", "3", "a/b"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        assert!(parse_axis("novalue").is_err());
        assert!(parse_axis("=1,2").is_err());
    }

    /// Bare words are strings, as in `--set` of one value (`amplifier.type=ideal,linear`).
    #[test]
    fn bare_words_in_an_axis_are_strings() {
        let a = parse_axis("amplifier.type=ideal,linear,\"relay\"").unwrap();
        let s: Vec<&str> = a.values.iter().map(|v| v.as_str().unwrap()).collect();
        assert_eq!(s, ["ideal", "linear", "relay"]);
        assert_eq!(
            parse_axis("x=1.5,2").unwrap().values[0].as_float(),
            Some(1.5)
        );
        assert!(parse_axis("x=a b,c").is_err());
    }

    /// The same key twice is refused, not run with one value and labelled with the other.
    #[test]
    fn a_key_given_twice_is_refused() {
        let texts = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let e = parse_axes(&texts(&["a=1,2", "b=3", "a=3"])).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(
            e.to_string().contains("--set a: the key is given twice"),
            "{e}"
        );
        assert_eq!(parse_axes(&texts(&["a=1,2", "b=3"])).unwrap().len(), 2);
    }

    fn file(shard: Shard, variants: &[usize]) -> SweepFile {
        SweepFile {
            sweep: SweepMeta {
                id: "0123456789abcdef".into(),
                rig: "r.toml".into(),
                scenario: "s".into(),
                axes: axes(),
                variants: 6,
            },
            shard,
            rows: variants
                .iter()
                .map(|&v| SweepRow {
                    variant: v,
                    values: vec![],
                    outcome: Outcome::Ok,
                    steps: 1,
                    wall_s: 0.1,
                    real_time_factor: 10.0,
                    peak_displacement_m: vec![("upper".into(), 1e-6)],
                    contact_events: 0,
                    fault: None,
                })
                .collect(),
        }
    }

    #[test]
    fn parallel_map_keeps_the_order() {
        let v: Vec<u64> = (0..50).collect();
        for jobs in [1, 2, 7, 100] {
            assert_eq!(
                parallel_map(&v, jobs, |x| x * x),
                v.iter().map(|x| x * x).collect::<Vec<_>>()
            );
        }
        assert!(parallel_map(&[] as &[u8], 2, |x| *x).is_empty());
    }

    #[test]
    fn merge_checks_identity_duplicates_and_gaps() {
        let a = file(Shard { k: 1, n: 2 }, &[0, 2, 4]);
        let b = file(Shard { k: 2, n: 2 }, &[1, 3, 5]);
        let m = merge(&[b.clone(), a.clone()]).unwrap();
        assert_eq!(
            m.rows.iter().map(|r| r.variant).collect::<Vec<_>>(),
            (0..6).collect::<Vec<_>>()
        );
        assert_eq!(m.shard, Shard::ALL);
        let e = merge(&[a.clone(), a.clone()]).unwrap_err().to_string();
        assert!(e.contains("appears twice"), "{e}");
        let e = merge(std::slice::from_ref(&a)).unwrap_err().to_string();
        assert!(e.contains("3 variant(s) missing: 1, 3, 5"), "{e}");
        // Another id is another sweep, whatever the labels say; other labels with the same id
        // (`./hil/rsm.toml` vs `hil/rsm.toml`) are the same sweep.
        let mut other = b.clone();
        other.sweep.id = "fedcba9876543210".into();
        let e = merge(&[a.clone(), other]).unwrap_err().to_string();
        assert!(
            e.contains("input 2 is of another sweep (id fedcba9876543210, r.toml / s)"),
            "{e}"
        );
        let mut relabelled = b.clone();
        relabelled.sweep.rig = "./r.toml".into();
        assert_eq!(merge(&[a.clone(), relabelled]).unwrap(), m);
        assert!(merge(&[]).is_err());
        let csv = m.csv();
        assert_eq!(csv.lines().count(), 7);
        assert!(csv.starts_with(
            "variant,inner_damping.log_decrement,amplifier.dead_zone,steps,wall_s,real_time_factor,peak_upper_m,contact_events,outcome,fault\n"
        ));
        assert!(csv.lines().nth(1).unwrap().ends_with(",0,ok,"), "{csv}");
    }

    /// FNV-1a 64 test vectors (Fowler, Noll, Vo: the published table): "" → the offset
    /// basis, "a" → af63dc4c8601ec8c, "foobar" → 85944171f73967e8.
    #[test]
    fn fnv1a_matches_its_reference_vectors() {
        assert_eq!(fnv1a_64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a_64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a_64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    /// The id depends on the content only: comments, layout and key order do not change it;
    /// any value of the rig or the scenario, a swept value or its text, or the order of the
    /// axes does.
    #[test]
    fn sweep_id_is_of_the_content() {
        let toml = |t: &str| -> toml::Value { toml::from_str(t).unwrap() };
        let rig = toml("[loop]\nrate_hz = 5000.0\nsubsteps = 2\n[model]\nmodes = 8\n");
        let same =
            toml("# a comment\n[model]\nmodes   =   8\n\n[loop]\nsubsteps = 2\nrate_hz = 5e3\n");
        let sc = toml("[scenario]\nname = \"s\"\nduration_s = 1.0\n");
        let ax = axes();
        let id = sweep_id(&rig, &sc, &ax);
        assert_eq!(id.len(), 16);
        assert_eq!(sweep_id(&same, &sc, &ax), id);
        let edited = toml("[loop]\nrate_hz = 5000.0\nsubsteps = 3\n[model]\nmodes = 8\n");
        assert_ne!(sweep_id(&edited, &sc, &ax), id);
        let sc2 = toml("[scenario]\nname = \"s\"\nduration_s = 2.0\n");
        assert_ne!(sweep_id(&rig, &sc2, &ax), id);
        let swapped = vec![ax[1].clone(), ax[0].clone()];
        assert_ne!(sweep_id(&rig, &sc, &swapped), id);
        let other_values = vec![
            ax[0].clone(),
            parse_axis("amplifier.dead_zone=0.05,0.1").unwrap(),
        ];
        assert_ne!(sweep_id(&rig, &sc, &other_values), id);
        // Same value, other text: the rows would be labelled differently.
        let other_text = vec![
            ax[0].clone(),
            parse_axis("amplifier.dead_zone=0.050,0.1,0.2").unwrap(),
        ];
        assert_ne!(sweep_id(&rig, &sc, &other_text), id);
    }

    /// The outcome words are the serde names (one spelling in the CSV and the JSON).
    #[test]
    fn outcome_words_are_the_serde_names() {
        for o in Outcome::ALL {
            assert_eq!(serde_json::to_value(o).unwrap(), o.as_str());
        }
        assert!(!Outcome::Touchdown.failed() && Outcome::NonFinite.failed());
    }

    /// `sweep.json` keeps every float bit for bit: written and read back, each value is the
    /// same f64. Regression: without serde_json's `float_roundtrip` its parser rounds some
    /// decimals to a neighbour 1 ulp away (`0.000012205019459222505` read back as
    /// `…503`), so `sweep merge` changed a shard's peak.
    #[test]
    fn sweep_json_round_trips_floats_exactly() {
        let mut f = file(Shard::ALL, &[0]);
        let mut check = |x: f64| {
            f.rows[0].peak_displacement_m = vec![("upper".into(), x)];
            f.rows[0].wall_s = x;
            let back: SweepFile =
                serde_json::from_str(&serde_json::to_string_pretty(&f).unwrap()).unwrap();
            assert_eq!(
                back.rows[0].peak_displacement_m[0].1.to_bits(),
                x.to_bits(),
                "{x:e}"
            );
            assert_eq!(back.rows[0].wall_s.to_bits(), x.to_bits(), "{x:e}");
        };
        check(0.000012205019459222505);
        // A fixed sample of bit patterns across the finite range (xorshift64, seed 1).
        let mut state = 1u64;
        let mut n = 0;
        while n < 20_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let x = f64::from_bits(state);
            if x.is_finite() {
                check(x);
                n += 1;
            }
        }
    }
}
