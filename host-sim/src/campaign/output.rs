//! Campaign output directories: `runs.csv`, `summary.json`, `campaign.json` (what the
//! directory holds: campaign, fingerprint, run range, shard) and `plots/`.
//!
//! A directory is always built under a temporary name beside its final one
//! (`.NAME.tmp-PID`) and renamed when every file is written, so a directory with the final name
//! is complete; an interrupted run leaves only a dot-named temporary directory, which `merge`
//! ignores. Shards are named `shard-00003-of-00016` (index from 0).

use super::run::summarize;
use super::table::{Meta, Table};
use std::path::{Path, PathBuf};

/// The name of shard `i` of `n`.
pub fn shard_name(i: u32, n: u32) -> String {
    format!("shard-{i:05}-of-{n:05}")
}

/// The runs `first..end` of shard `i` of `n` over `runs` runs (contiguous, sizes differ by 1
/// at most).
pub fn shard_range(runs: u64, i: u32, n: u32) -> (u64, u64) {
    let f = |k: u64| ((k as u128 * runs as u128) / n as u128) as u64;
    (f(i as u64), f(i as u64 + 1))
}

fn io(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

/// Write `runs.csv`.
pub fn write_table(path: &Path, t: &Table) -> Result<(), String> {
    let mut w = csv::Writer::from_path(path).map_err(|e| io(path, e))?;
    w.write_record(&t.header).map_err(|e| io(path, e))?;
    for r in &t.rows {
        w.write_record(r).map_err(|e| io(path, e))?;
    }
    w.flush().map_err(|e| io(path, e))
}

/// Read `runs.csv`.
pub fn read_table(path: &Path) -> Result<Table, String> {
    let mut r = csv::Reader::from_path(path).map_err(|e| io(path, e))?;
    let header = r
        .headers()
        .map_err(|e| io(path, e))?
        .iter()
        .map(String::from)
        .collect();
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| io(path, e))?;
        rows.push(rec.iter().map(String::from).collect());
    }
    Ok(Table { header, rows })
}

/// Read `campaign.json`.
pub fn read_meta(dir: &Path) -> Result<Meta, String> {
    let p = dir.join("campaign.json");
    let text = std::fs::read_to_string(&p).map_err(|e| io(&p, e))?;
    serde_json::from_str(&text).map_err(|e| io(&p, e))
}

/// A temporary sibling of `fin` (same parent, so the rename stays on one file system).
fn temp_sibling(fin: &Path) -> PathBuf {
    let name = fin
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "campaign".into());
    let parent = fin.parent().filter(|p| !p.as_os_str().is_empty());
    let tmp = format!(".{name}.tmp-{}", std::process::id());
    match parent {
        Some(p) => p.join(tmp),
        None => PathBuf::from(tmp),
    }
}

/// True when `dir` is absent or an empty directory (a complete output may go there).
pub fn is_free(dir: &Path) -> bool {
    match std::fs::read_dir(dir) {
        Ok(mut it) => it.next().is_none(),
        Err(_) => !dir.exists(),
    }
}

