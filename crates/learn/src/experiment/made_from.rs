//! `NAME.made-from.json` beside each product (`NAME.md`, `.csv`, `.png`): what it was made
//! from — the preset, whole, as the `--preset` argument named it; the fingerprint of every Fuji
//! task space it trains or evaluates on; the code's git commit — and `terrasweep experiment
//! check DIR`, which fails when a product no longer matches today's preset or terrain. Writer,
//! reader and check together.

use crate::preset::Preset;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use terrasweep_core::terrain::TaskTerrain;

/// The file beside `NAME.md`.
pub fn file_name(product: &str) -> String {
    format!("{product}.made-from.json")
}

/// What a product was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MadeFrom {
    pub product: String,
    /// `--preset` as given: `quick`, `paper`, `sweep`, `best` or a preset file (relative to
    /// the folder the command ran in).
    pub preset_arg: String,
    /// The preset as it was, whole: today's is compared with it key by key (a key added since
    /// with its default does not make the product stale).
    pub preset: serde_json::Value,
    /// Episodes every training run had (`--episodes`, the preset's otherwise).
    pub episodes: u64,
    /// `fuji:N` -> the task space's heightfield fingerprint (hex), for every task space the
    /// preset trains or holds out.
    pub terrain: BTreeMap<String, String>,
    /// `git rev-parse HEAD` where it was made (`+dirty` with uncommitted changes; `unknown`
    /// outside a git checkout). Recorded, not checked: most commits change neither.
    pub git_commit: String,
}

impl MadeFrom {
    /// What a product of `preset` made now, here, is made from (`terrain`: the preset's
    /// [`terrain_fingerprints`]).
    pub fn now(
        product: &str,
        preset_arg: &str,
        preset: &Preset,
        episodes: u64,
        terrain: BTreeMap<String, String>,
    ) -> anyhow::Result<MadeFrom> {
        Ok(MadeFrom {
            product: product.to_string(),
            preset_arg: preset_arg.to_string(),
            preset: serde_json::to_value(preset)?,
            episodes,
            terrain,
            git_commit: git_commit(),
        })
    }

    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let path = dir.join(file_name(&self.product));
        terrasweep_core::io::write_atomically(&path, serde_json::to_string_pretty(self)?.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }

    pub fn read(path: &Path) -> anyhow::Result<MadeFrom> {
        let text = terrasweep_core::io::read_text(path)?;
        serde_json::from_str(&text)
            .with_context(|| format!("{} is not a product's made-from record", path.display()))
    }

    /// How what this product was made from differs from `today` (the preset its argument
    /// names now) and `terrain` (today's fingerprints of the same task spaces): one line per
    /// difference, none when it still matches.
    pub fn differences(&self, today: &Preset, terrain: &BTreeMap<String, String>) -> Vec<String> {
        let mut out = Vec::new();
        match serde_json::from_value::<Preset>(self.preset.clone()) {
            Err(e) => out.push(format!(
                "its preset `{}` no longer reads as a preset ({e})",
                self.preset_arg
            )),
            Ok(then) if &then != today => {
                let (then, now) = (
                    serde_json::to_value(&then).unwrap_or_default(),
                    serde_json::to_value(today).unwrap_or_default(),
                );
                let mut keys = Vec::new();
                changed_keys("", &then, &now, &mut keys);
                out.push(format!(
                    "preset `{}` changed since: {}",
                    self.preset_arg,
                    keys.join(", ")
                ));
            }
            Ok(_) => {}
        }
        for (name, then) in &self.terrain {
            match terrain.get(name) {
                Some(now) if now == then => {}
                Some(now) => out.push(format!(
                    "task space {name} changed since (fingerprint {then}, today {now})"
                )),
                None => out.push(format!("task space {name} is no longer the preset's")),
            }
        }
        for name in terrain.keys().filter(|n| !self.terrain.contains_key(*n)) {
            out.push(format!("the preset now also uses task space {name}"));
        }
        out
    }
}

/// The dotted keys where two JSON values differ.
fn changed_keys(at: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => changed_keys(&path, p, q, out),
                    _ => out.push(path),
                }
            }
        }
        _ if a != b => out.push(if at.is_empty() {
            "(all)".into()
        } else {
            at.into()
        }),
        _ => {}
    }
}

/// Every Fuji task space `preset` trains on or holds out, with its fingerprint, cut at the
/// preset's task-space size.
pub fn terrain_fingerprints(preset: &Preset) -> anyhow::Result<BTreeMap<String, String>> {
    let size_m = preset
        .apply(&terrasweep_core::scenario::Scenario::default())?
        .terrain
        .size_m;
    let mut tiles: Vec<usize> = preset
        .train_tiles
        .iter()
        .chain(&preset.held_out_tiles)
        .copied()
        .collect();
    tiles.sort_unstable();
    tiles.dedup();
    tiles
        .into_iter()
        .map(|t| {
            let name = format!("fuji:{t}");
            let spec = name.parse().map_err(anyhow::Error::msg)?;
            let terrain = TaskTerrain::load(&spec, size_m, Path::new("."))?;
            Ok((name, format!("{:016x}", terrain.heightfield.fingerprint())))
        })
        .collect()
}

