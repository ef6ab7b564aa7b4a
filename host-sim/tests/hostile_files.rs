//! Malformed and hostile scenario and campaign files (issue 12): every value of every shipped
//! file replaced in turn by hostile text (NaN, infinities, huge and negative numbers, wrong
//! types, empty arrays and tables, out-of-range integers), every file cut short at many places,
//! and garbage bytes. Loading never panics; a rejected file's message names the key (the TOML
//! parser's message quotes the offending line, ours name the key path); an accepted scenario
//! builds a simulation that steps without panicking, and an accepted campaign draws scenarios.

use mmuav_core::controller::Variant;
use mmuav_sim::campaign::{Campaign, CampaignSpec};
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::Simulation;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

const HOSTILE: [&str; 16] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "18446744073709551616",
    "-9223372036854775809",
    "\"text\"",
    "true",
    "[]",
    "[[1.0, 2.0], \"x\"]",
    "{}",
    "{ kind = \"nonsense\" }",
    "5e-324",
];

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// `(line index, key, value start)` of each `key = value` line.
fn assignments(text: &str) -> Vec<(usize, String, usize)> {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let t = l.trim_start();
            if t.starts_with('#') || t.starts_with('[') {
                return None;
            }
            let (k, _) = t.split_once('=')?;
            let k = k.trim();
            if k.is_empty() || !k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return None;
            }
            Some((i, k.to_string(), l.find('=')? + 1))
        })
        .collect()
}

fn replace_value(text: &str, line: usize, at: usize, v: &str) -> String {
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            if i == line {
                format!("{} {v}", &l[..at])
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn load_scenario(text: &str) -> Result<(), String> {
    let s = Scenario::from_toml_str(text).map_err(|e| e.to_string())?;
    let mut sim = Simulation::new(&s, Variant::Pt2fasmc).map_err(|e| e.to_string())?;
    for _ in 0..20 {
        sim.step();
    }
    Ok(())
}

fn load_campaign(text: &str, dir: &Path, tag: &str) -> Result<(), String> {
    // quick spec check first, then the full load through a file (base relative to it)
    let spec = CampaignSpec::from_toml_str(text).map_err(|e| e.to_string())?;
    spec.validate().map_err(|e| e.to_string())?;
    let p = dir.join(format!("{tag}.toml"));
    std::fs::write(&p, text).unwrap();
    let c = Campaign::load(&p, Some(3)).map_err(|e| e.to_string())?;
    for i in 0..3 {
        c.scenario(&c.spec.draw(i)).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Every mutation of `file`; returns (mutations tried, rejected).
fn mutate(file: &str, load: &dyn Fn(&str, &str) -> Result<(), String>) -> (usize, usize) {
    let text = std::fs::read_to_string(scenarios_dir().join(file)).unwrap();
    load(&text, "original").unwrap_or_else(|e| panic!("{file} itself: {e}"));
    let (mut tried, mut rejected) = (0, 0);
    let mut unnamed = Vec::new();
    for (line, key, at) in assignments(&text) {
        for v in HOSTILE {
            let t = replace_value(&text, line, at, v);
            let what = format!("{file}: `{key} = {v}` (line {})", line + 1);
            if std::env::var_os("HOSTILE_TRACE").is_some() {
                eprintln!("{what}");
            }
            let r = catch_unwind(AssertUnwindSafe(|| load(&t, "mutated")))
                .unwrap_or_else(|_| panic!("{what}: panicked"));
            tried += 1;
            if let Err(e) = r {
                rejected += 1;
                if !e.contains(&key) {
                    unnamed.push(format!("{what}: the error does not name `{key}`: {e}"));
                }
            }
        }
    }
    assert!(unnamed.is_empty(), "{}", unnamed.join("\n"));
    // cut short anywhere, and garbage
    let b = text.as_bytes();
    for cut in (0..b.len()).step_by(97) {
        let t = String::from_utf8_lossy(&b[..cut]).into_owned();
        catch_unwind(AssertUnwindSafe(|| load(&t, "cut")))
            .unwrap_or_else(|_| panic!("{file} cut at byte {cut}: panicked"))
            .err();
    }
    for junk in [
        "\u{0}\u{1}\u{ff}",
        "[[[[[[[[",
        "a = ",
        "= 1",
        "[plant]\n[plant]\n",
    ] {
        let t = format!("{text}\n{junk}");
        let r = catch_unwind(AssertUnwindSafe(|| load(&t, "junk")))
            .unwrap_or_else(|_| panic!("{file} + {junk:?}: panicked"));
        assert!(r.is_err(), "{file} + {junk:?} accepted");
    }
    (tried, rejected)
}

#[test]
fn hostile_scenario_files_get_errors_naming_the_key() {
    // every scenario file shipped (the campaign files are the next test's)
    let mut files: Vec<String> = std::fs::read_dir(scenarios_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml") && !n.starts_with("campaign-"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        let f = f.as_str();
        let (tried, rejected) = mutate(f, &|t, _| load_scenario(t));
        eprintln!("{f}: {tried} hostile values tried, {rejected} rejected naming the key");
        assert!(
            tried > 300 && rejected > tried / 2,
            "{f}: {rejected} of {tried}"
        );
    }
}

#[test]
fn hostile_campaign_files_get_errors_naming_the_key() {
    let dir = std::env::temp_dir().join(format!("mmuav-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // the base is found relative to the campaign file: point it at the shipped scenarios
    let campaigns = [
        "campaign-paper-envelope.toml",
        "campaign-beyond.toml",
        "campaign-paper-envelope-mocap.toml",
        "campaign-beyond-mocap.toml",
    ];
    // every campaign file shipped is one of them
    for e in std::fs::read_dir(scenarios_dir()).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        if n.starts_with("campaign-") && n.ends_with(".toml") {
            assert!(
                campaigns.contains(&n.as_str()),
                "{n} is not in the hostile test"
            );
        }
    }
    for f in campaigns {
        let text = std::fs::read_to_string(scenarios_dir().join(f)).unwrap();
        let base_line = text
            .lines()
            .find(|l| l.starts_with("base = \""))
            .unwrap_or_else(|| panic!("{f}: no base line"));
        let name = base_line.split('"').nth(1).unwrap();
        let base = scenarios_dir().join(name);
        let absolute = format!("base = {:?}", base.display().to_string());
        let quoted = format!("base = \"{name}\"");
        let (tried, rejected) = mutate(f, &|t, tag| {
            load_campaign(&t.replace(&quoted, &absolute), &dir, tag)
        });
        eprintln!("{f}: {tried} hostile values tried, {rejected} rejected naming the key");
        assert!(
            tried > 300 && rejected > tried / 2,
            "{f}: {rejected} of {tried}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