/// Write a complete output directory at `fin` (runs.csv, summary.json, campaign.json and, with
/// `plots`, plots/, and the `extra` files) through a temporary sibling renamed at the end. `fin` must be absent or
/// empty. A plotting failure does not lose the data: the directory is completed without the
/// plots and the error is returned after the rename.
pub fn write_dir(
    fin: &Path,
    meta: &Meta,
    t: &Table,
    plots: bool,
    extra: &[(&str, String)],
) -> Result<(), String> {
    if !is_free(fin) {
        return Err(format!(
            "{}: exists and is not empty; remove it or choose another --out",
            fin.display()
        ));
    }
    if let Some(p) = fin.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(p).map_err(|e| io(p, e))?;
    }
    let tmp = temp_sibling(fin);
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
    }
    let result = (|| {
        std::fs::create_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
        write_table(&tmp.join("runs.csv"), t)?;
        let s = summarize(&meta.campaign, t)?;
        let sp = tmp.join("summary.json");
        let text = serde_json::to_string_pretty(&s).map_err(|e| io(&sp, e))?;
        std::fs::write(&sp, text + "\n").map_err(|e| io(&sp, e))?;
        for (name, text) in extra {
            let p = tmp.join(name);
            std::fs::write(&p, text).map_err(|e| io(&p, e))?;
        }
        let plot_err = if plots {
            super::plots::draw(&tmp.join("plots"), meta, t).err()
        } else {
            None
        };
        // campaign.json last: a directory without it is not an output
        let mp = tmp.join("campaign.json");
        let text = serde_json::to_string_pretty(meta).map_err(|e| io(&mp, e))?;
        std::fs::write(&mp, text + "\n").map_err(|e| io(&mp, e))?;
        Ok::<_, String>(plot_err)
    })();
    let plot_err = match result {
        Ok(p) => p,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    if fin.exists() {
        // empty (checked above): rename cannot replace a directory on every system
        std::fs::remove_dir(fin).map_err(|e| io(fin, e))?;
    }
    std::fs::rename(&tmp, fin).map_err(|e| io(fin, e))?;
    match plot_err {
        Some(e) => Err(format!(
            "{}: data written, plots failed: {e}",
            fin.display()
        )),
        None => Ok(()),
    }
}

/// One shard found by [`collect_shards`].
#[derive(Debug, Clone)]
pub struct Found {
    /// Its directory.
    pub dir: PathBuf,
    /// Its `campaign.json`.
    pub meta: Meta,
}

/// The output directories under the given paths: each path is an output directory itself
/// (holding `campaign.json`) or a directory of them (`shard-*` sub-directories; names starting
/// with a dot, i.e. unfinished ones, are skipped).
pub fn collect_shards(paths: &[PathBuf]) -> Result<Vec<Found>, String> {
    let mut found = Vec::new();
    for p in paths {
        if p.join("campaign.json").is_file() {
            found.push(Found {
                dir: p.clone(),
                meta: read_meta(p)?,
            });
            continue;
        }
        let rd = std::fs::read_dir(p).map_err(|e| io(p, e))?;
        let mut subs: Vec<PathBuf> = rd
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|q| {
                q.is_dir()
                    && q.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("shard-"))
            })
            .collect();
        subs.sort();
        if subs.is_empty() {
            return Err(format!(
                "{}: neither a campaign output (no campaign.json) nor a directory of shard-* outputs",
                p.display()
            ));
        }
        for q in subs {
            if !q.join("campaign.json").is_file() {
                return Err(format!(
                    "{}: incomplete shard (no campaign.json)",
                    q.display()
                ));
            }
            found.push(Found {
                meta: read_meta(&q)?,
                dir: q,
            });
        }
    }
    Ok(found)
}

