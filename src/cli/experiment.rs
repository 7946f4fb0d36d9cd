//! `terrasweep experiment NAME`: a table or figure of the paper (or all of them) trained,
//! evaluated and written, locally or as Slurm jobs.

use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// table3, fig7, fig8, fig11, table4, table5, table6, table7, table8, fig9, fig10, fig12,
    /// fig13, or all; or `check DIR`: fail when a product in DIR no longer matches today's
    /// preset or terrain.
    pub name: String,
    /// With `check`: the folder of products to check.
    #[arg(value_name = "DIR")]
    pub check_dir: Option<PathBuf>,
    /// quick, paper, sweep, map-ppo, map-dqn, best, or a preset file.
    #[arg(long, default_value = "quick")]
    pub preset: String,
    /// Folder for the runs (`runs/`) and the products (NAME.csv, NAME.png, NAME.md).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Seeds 0..N of every training run.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// Train only these algorithms' runs (say, more seeds of two of them); the products use
    /// every complete run in DIR.
    #[arg(long, value_delimiter = ',', value_name = "ALGO,...")]
    pub only: Option<Vec<String>>,
    /// Episodes per run (the preset's otherwise): the budget every algorithm gets.
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Continue the plan's unfinished runs from their checkpoints.
    #[arg(long)]
    pub resume: bool,
    /// Runs trained side by side (one libtorch thread each); the cores by default.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// `slurm`: write the plan as a Slurm job array and a dependent collection job into
    /// DIR/slurm instead of running it (`--emit slurm DIR` names DIR too).
    #[arg(long, num_args = 1..=2, value_names = ["KIND", "DIR"])]
    pub emit: Option<Vec<String>>,
    /// Build the tables and plots from the runs already in DIR, training nothing.
    #[arg(long, num_args = 0..=1, value_name = "DIR")]
    pub collect: Option<Option<PathBuf>>,
    /// Print the plan and its time estimate, and stop.
    #[arg(long)]
    pub dry_run: bool,
    /// cpu, cuda or auto.
    #[arg(long, default_value = "cpu")]
    pub device: String,
}
