//! Input expansion (a directory's `*.mcap`, or a `*`/`?` pattern on file names) and the
//! Hive partition names of recordings.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Whether `name` matches `pattern`, where `*` matches any run of characters (also empty)
/// and `?` exactly one character.
pub fn wildcard_match(pattern: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    let (mut pi, mut ni) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while ni < n.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == n[ni]) {
            pi += 1;
            ni += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some((pi, ni));
            pi += 1;
        } else if let Some((sp, sn)) = star {
            pi = sp + 1;
            ni = sn + 1;
            star = Some((sp, sn + 1));
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|c| *c == '*')
}

fn sorted_dir(dir: &Path, keep: impl Fn(&str) -> bool) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        if keep(&name) && e.path().is_file() {
            out.push(e.path());
        }
    }
    out.sort();
    Ok(out)
}

/// Expands each input: a directory gives all `*.mcap` files in it (not recursive), a path
/// whose file name holds `*` or `?` gives the matching files of its directory, anything else
/// is taken as it is (a missing file then fails in the status table). A URL is expanded
/// the same way in its store ([`remote_inputs`]). Sorted, de-duplicated per input.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, super::BatchError> {
    let mut out = Vec::new();
    for input in inputs {
        let text = input.to_string_lossy();
        if grapple_store::is_url(&text) {
            out.extend(remote_inputs(&text)?);
            continue;
        }
        let failed = |e| super::BatchError::Io(input.clone(), e);
        let name = input
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if input.is_dir() {
            out.extend(sorted_dir(input, |n| n.ends_with(".mcap")).map_err(failed)?);
        } else if name.contains(['*', '?']) {
            let dir = input
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            out.extend(sorted_dir(dir, |n| wildcard_match(&name, n)).map_err(failed)?);
        } else {
            out.push(input.clone());
        }
    }
    let mut seen = BTreeSet::new();
    out.retain(|p| seen.insert(p.clone()));
    Ok(out)
}

/// The recordings a URL names: an object ending in `.mcap` is itself; a prefix gives the
/// `*.mcap` objects directly under it; a last segment with `*` or `?` the objects of its
/// prefix that match. As printable URLs (no credentials, no query).
pub fn remote_inputs(url: &str) -> Result<Vec<PathBuf>, grapple_store::StoreError> {
    let (prefix, pattern) = match url.rsplit_once('/') {
        Some((head, last)) if last.contains(['*', '?']) => (head.to_string(), last.to_string()),
        _ if url.ends_with(".mcap") => {
            let remote = grapple_store::Remote::open(url)?;
            return Ok(vec![PathBuf::from(remote.url())]);
        }
        _ => (url.trim_end_matches('/').to_string(), "*.mcap".to_string()),
    };
    let base = grapple_store::Remote::open(&format!("{prefix}/"))?;
    let listed = base.list()?;
    let under = |url: &str| {
        url.strip_prefix(base.url().trim_end_matches('/'))
            .map(|r| r.trim_start_matches('/').to_string())
    };
    Ok(listed
        .iter()
        .map(|o| o.remote.url())
        .filter(|url| {
            under(url).is_some_and(|rel| !rel.contains('/') && wildcard_match(&pattern, &rel))
        })
        .map(PathBuf::from)
        .collect())
}

/// A Hive partition value for `name`: ASCII letters, digits, `.`, `_` and `-` are kept,
/// anything else is percent-encoded (UTF-8 bytes), as Hive and Spark escape paths.
pub fn partition_value(name: &str) -> String {
    let mut s = String::new();
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-') {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    if s.is_empty() { "_".into() } else { s }
}

/// Recording names (file stems as partition values) for `paths`, made unique by
/// appending `-2`, `-3`, ... to repeats.
pub fn recording_names(paths: &[PathBuf]) -> Vec<String> {
    let mut used = BTreeSet::new();
    paths
        .iter()
        .map(|p| {
            let base = partition_value(
                &p.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            );
            let mut name = base.clone();
            let mut k = 2;
            while !used.insert(name.clone()) {
                name = format!("{base}-{k}");
                k += 1;
            }
            name
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards() {
        assert!(wildcard_match("*.mcap", "a.mcap"));
        assert!(wildcard_match("run-??.mcap", "run-07.mcap"));
        assert!(!wildcard_match("run-??.mcap", "run-7.mcap"));
        assert!(wildcard_match("*", ""));
        assert!(wildcard_match("a*b*c", "aXbYbc"));
        assert!(!wildcard_match("a*b", "ac"));
        assert!(wildcard_match("seed*", "seed12.mcap"));
    }

    #[test]
    fn names_are_unique_and_escaped() {
        let n = recording_names(&["x/a.mcap".into(), "y/a.mcap".into(), "b c=1.mcap".into()]);
        assert_eq!(n, ["a", "a-2", "b%20c%3D1"]);
    }
}
