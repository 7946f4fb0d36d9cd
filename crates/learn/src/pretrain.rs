//! Pretraining the DQPN and the FEN on their own (`terrasweep pretrain`), and a training run's
//! own copies: made when the run needs them and they are not in its folder yet.

use crate::checkpoint;
use crate::dqpn;
use crate::fen::{self, Fen};
use crate::preset::{Preset, fuji_missions};
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tch::Device;
use terrasweep_core::scenario::Scenario;
use terrasweep_core::sim::Mission;

/// The DQPN of this run: `OUT/dqpn/dqpn.json`, trained now unless it is there.
pub fn ensure_dqpn(
    out: &Path,
    preset: &Preset,
    scenario: &Scenario,
    seed: u64,
    device: Device,
    progress: &mut dyn FnMut(&str),
) -> anyhow::Result<PathBuf> {
    let dir = out.join("dqpn");
    let model = dir.join("dqpn.json");
    if model.is_file() {
        terrasweep_core::sim::dqpn::DqpnModel::load(&model)?;
        return Ok(std::path::absolute(&model).unwrap_or(model));
    }
    progress("pretraining the DQPN");
    pretrain_dqpn(preset, scenario, seed, device, &dir, progress)?;
    Ok(std::path::absolute(&model).unwrap_or(model))
}

/// Trains the DQPN on the preset's training tiles, measures it on the held-out ones and
/// writes `dqpn.json`, `report.json` and `loss.csv` into `dir`.
pub fn pretrain_dqpn(
    preset: &Preset,
    scenario: &Scenario,
    seed: u64,
    device: Device,
    dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> anyhow::Result<dqpn::DqpnReport> {
    let mut exact = scenario.clone();
    exact.detection.use_dqpn = false;
    let (mut train, _) = fuji_missions(&exact, &preset.train_tiles, &[1.0])?;
    for spec in &preset.dqpn.extra_terrains {
        let mut s = exact.clone();
        s.terrain.source = spec.clone();
        train
            .push(Arc::new(Mission::new(s, Path::new(".")).with_context(
                || format!("the DQPN's extra terrain {spec:?}"),
            )?));
    }
    let (held, _) = fuji_missions(&exact, &preset.held_out_tiles, &[1.0])?;
    anyhow::ensure!(
        !held.is_empty(),
        "the preset holds no task space out to measure the DQPN on"
    );
    let epochs = preset.dqpn.epochs;
    let (model, report) = dqpn::pretrain(&train, &held, &preset.dqpn, seed, device, &mut |e, l| {
        progress(&format!("DQPN epoch {e}/{epochs}: MSE {l:.5}"))
    })
    .map_err(|e| anyhow::anyhow!("DQPN: {e}"))?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let write = |name: &str, bytes: &[u8]| {
        terrasweep_core::io::write_atomically(&dir.join(name), bytes)
            .with_context(|| format!("cannot write {}", dir.join(name).display()))
    };
    let mut curve = String::from("epoch,train_mse,held_out_mse\n");
    for (i, (a, b)) in report.loss.iter().enumerate() {
        curve.push_str(&format!("{},{a},{b}\n", i + 1));
    }
    write("loss.csv", curve.as_bytes())?;
    write(
        "report.json",
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write("dqpn.json", model.to_json()?.as_bytes())?;
    Ok(report)
}

const FEN_FILE: &str = "fen.safetensors";

/// The FEN of this run: `OUT/fen/fen.safetensors`, pretrained now unless it is there.
pub fn ensure_fen(
    out: &Path,
    preset: &Preset,
    scenario: &Scenario,
    seed: u64,
    device: Device,
    progress: &mut dyn FnMut(&str),
) -> anyhow::Result<Fen> {
    let dir = out.join("fen");
    let path = dir.join(FEN_FILE);
    if path.is_file() {
        let (tensors, _) = checkpoint::load(&path)?;
        let fen = Fen::new(scenario.observation.terrain_points, &preset.fen, seed, device);
        fen::load_into(&fen, &tensors).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        return Ok(fen);
    }
    progress("pretraining the FEN");
    let (fen, _) = pretrain_fen(preset, scenario, seed, device, &dir, progress)?;
    Ok(fen)
}

/// Pretrains the FEN on the preset's training tiles and writes `fen.safetensors`,
/// `report.json` and `loss.csv` into `dir`.
pub fn pretrain_fen(
    preset: &Preset,
    scenario: &Scenario,
    seed: u64,
    device: Device,
    dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> anyhow::Result<(Fen, fen::FenReport)> {
    let mut exact = scenario.clone();
    exact.detection.use_dqpn = false;
    let (train, names) = fuji_missions(&exact, &preset.train_tiles, &[1.0])?;
    let epochs = preset.fen.epochs;
    let (fen, report) = fen::pretrain(&train, names, &preset.fen, seed, device, &mut |e, l| {
        progress(&format!("FEN epoch {e}/{epochs}: loss {l:.4}"))
    });
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let write = |name: &str, bytes: &[u8]| {
        terrasweep_core::io::write_atomically(&dir.join(name), bytes)
            .with_context(|| format!("cannot write {}", dir.join(name).display()))
    };
    let mut curve = String::from("epoch,loss\n");
    for (i, l) in report.loss.iter().enumerate() {
        curve.push_str(&format!("{},{l}\n", i + 1));
    }
    write("loss.csv", curve.as_bytes())?;
    write(
        "report.json",
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    let meta = serde_json::json!({"format": "terrasweep-fen", "config": preset.fen,
        "points": fen.points(), "report": report});
    checkpoint::save(&dir.join(FEN_FILE), &fen.named(), &meta)?;
    Ok((fen, report))
}
