//! Parameter sweeps: the cartesian product of `--set KEY=V1,V2,…` value lists, the split of
//! its variants into shards (`--shard K/N`: variants i with i mod N = K−1) and the merge of
//! shard outputs back into one table. Pure bookkeeping; running the variants lives in
//! `cli::sweep`.
//!
//! Variant numbering: the first `--set` varies slowest (row-major, like nested loops in the
//! order given), so variant i of axes with lengths n₀…n_{m−1} has value index
//! jₐ = (i / ∏_{b>a} n_b) mod nₐ on axis a.

use serde::{Deserialize, Serialize};

use crate::config::overrides::{self, Override};
use crate::{Error, Result};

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
    let texts: Vec<String> = v.split(',').map(|s| s.trim().to_string()).collect();
    let values = texts
        .iter()
        .map(|s| overrides::parse_value(s).map_err(|m| Error::Usage(format!("--set {key}: {m}"))))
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
    /// Rig file as given.
    pub rig: String,
    /// Scenario name.
    pub scenario: String,
    /// Swept keys and values.
    pub axes: Vec<Axis>,
    /// Variants of the whole product.
    pub variants: usize,
}

/// One variant's summary row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Variant index in the product.
    pub variant: usize,
    /// The swept values, one per axis (TOML text).
    pub values: Vec<String>,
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
        s.push_str(",contact_events,fault\n");
        for r in &self.rows {
            s.push_str(&r.variant.to_string());
            for v in &r.values {
                s.push(',');
                s.push_str(&csv_field(&crate::config::overrides::plain(v)));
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
                ",{},{}\n",
                r.contact_events,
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

/// Joins shard files of one sweep: all must have the same `SweepMeta`, no variant may appear
/// twice and every variant 0 … variants−1 must be present. Returns the whole sweep (1/1).
pub fn merge(parts: &[SweepFile]) -> Result<SweepFile> {
    let first = parts
        .first()
        .ok_or_else(|| Error::Usage("sweep merge: no inputs".into()))?;
    let mut seen = vec![false; first.sweep.variants];
    let mut rows = Vec::with_capacity(first.sweep.variants);
    for (i, p) in parts.iter().enumerate() {
        if p.sweep != first.sweep {
            return Err(Error::Usage(format!(
                "sweep merge: input {} is of another sweep (rig, scenario, keys, values or \
                 variant count differ from input 1)",
                i + 1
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
        let mut other = b.clone();
        other.sweep.scenario = "t".into();
        let e = merge(&[a.clone(), other]).unwrap_err().to_string();
        assert!(e.contains("another sweep"), "{e}");
        assert!(merge(&[]).is_err());
        let csv = m.csv();
        assert_eq!(csv.lines().count(), 7);
        assert!(csv.starts_with(
            "variant,inner_damping.log_decrement,amplifier.dead_zone,steps,wall_s,real_time_factor,peak_upper_m,contact_events,fault\n"
        ));
    }
}