fn git_commit() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "HEAD"]) {
        Some(commit) if !commit.is_empty() => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{commit}+dirty")
            } else {
                commit
            }
        }
        _ => "unknown".into(),
    }
}

/// One product of `experiment check`: fine, or what makes it stale.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    pub product: PathBuf,
    pub problems: Vec<String>,
}

/// Checks every product in `dir` (each `NAME.md` whose NAME is a product) against today's
/// presets and terrain. A product without its made-from record is stale too: it was made
/// before they were kept.
pub fn check(dir: &Path) -> anyhow::Result<Vec<Checked>> {
    let mut products: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "md")
                && p.file_stem()
                    .and_then(|s| s.to_str())
                    .is_some_and(|s| s.parse::<super::Experiment>().is_ok())
        })
        .collect();
    products.sort();
    anyhow::ensure!(
        !products.is_empty(),
        "{} holds no product (NAME.md of `terrasweep experiment NAME`)",
        dir.display()
    );
    let mut presets: BTreeMap<String, (Preset, BTreeMap<String, String>)> = BTreeMap::new();
    let mut out = Vec::new();
    for md in products {
        let name = md.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
        let record = dir.join(file_name(name));
        let problems = if !record.is_file() {
            vec![format!(
                "no {} beside it: made before products recorded what they were made from; \
                 make it again (`terrasweep experiment {name} --preset PRESET --collect {}`)",
                file_name(name),
                dir.display()
            )]
        } else {
            let made = MadeFrom::read(&record)?;
            if !presets.contains_key(&made.preset_arg) {
                let today = Preset::named(&made.preset_arg)?;
                let terrain = terrain_fingerprints(&today)?;
                presets.insert(made.preset_arg.clone(), (today, terrain));
            }
            let (today, terrain) = &presets[&made.preset_arg];
            made.differences(today, terrain)
        };
        out.push(Checked {
            product: md,
            problems,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> (MadeFrom, Preset, BTreeMap<String, String>) {
        let preset = Preset::named("quick").unwrap();
        let terrain: BTreeMap<String, String> = [("fuji:8", "00ff"), ("fuji:9", "0100")]
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        let made = MadeFrom {
            product: "table3".into(),
            preset_arg: "quick".into(),
            preset: serde_json::to_value(&preset).unwrap(),
            episodes: 2000,
            terrain: terrain.clone(),
            git_commit: "abc".into(),
        };
        (made, preset, terrain)
    }

    #[test]
    fn a_product_is_stale_when_its_preset_or_terrain_changed() {
        // A product matches only the preset it was made with (key by key) and the task spaces'
        // fingerprints; each change is named.
        let (made, preset, terrain) = record();
        assert!(made.differences(&preset, &terrain).is_empty());
        let mut changed = preset.clone();
        changed.learner.actor_lr *= 2.0;
        let d = made.differences(&changed, &terrain);
        assert_eq!(d.len(), 1);
        assert!(d[0].contains("learner.actor_lr"), "{d:?}");
        let mut moved = terrain.clone();
        moved.insert("fuji:9".into(), "0101".into());
        let d = made.differences(&preset, &moved);
        assert!(d.len() == 1 && d[0].contains("fuji:9"), "{d:?}");
        moved.insert("fuji:7".into(), "0007".into());
        assert_eq!(made.differences(&preset, &moved).len(), 2);
        // A key written since with its default is no change; a key that no longer exists is.
        let mut older = made.clone();
        older
            .preset
            .as_object_mut()
            .unwrap()
            .remove("held_out_episodes");
        let default_then = Preset {
            held_out_episodes: serde_json::from_value::<Preset>(older.preset.clone())
                .unwrap()
                .held_out_episodes,
            ..preset.clone()
        };
        assert!(older.differences(&default_then, &terrain).is_empty());
        let mut gone = made.clone();
        gone.preset["no_such_key"] = serde_json::json!(1);
        let d = gone.differences(&preset, &terrain);
        assert!(d[0].contains("no longer reads"), "{d:?}");
    }

    #[test]
    fn a_record_reads_back_as_written() {
        let (made, _, _) = record();
        let dir = std::env::temp_dir().join(format!("terrasweep-made-from-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        made.write(&dir).unwrap();
        assert_eq!(
            MadeFrom::read(&dir.join("table3.made-from.json")).unwrap(),
            made
        );
        std::fs::write(dir.join("bad.made-from.json"), "{}").unwrap();
        let err = MadeFrom::read(&dir.join("bad.made-from.json")).unwrap_err();
        assert!(format!("{err:#}").contains("made-from"), "{err:#}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
