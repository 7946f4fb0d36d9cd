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

/// A training run's own pretrained networks: in its folder `out`, made with its preset, seed
/// and device when they are not there yet.
pub struct RunNetworks<'a> {
    pub out: &'a Path,
    pub preset: &'a Preset,
    pub seed: u64,
    pub device: Device,
}

impl RunNetworks<'_> {
    /// The run's DQPN: `OUT/dqpn/dqpn.json`, trained now unless it is there.
    pub fn dqpn(
        &self,
        scenario: &Scenario,
        progress: &mut dyn FnMut(&str),
    ) -> anyhow::Result<PathBuf> {
        let dir = self.out.join("dqpn");
        let model = dir.join("dqpn.json");
        if model.is_file() {
            terrasweep_core::sim::dqpn::DqpnModel::load(&model)?;
            return Ok(std::path::absolute(&model).unwrap_or(model));
        }
        progress("pretraining the DQPN");
        pretrain_dqpn(
            self.preset,
            scenario,
            self.seed,
            self.device,
            &dir,
            progress,
        )?;
        Ok(std::path::absolute(&model).unwrap_or(model))
    }

    /// The run's FEN: `OUT/fen/fen.safetensors`, pretrained now unless it is there.
    pub fn fen(&self, scenario: &Scenario, progress: &mut dyn FnMut(&str)) -> anyhow::Result<Fen> {
        let dir = self.out.join("fen");
        let path = dir.join(FEN_FILE);
        if path.is_file() {
            let (tensors, _) = checkpoint::load(&path)?;
            let fen = Fen::new(
                scenario.observation.terrain_points,
                &self.preset.fen,
                self.seed,
                self.device,
            );
            fen::load_into(&fen, &tensors)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            return Ok(fen);
        }
        progress("pretraining the FEN");
        let (fen, _) = pretrain_fen(
            self.preset,
            scenario,
            self.seed,
            self.device,
            &dir,
            progress,
        )?;
        Ok(fen)
    }
}

/// A pretraining's loss curve (`loss.csv`, `header` then one row per epoch) and its report
/// (`report.json`), written into `dir`.
fn write_pretraining(
    dir: &Path,
    header: &str,
    epochs: impl Iterator<Item = String>,
    report: &impl serde::Serialize,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut curve = format!("{header}\n");
    for (i, row) in epochs.enumerate() {
        curve.push_str(&format!("{},{row}\n", i + 1));
    }
    write_into(dir, "loss.csv", curve.as_bytes())?;
    write_into(
        dir,
        "report.json",
        serde_json::to_string_pretty(report)?.as_bytes(),
    )
}

fn write_into(dir: &Path, name: &str, bytes: &[u8]) -> anyhow::Result<()> {
    terrasweep_core::io::write_atomically(&dir.join(name), bytes)
        .with_context(|| format!("cannot write {}", dir.join(name).display()))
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
        let s = exact.clone().over_terrain(spec);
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
    write_pretraining(
        dir,
        "epoch,train_mse,held_out_mse",
        report.loss.iter().map(|(a, b)| format!("{a},{b}")),
        &report,
    )?;
    write_into(dir, "dqpn.json", model.to_json()?.as_bytes())?;
    Ok(report)
}

const FEN_FILE: &str = "fen.safetensors";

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
    write_pretraining(
        dir,
        "epoch,loss",
        report.loss.iter().map(|l| format!("{l}")),
        &report,
    )?;
    let meta = serde_json::json!({"format": "terrasweep-fen", "config": preset.fen,
        "points": fen.points(), "report": report});
    checkpoint::save(&dir.join(FEN_FILE), &fen.named(), &meta)?;
    Ok((fen, report))
}
