//! Shards of a batch (docs/design.md section 19): `--shard I/N` takes the recordings whose
//! name hashes to `I` modulo `N` (FNV-1a, 64 bit, of the partition name), so a
//! recording's shard depends on its name alone: adding recordings to a campaign moves no
//! other, and every host computes the same split from the same listing. A shard writes
//! its partitions and `shards/shard-I-of-N.json`, its manifest, after them; `merge`
//! checks the manifests and writes the campaign tables over all of them.

use super::RecordingStatus;
use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::output::{PARAMETER_NAMES, PARAMETER_UNITS, ci95_covers_of};
use grapple_physics::identify::{Method, Physical, SummaryRow};
use std::path::PathBuf;

/// One share of a batch's inputs: `index` of `count`, both from `I/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Shards in all, at least 1.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N` with `0 <= I < N`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard {s:?}: expected I/N, e.g. 0/4"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|e| format!("shard {s:?}: {e}"))
        };
        let (index, count) = (parse(i)?, parse(n)?);
        if count == 0 || index >= count {
            return Err(format!("shard {s:?}: needs 0 <= I < N"));
        }
        Ok(Self { index, count })
    }
}

/// The hash that places a recording: FNV-1a, 64 bit.
pub const RULE: &str = "fnv1a64(recording name) mod N";

/// FNV-1a, 64 bit, of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Shard {
    /// Whether the recording named `name` (its partition value) is this shard's.
    pub fn takes(&self, name: &str) -> bool {
        fnv1a64(name.as_bytes()) % self.count as u64 == self.index as u64
    }

    /// The manifest's key under the batch's output, `shards/shard-I-of-N.json`.
    pub fn manifest_key(&self) -> String {
        format!("shards/shard-{}-of-{}.json", self.index, self.count)
    }
}

/// What a shard did, written after its partitions.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShardManifest {
    /// This shard.
    pub shard: usize,
    /// Shards in all.
    pub of: usize,
    /// How recordings are placed ([`RULE`]).
    pub rule: String,
    /// Recordings in the whole batch's listing.
    pub inputs: usize,
    /// This shard's recordings, in listing order.
    pub recordings: Vec<ShardRecording>,
}

/// One recording of a shard.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShardRecording {
    /// Its place in the whole batch's listing.
    pub index: usize,
    /// Its status line.
    pub status: RecordingStatus,
    /// Its Table 6 rows (none when it failed).
    pub rows: Option<Vec<RowRecord>>,
    /// Its partition files, `(key under the output, bytes)`.
    pub files: Vec<(String, u64)>,
}

/// A Table 6 row as a manifest keeps it (exact: floats round-trip through JSON).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RowRecord {
    method: Method,
    estimator: EstimatorKind,
    parameter: String,
    mean: Option<f64>,
    truth: Option<f64>,
    error_percent: Option<f64>,
    error_abs: Option<f64>,
    ci95: Option<f64>,
    ci95_covers: Option<String>,
    physical: Physical,
    physical_reason: Option<String>,
    nearest_physical: Option<f64>,
}

impl From<&SummaryRow> for RowRecord {
    fn from(r: &SummaryRow) -> Self {
        Self {
            method: r.method,
            estimator: r.estimator,
            parameter: r.parameter.to_string(),
            mean: Some(r.mean),
            truth: r.truth,
            error_percent: r.error_percent,
            error_abs: r.error_abs,
            ci95: r.ci95,
            ci95_covers: r.ci95_covers.map(str::to_string),
            physical: r.physical,
            physical_reason: r.physical_reason.clone(),
            nearest_physical: r.nearest_physical,
        }
    }
}