/// Merge shards into one table and its meta. Refuses shards of different campaigns, a missing
/// shard and a shard given twice.
pub fn merge(found: &[Found]) -> Result<(Meta, Table), String> {
    let first = found.first().ok_or("merge: no shard given")?;
    let m0 = &first.meta;
    for f in found {
        let m = &f.meta;
        if (
            m.campaign.as_str(),
            m.fingerprint.as_str(),
            m.runs,
            m.shards,
            &m.controllers,
        ) != (
            m0.campaign.as_str(),
            m0.fingerprint.as_str(),
            m0.runs,
            m0.shards,
            &m0.controllers,
        ) {
            return Err(format!(
                "merge: {} is of another campaign or split ({} {} runs in {} shards, fingerprint {}) than {} ({} {} runs in {} shards, fingerprint {})",
                f.dir.display(),
                m.campaign,
                m.runs,
                m.shards,
                m.fingerprint,
                first.dir.display(),
                m0.campaign,
                m0.runs,
                m0.shards,
                m0.fingerprint
            ));
        }
    }
    let n = m0.shards;
    let mut by_index: Vec<Option<&Found>> = vec![None; n as usize];
    for f in found {
        let i = f.meta.shard;
        if i >= n {
            return Err(format!(
                "merge: {}: shard index {i} out of range 0..{n}",
                f.dir.display()
            ));
        }
        if let Some(prev) = by_index[i as usize] {
            return Err(format!(
                "merge: duplicate shard {} ({} and {})",
                shard_name(i, n),
                prev.dir.display(),
                f.dir.display()
            ));
        }
        by_index[i as usize] = Some(f);
    }
    let missing: Vec<String> = by_index
        .iter()
        .enumerate()
        .filter(|(_, f)| f.is_none())
        .map(|(i, _)| shard_name(i as u32, n))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "merge: missing {} of {n} shards: {}",
            missing.len(),
            missing.join(", ")
        ));
    }
    let mut table = Table::default();
    let mut next = 0;
    for f in by_index.into_iter().flatten() {
        let m = &f.meta;
        if m.first_run != next {
            return Err(format!(
                "merge: {} holds runs {}..{}, expected to start at {next}",
                f.dir.display(),
                m.first_run,
                m.end_run
            ));
        }
        next = m.end_run;
        let t = read_table(&f.dir.join("runs.csv"))?;
        if table.header.is_empty() {
            table.header = t.header;
        } else if t.header != table.header {
            return Err(format!(
                "merge: {}: runs.csv has other columns than the first shard",
                f.dir.display()
            ));
        }
        let want = (m.end_run - m.first_run) as usize * m.controllers.len();
        if t.rows.len() != want {
            return Err(format!(
                "merge: {}: runs.csv has {} rows, campaign.json says {want}",
                f.dir.display(),
                t.rows.len()
            ));
        }
        table.rows.extend(t.rows);
    }
    if next != m0.runs {
        return Err(format!(
            "merge: the shards hold runs 0..{next} of {}",
            m0.runs
        ));
    }
    let meta = Meta {
        shard: 0,
        shards: 1,
        first_run: 0,
        end_run: m0.runs,
        ..m0.clone()
    };
    Ok((meta, table))
}

/// The shards' `name` (e.g. `pil.csv` of `campaign --pil`) joined in shard order: the first
/// shard's header once, then every shard's rows. `None` when no shard has the file; an error
/// when only some have it (a merge of PIL and host shards) or their headers differ. Call it on
/// shards [`merge`] accepted.
pub fn merge_csv(found: &[Found], name: &str) -> Result<Option<String>, String> {
    let mut order: Vec<&Found> = found.iter().collect();
    order.sort_by_key(|f| f.meta.shard);
    let has: Vec<bool> = order.iter().map(|f| f.dir.join(name).is_file()).collect();
    if !has.iter().any(|h| *h) {
        return Ok(None);
    }
    if let Some(i) = has.iter().position(|h| !h) {
        return Err(format!(
            "merge: {} has no {name}, other shards have one (a PIL and a host shard?)",
            order[i].dir.display()
        ));
    }
    let mut out = String::new();
    let mut header: Option<String> = None;
    for f in order {
        let p = f.dir.join(name);
        let text = std::fs::read_to_string(&p).map_err(|e| io(&p, e))?;
        let mut lines = text.lines();
        let h = lines.next().unwrap_or("").to_string();
        match &header {
            None => {
                out.push_str(&h);
                out.push('\n');
                header = Some(h);
            }
            Some(h0) if *h0 != h => {
                return Err(format!(
                    "merge: {}: other columns than the first shard's {name}",
                    p.display()
                ))
            }
            Some(_) => {}
        }
        for l in lines.filter(|l| !l.is_empty()) {
            out.push_str(l);
            out.push('\n');
        }
    }
    Ok(Some(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_ranges_cover_every_run_once() {
        for runs in [1u64, 7, 100, 1001] {
            for n in [1u32, 3, 4, 16] {
                let mut next = 0;
                for i in 0..n {
                    let (a, b) = shard_range(runs, i, n);
                    assert_eq!(a, next);
                    assert!(b >= a && b - a <= runs / n as u64 + 1);
                    next = b;
                }
                assert_eq!(next, runs);
            }
        }
        assert_eq!(shard_name(3, 16), "shard-00003-of-00016");
    }
}