impl RowRecord {
    /// The row back, or why not (a parameter grapple does not name).
    pub fn to_row(&self) -> Result<SummaryRow, String> {
        let k = PARAMETER_NAMES
            .iter()
            .position(|p| *p == self.parameter)
            .ok_or_else(|| format!("unknown parameter {:?}", self.parameter))?;
        Ok(SummaryRow {
            method: self.method,
            estimator: self.estimator,
            parameter: PARAMETER_NAMES[k],
            unit: PARAMETER_UNITS[k],
            mean: self.mean.unwrap_or(f64::NAN),
            truth: self.truth,
            error_percent: self.error_percent,
            error_abs: self.error_abs,
            ci95: self.ci95,
            ci95_covers: self.ci95_covers.as_deref().and_then(ci95_covers_of),
            physical: self.physical,
            physical_reason: self.physical_reason.clone(),
            nearest_physical: self.nearest_physical,
        })
    }
}

/// Why shard manifests do not add up to one batch.
pub fn check_manifests(
    manifests: &[ShardManifest],
    exists: &dyn Fn(&str) -> Option<u64>,
) -> Result<(), String> {
    let Some(first) = manifests.first() else {
        return Err("no shard manifests under shards/".into());
    };
    let n = first.of;
    let mut seen = vec![false; n];
    for m in manifests {
        if m.of != n || m.inputs != first.inputs || m.rule != first.rule {
            return Err(format!(
                "shard {}/{} ({} inputs) does not match shard {}/{} ({} inputs)",
                m.shard, m.of, m.inputs, first.shard, first.of, first.inputs
            ));
        }
        match seen.get_mut(m.shard) {
            Some(s) if !*s => *s = true,
            _ => {
                return Err(format!(
                    "shard {}/{} is listed twice or out of range",
                    m.shard, n
                ));
            }
        }
    }
    let missing: Vec<String> = (0..n)
        .filter(|i| !seen[*i])
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(format!("shards not there: {}", missing.join(", ")));
    }
    let mut placed = vec![false; first.inputs];
    for r in manifests.iter().flat_map(|m| &m.recordings) {
        match placed.get_mut(r.index) {
            Some(p) if !*p => *p = true,
            _ => return Err(format!("recording {} is in two shards", r.status.recording)),
        }
        for (key, bytes) in &r.files {
            match exists(key) {
                Some(b) if b == *bytes => {}
                Some(b) => return Err(format!("{key}: {b} bytes, the manifest says {bytes}")),
                None => return Err(format!("{key}: listed in a manifest, not there")),
            }
        }
    }
    if let Some(i) = placed.iter().position(|p| !p) {
        return Err(format!("input {i} of {} is in no shard", first.inputs));
    }
    Ok(())
}

/// The key of a partition file, relative to the batch's output.
pub(crate) fn partition_key(table: &str, name: &str) -> String {
    format!("{table}/recording={name}/part-0.parquet")
}

/// Every partition file of `name` under `out`, `(key, bytes)`.
pub(crate) fn partition_files(out: &std::path::Path, name: &str) -> Vec<(String, u64)> {
    let Ok(dirs) = std::fs::read_dir(out) else {
        return Vec::new();
    };
    let mut files: Vec<(String, u64)> = dirs
        .flatten()
        .filter_map(|d| {
            let table = d.file_name().to_string_lossy().into_owned();
            let key = partition_key(&table, name);
            let size = std::fs::metadata(out.join(&key)).ok()?.len();
            Some((key, size))
        })
        .collect();
    files.sort();
    files
}

/// Where the shard manifests of a batch's output `out` are.
pub fn shards_dir(out: &std::path::Path) -> PathBuf {
    out.join("shards")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_is_the_published_function() {
        // The FNV test vectors: "" and "a" and "foobar".
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn every_name_is_in_exactly_one_shard() {
        let shards: Vec<Shard> = (0..4).map(|i| format!("{i}/4").parse().unwrap()).collect();
        for k in 0..200 {
            let name = format!("seed{k}");
            assert_eq!(shards.iter().filter(|s| s.takes(&name)).count(), 1);
        }
        assert!("4/4".parse::<Shard>().is_err());
        assert!("1/0".parse::<Shard>().is_err());
        assert!("x".parse::<Shard>().is_err());
    }
}
