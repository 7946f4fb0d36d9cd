//! The products: for each table and figure a CSV, a PNG and a markdown table with the paper's
//! figure beside ours, in `OUT/`, built from the complete runs in `OUT/runs/` (and, for the
//! cheap ones, from measurements made now). Evaluations of a run's policy are cached in its
//! folder (`eval-held-out.json`, for the episodes it was trained, the episodes flown and the
//! held-out task spaces' fingerprints).

use super::eval_cache::{EvalCache, EvalKey};
use super::made_from::{self, MadeFrom};
use super::paper;
use super::plot::{self, Curve};
use super::stats::{OverSeeds, WINDOW, convergence_episode, moving_average, over_seeds, spread};
use super::{
    ABLATION, COMPARISON, Experiment, ExperimentOptions, FLEETS, Provenance, RunSpec, RunState,
    TABLE5_FLEETS,
};
use crate::config::Algorithm;
use crate::metrics::{MetricsRow, read_metrics};
use crate::policy::Policy;
use anyhow::{Context, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use terrasweep_core::planner::evaluation::{self, EVAL_SEED, EvalSummary};
use terrasweep_core::planner::{PilotChoice, PlannerKind};
use terrasweep_core::scenario::Scenario;
use terrasweep_core::stats::Interval;

/// A complete run and its learning curve.
#[derive(Debug, Clone)]
struct RunData {
    spec: RunSpec,
    dir: PathBuf,
    rows: Vec<MetricsRow>,
}

pub struct Collector<'a> {
    options: &'a ExperimentOptions,
    provenance: Provenance,
    /// The preset's fleet and scenario.
    fleet: usize,
    scenario: Scenario,
    say: &'a dyn Fn(&str),
    /// [`Collector::held_out_terrain_key`], made on first use: the same for every run.
    held_out_terrain_key: std::cell::OnceCell<String>,
    /// The preset's task spaces' fingerprints for the made-from records, made on first use.
    terrain_fingerprints: std::cell::OnceCell<std::collections::BTreeMap<String, String>>,
    /// [`Collector::lawnmower`] by fleet size, each flown on first use.
    lawnmower: std::cell::RefCell<std::collections::BTreeMap<usize, Vec<EvalSummary>>>,
}

impl<'a> Collector<'a> {
    pub fn new(
        options: &'a ExperimentOptions,
        provenance: Provenance,
        say: &'a dyn Fn(&str),
    ) -> anyhow::Result<Collector<'a>> {
        let scenario = options.preset.apply(&Scenario::default())?;
        Ok(Collector {
            options,
            provenance,
            fleet: scenario.fleet.uavs,
            scenario,
            say,
            held_out_terrain_key: std::cell::OnceCell::new(),
            terrain_fingerprints: std::cell::OnceCell::new(),
            lawnmower: Default::default(),
        })
    }

    fn out(&self) -> &Path {
        &self.options.out
    }

    /// Builds `products`, calling `built` after each; a product that fails does not stop the
    /// others (their errors come together at the end).
    pub fn collect(
        &self,
        products: &[Experiment],
        built: &dyn Fn(Experiment),
    ) -> anyhow::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(self.out())
            .with_context(|| format!("cannot create {}", self.out().display()))?;
        let mut written = Vec::new();
        let mut failures = Vec::new();
        for &p in products {
            (self.say)(&format!("building {p}"));
            match self.product(p) {
                Ok(()) => written.push(self.out().join(format!("{p}.md"))),
                Err(e) => failures.push(format!("{p}: {e:#}")),
            }
            built(p);
        }
        if !failures.is_empty() {
            bail!("{}", failures.join("\n"));
        }
        Ok(written)
    }

    fn product(&self, p: Experiment) -> anyhow::Result<()> {
        match p {
            Experiment::Table3 => self.table3(),
            Experiment::Fig7 => {
                self.curves_product(p, &COMPARISON, "reward", "M1, reward per agent", "")
            }
            Experiment::Fig8 => self.curves_product(p, &COMPARISON, "coverage", "M2, coverage", ""),
            Experiment::Fig11 => {
                let section = self.ablation_held_out()?;
                self.curves_product(p, &ABLATION, "reward", "M1, reward per agent", &section)
            }
            Experiment::Table4 => self.table4(),
            Experiment::Table5 => self.table5(),
            Experiment::Table6 => self.table6(),
            Experiment::Table7 => self.table7(),
            Experiment::Table8 => self.table8(),
            Experiment::Fig9 => self.fig9(),
            Experiment::Fig10 => self.fig10(),
            Experiment::Fig12 => self.fig12(),
            Experiment::Fig13 => self.fig13(),
            Experiment::All => Ok(()),
        }
    }

    /// The complete runs of `algorithm` with `uavs` UAVs, by seed (every seed there is, not
    /// only the plan's).
    fn runs(&self, algorithm: Algorithm, uavs: usize) -> anyhow::Result<Vec<RunData>> {
        let mut out = Vec::new();
        for spec in self.runs_present(algorithm, uavs) {
            let dir = spec.dir(self.out());
            if super::run_state(&dir, self.options.episodes) != RunState::Complete {
                continue;
            }
            let mut rows = read_metrics(&dir)?;
            rows.truncate(self.options.episodes as usize);
            out.push(RunData { spec, dir, rows });
        }
        Ok(out)
    }

    /// The runs of `algorithm` with `uavs` UAVs the folder holds, complete or not, by seed.
    fn runs_present(&self, algorithm: Algorithm, uavs: usize) -> Vec<RunSpec> {
        let spec = RunSpec {
            algorithm,
            uavs,
            seed: 0,
            preset_fleet: uavs == self.fleet,
        };
        spec.seeds_present(self.out())
            .into_iter()
            .map(|seed| RunSpec { seed, ..spec })
            .collect()
    }

    fn runs_of(&self, algorithms: &[Algorithm]) -> anyhow::Result<Vec<(Algorithm, Vec<RunData>)>> {
        let mut out = Vec::new();
        for &a in algorithms {
            let runs = self.runs(a, self.fleet)?;
            if !runs.is_empty() {
                out.push((a, runs));
            }
        }
        if out.is_empty() {
            // Runs of a smaller budget (`--episodes` at training) are there but not complete
            // for this one: say which budget they hold (their policies' episodes).
            let held = algorithms
                .iter()
                .flat_map(|&algorithm| self.runs_present(algorithm, self.fleet))
                .filter_map(|spec| Policy::read_meta(&spec.dir(self.out())))
                .map(|meta| meta.episodes_trained)
                .filter(|&n| n > 0)
                .max();
            let names = algorithms
                .iter()
                .map(|a| a.name())
                .collect::<Vec<_>>()
                .join(", ");
            let dir = self.out().display();
            match held {
                Some(n) => bail!(
                    "{dir} holds no run of {names} complete for {} episodes: its runs hold {n} \
                     (collect them with --episodes {n}, or train them on with --resume)",
                    self.options.episodes
                ),
                None => bail!(
                    "{dir} holds no complete run of {names} yet: train them first (`terrasweep \
                     experiment ... --out {dir}`)"
                ),
            }
        }
        Ok(out)
    }

    /// Episodes each policy flies on each held-out task space.
    fn eval_episodes(&self) -> u64 {
        self.options.preset.held_out_episodes
    }

    fn held_out_terrains(&self) -> Vec<String> {
        self.options
            .preset
            .held_out_tiles
            .iter()
            .map(|t| format!("fuji:{t}"))
            .collect()
    }

    /// The held-out task spaces' fingerprints, one per task space: a change to the DEM or to
    /// how a task space is cut from it makes cached evaluations stale.
    fn held_out_terrain_key(&self) -> anyhow::Result<&str> {
        if let Some(key) = self.held_out_terrain_key.get() {
            return Ok(key);
        }
        let size_m = self.eval_scenario(self.fleet)?.terrain.size_m;
        let keys = self
            .held_out_terrains()
            .iter()
            .map(|name| {
                let spec = name.parse().map_err(anyhow::Error::msg)?;
                let terrain =
                    terrasweep_core::terrain::TaskTerrain::load(&spec, size_m, Path::new("."))?;
                Ok(format!("{name}={:016x}", terrain.heightfield.fingerprint()))
            })
            .collect::<anyhow::Result<Vec<String>>>()?;
        Ok(self.held_out_terrain_key.get_or_init(|| keys.join(",")))
    }

    /// The scenario a policy of `uavs` UAVs flies in evaluation.
    fn eval_scenario(&self, uavs: usize) -> anyhow::Result<Scenario> {
        Ok(self
            .options
            .preset
            .apply(&self.options.scenario_for(uavs))?)
    }

    /// The run's policy on the held-out task spaces (cached in its folder), with the
    /// autopilot's safety stop or without it, flown by a fleet of `uavs` (the policy's actors
    /// taken in turn when it has fewer than the fleet).
    fn held_out(&self, run: &RunData, safety_stop: bool, uavs: usize) -> anyhow::Result<EvalCache> {
        let trained = Policy::read_meta(&run.dir).map_or(0, |m| m.episodes_trained);
        let terrain_key = self.held_out_terrain_key()?;
        let wanted = EvalKey {
            episodes_trained: trained,
            episodes: self.eval_episodes(),
            seed: EVAL_SEED,
            terrain_key: terrain_key.to_string(),
            safety_stop,
            other_fleet: (uavs != run.spec.uavs).then_some(uavs),
        };
        let end_s = self.scenario.time.end_s;
        if let Some(cache) = EvalCache::read(&run.dir, &wanted, end_s) {
            return Ok(cache);
        }
        let without = if safety_stop {
            ""
        } else {
            " without the safety stop"
        };
        let fleet = if uavs == run.spec.uavs {
            String::new()
        } else {
            format!(" flown by {uavs} UAVs")
        };
        (self.say)(&format!("evaluating {}{fleet}{without}", run.spec.label()));
        let pilot = crate::policy::load_pilot(&run.dir).map_err(anyhow::Error::msg)?;
        let mut scenario = self.eval_scenario(uavs)?;
        scenario.control.safety_stop = safety_stop;
        let (tiles, overall) = evaluation::evaluate(
            &scenario,
            &self.held_out_terrains(),
            &pilot,
            self.eval_episodes(),
            EVAL_SEED,
        )?;
        EvalCache::write(&run.dir, wanted, tiles, overall)
    }

    /// Runs' held-out evaluations, over their seeds, and paired with the lawnmower's.
    fn held_out_over_seeds(
        &self,
        runs: &[RunData],
        safety_stop: bool,
    ) -> anyhow::Result<OverSeeds> {
        self.held_out_over_seeds_flown(runs, safety_stop, self.fleet)
    }

    /// [`Collector::held_out_over_seeds`] flown by a fleet of `uavs`, paired with the
    /// lawnmower flying the same fleet.
    fn held_out_over_seeds_flown(
        &self,
        runs: &[RunData],
        safety_stop: bool,
        uavs: usize,
    ) -> anyhow::Result<OverSeeds> {
        let evals: Vec<Vec<EvalSummary>> = runs
            .iter()
            .map(|r| self.held_out(r, safety_stop, uavs).map(|e| e.tiles))
            .collect::<anyhow::Result<_>>()?;
        over_seeds(&evals, &self.lawnmower(uavs)?, self.scenario.time.end_s)
            .context("no run has a held-out evaluation")
    }

    /// The lawnmower with `uavs` UAVs on the held-out task spaces, same seeds, per task space
    /// with its runs: flown once per collection (it takes seconds), so it is always on today's
    /// terrain; its overall figures are written to `OUT/eval-lawnmower.json` (the preset's
    /// fleet) or `OUT/eval-lawnmower-N-uavs.json`.
    fn lawnmower(&self, uavs: usize) -> anyhow::Result<Vec<EvalSummary>> {
        if let Some(tiles) = self.lawnmower.borrow().get(&uavs) {
            return Ok(tiles.clone());
        }
        let name = if uavs == self.fleet {
            "eval-lawnmower.json".to_string()
        } else {
            format!("eval-lawnmower-{uavs}-uavs.json")
        };
        let path = self.out().join(name);
        let pilot = PilotChoice::Planner(PlannerKind::Lawnmower);
        let (tiles, overall) = evaluation::evaluate(
            &self.eval_scenario(uavs)?,
            &self.held_out_terrains(),
            &pilot,
            self.eval_episodes(),
            EVAL_SEED,
        )?;
        terrasweep_core::io::write_atomically(
            &path,
            serde_json::to_string_pretty(&overall)?.as_bytes(),
        )
        .with_context(|| format!("cannot write {}", path.display()))?;
        self.lawnmower.borrow_mut().insert(uavs, tiles.clone());
        Ok(tiles)
    }

    /// The completion bound (`sim::bound`) of the held-out episodes with `uavs` UAVs, their mean.
    fn bound_s(&self, uavs: usize) -> anyhow::Result<f64> {
        // `sim::bound` of every held-out episode (the starts these tables fly), averaged:
        // SPEC 12's ceil(M_th * 400 / n) cycles wherever the UAVs start over the task space.
        let mut s = self.scenario.clone();
        s.fleet.uavs = uavs;
        let mut bounds = Vec::new();
        for terrain in self.held_out_terrains() {
            let mission = evaluation::mission_over(&s, &terrain, std::path::Path::new("."))?;
            for e in 0..self.eval_episodes() {
                let env = terrasweep_core::sim::Env::with_seed(mission.clone(), EVAL_SEED + e);
                let b = terrasweep_core::sim::bound::completion_bound(&env);
                bounds.push(b.bound_s.unwrap_or(s.time.end_s));
            }
        }
        Ok(bounds.iter().sum::<f64>() / bounds.len().max(1) as f64)
    }

    /// The markdown header every product starts with.
    fn header(&self, title: &str, runs: &[(Algorithm, Vec<RunData>)]) -> String {
        let p = &self.provenance;
        let mut md = format!("# {title}\n\n");
        let _ = writeln!(
            md,
            "Made by `{}` on {}, on {}. Preset `{}`.",
            p.command, p.date_utc, p.machine, self.options.preset.name
        );
        if !runs.is_empty() {
            let _ = writeln!(
                md,
                "\nBudget: every run trains {} episodes ({}'s own figure); per algorithm the \
                 mean over its seeds of the environment steps and the wall time that took:\n",
                self.options.episodes, self.options.preset.name
            );
            md.push_str("| algorithm | seeds | episodes | environment steps | wall time |\n|---|---|---|---|---|\n");
            for (a, rs) in runs {
                let steps: Vec<f64> = rs
                    .iter()
                    .map(|r| r.rows.iter().map(|x| x.env_steps as f64).sum())
                    .collect();
                let wall: Vec<f64> = rs
                    .iter()
                    .map(|r| r.rows.last().map_or(0.0, |x| x.wall_s))
                    .collect();
                let wall = spread(&wall).0;
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {:.0} | {} |",
                    a.label(),
                    seeds_of(rs),
                    self.options.episodes,
                    spread(&steps).0,
                    if wall < 120.0 {
                        format!("{wall:.0} s")
                    } else {
                        format!("{:.0} min", wall / 60.0)
                    }
                );
            }
        }
        md.push('\n');
        md
    }

    /// Writes `p`'s CSV and markdown, and what it was made from (`p.made-from.json`: the
    /// preset, the task spaces' fingerprints, the commit; `experiment check` reads it).
    fn write(&self, p: Experiment, csv: &str, md: &str) -> anyhow::Result<()> {
        let terrain = match self.terrain_fingerprints.get() {
            Some(t) => t.clone(),
            None => {
                let t = made_from::terrain_fingerprints(&self.options.preset)?;
                self.terrain_fingerprints.get_or_init(|| t).clone()
            }
        };
        let made = MadeFrom::now(
            p.name(),
            &self.options.preset_arg,
            &self.options.preset,
            self.options.episodes,
            terrain,
        )?;
        let md = format!(
            "{md}\nMade from: preset `{}` (whole, in `{}`), the fingerprints of {}, code at \
             commit {}; `terrasweep experiment check` compares them with today's.\n",
            made.preset_arg,
            made_from::file_name(p.name()),
            made.terrain.keys().cloned().collect::<Vec<_>>().join(", "),
            made.git_commit
        );
        for (ext, text) in [("csv", csv), ("md", md.as_str())] {
            let path = self.out().join(format!("{p}.{ext}"));
            terrasweep_core::io::write_atomically(&path, text.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        made.write(self.out())
    }

    /// `p`'s PNG: our value beside the paper's in each group.
    fn bars_beside_paper(
        &self,
        p: Experiment,
        title: &str,
        y_label: &str,
        groups: &[(String, Vec<Option<f64>>)],
        log: bool,
    ) -> anyhow::Result<()> {
        plot::bars(
            &self.png(p),
            title,
            y_label,
            &["terrasweep", "paper"],
            groups,
            log,
        )?;
        Ok(())
    }

    fn png(&self, p: Experiment) -> PathBuf {
        self.out().join(format!("{p}.png"))
    }

    fn table3(&self) -> anyhow::Result<()> {
        let runs = self.runs_of(&COMPARISON)?;
        let mut md = self.header(
            "Table 3: mean task completion time on the held-out task spaces",
            &runs,
        );
        let terrains = self.held_out_terrains().join(", ");
        let _ = writeln!(
            md,
            "Each trained policy flies {} episodes on each held-out task space \
             ({terrains}; start seeds from {EVAL_SEED}); M3 is the time coverage reached M_th, \
             or T_end = {:.0} s when it did not. Ours: the mean over seeds, each seed the mean \
             of its episodes, with its 95 % bootstrap interval over the seeds in brackets (one \
             seed: no interval). \"minus lawnmower\": each seed's mean over the same episodes \
             (same task spaces, same start seeds) of the policy's figure minus the \
             lawnmower's, over the seeds: below zero over its whole interval, the policy is \
             faster (or uses less energy). Near events and collisions are counted with the \
             autopilot's safety stop on, as an operator flies it.\n",
            self.eval_episodes(),
            self.scenario.time.end_s
        );
        md.push_str(
            "| algorithm | seeds | completion time (s) | minus lawnmower (s) | energy per UAV (kJ) \
             | minus lawnmower (kJ) | coverage | reached M_th | near events, collisions | paper \
             (s) |\n|---|---|---|---|---|---|---|---|---|---|\n",
        );
        let mut csv = String::from(
            "algorithm,seeds,completion_time_s,completion_lo_s,completion_hi_s,\
             minus_lawnmower_s,minus_lawnmower_lo_s,minus_lawnmower_hi_s,energy_per_uav_j,\
             energy_lo_j,energy_hi_j,energy_minus_lawnmower_j,energy_minus_lawnmower_lo_j,\
             energy_minus_lawnmower_hi_j,coverage,completed,episodes,near_events,collisions,\
             paper_s\n",
        );
        let mut groups = Vec::new();
        let mut with_stop = Vec::new();
        for (a, rs) in &runs {
            let h = self.held_out_over_seeds(rs, true)?;
            with_stop.push(h);
            let paper = paper::table3(*a);
            let _ = writeln!(
                md,
                "{} {} |",
                held_out_row(*a, rs, &h),
                paper.map_or("-", |p| p.1)
            );
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                a.name(),
                rs.len(),
                cells(Some(h.completion_s)),
                cells(h.paired_completion_s),
                cells(Some(h.energy_per_uav_j)),
                cells(h.paired_energy_per_uav_j),
                h.coverage,
                h.completed,
                h.episodes,
                h.near_events,
                h.collisions,
                paper.map_or(String::new(), |p| p.0.to_string())
            );
            groups.push((
                a.label().to_string(),
                vec![Some(h.completion_s.mean), paper.map(|p| p.0)],
            ));
        }
        let mower = EvalSummary::over_tiles(&self.lawnmower(self.fleet)?, self.scenario.time.end_s);
        let _ = writeln!(
            md,
            "| lawnmower (classical) | - | {:.0} | - | {:.0} | - | {:.3} | {}/{} | {}, {} | - |",
            mower.completion_time_s,
            mower.energy_per_uav_j / 1000.0,
            mower.coverage,
            mower.completed,
            mower.episodes,
            mower.near_events,
            mower.collisions
        );
        let _ = writeln!(
            csv,
            "lawnmower,,{},,,,,,{},,,,,,{},{},{},{},{},",
            mower.completion_time_s,
            mower.energy_per_uav_j,
            mower.coverage,
            mower.completed,
            mower.episodes,
            mower.near_events,
            mower.collisions
        );
        let bound = self.bound_s(self.fleet)?;
        let _ = writeln!(
            md,
            "| bound (`sim::bound`: no pilot completes sooner) | - | {bound:.0} | - | - | - | - | - | - | - |"
        );
        let _ = writeln!(csv, "bound,,{bound},,,,,,,,,,,,,,,,,");
        groups.push((
            "lawnmower".into(),
            vec![Some(mower.completion_time_s), None],
        ));
        groups.push(("bound".into(), vec![Some(bound), None]));
        let _ = writeln!(
            md,
            "\nThe paper's MAPPO \"fails to complete the task within the specified time\" \
             (> 2000 s); it is drawn at 2000 s in the plot. `{}.png` plots both columns.",
            Experiment::Table3
        );
        md.push_str(&self.safety_table(&runs, &with_stop)?);
        self.bars_beside_paper(
            Experiment::Table3,
            "Table 3: mean completion time on the held-out task spaces",
            "completion time (s)",
            &groups,
            false,
        )?;
        self.write(Experiment::Table3, &csv, &md)
    }

    /// What the policies learned about keeping apart: the same held-out episodes flown with
    /// the autopilot's safety stop (as an operator flies them; `with_stop`, per algorithm of
    /// `runs`) and without it, their near events (steps within the safety distance of another
    /// UAV) and collisions.
    fn safety_table(
        &self,
        runs: &[(Algorithm, Vec<RunData>)],
        with_stop: &[OverSeeds],
    ) -> anyhow::Result<String> {
        let mut md = String::from(
            "\n## Safety: with the autopilot's safety stop and without it\n\nThe same \
             episodes; near events are steps a UAV spent within the safety distance of \
             another, collisions steps within the collision distance, summed over every \
             episode of every seed. Without the stop is what the policy itself learned.\n\n\
             | algorithm | seeds | episodes | near events, with | collisions, with | near \
             events, without | collisions, without | completion time without (s) |\n\
             |---|---|---|---|---|---|---|---|\n",
        );
        for ((a, rs), with) in runs.iter().zip(with_stop) {
            let without = self.held_out_over_seeds(rs, false)?;
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {:.0} |",
                a.label(),
                seeds_of(rs),
                with.episodes,
                with.near_events,
                with.collisions,
                without.near_events,
                without.collisions,
                without.completion_s.mean
            );
        }
        Ok(md)
    }

    fn curves_product(
        &self,
        p: Experiment,
        algorithms: &[Algorithm],
        column: &str,
        y_label: &str,
        after: &str,
    ) -> anyhow::Result<()> {
        let runs = self.runs_of(algorithms)?;
        let value = |r: &MetricsRow| {
            if column == "reward" {
                r.reward
            } else {
                r.coverage
            }
        };
        let (title, paper) = match p {
            Experiment::Fig7 => (
                "Figure 7: reward during training",
                "FA-EIMARL reaches the highest reward and converges fastest; MADDPG, MATD3 and \
                 MASAC reach similar, lower levels; MAPPO is the lowest and does not converge \
                 within 2000 episodes.",
            ),
            Experiment::Fig8 => (
                "Figure 8: coverage during training",
                "FA-EIMARL covers the task space best; MADDPG and MATD3 outperform MASAC; MAPPO \
                 is the lowest.",
            ),
            _ => (
                "Figure 11: the ablation, reward during training",
                "Removing either the FEN (EIMARL) or elite imitation (FAMARL) lowers the reward; \
                 EIMARL, without the FEN, is the lowest.",
            ),
        };
        let mut md = self.header(title, &runs);
        let _ = writeln!(
            md,
            "Curves: the {WINDOW}-episode moving average of each run, then the mean (line) and \
             the range (band) over seeds. Below: its last 100 episodes, and M4, the first \
             episode after which the moving average of M1 stays within 5% of its final value \
             (mean over seeds).\n\nThe paper: {paper}\n"
        );
        let _ = writeln!(
            md,
            "| algorithm | seeds | {column}, last 100 episodes | range over seeds | M4 convergence episode |\n|---|---|---|---|---|"
        );
        let mut csv = format!("episode,algorithm,seeds,{column}_mean,{column}_min,{column}_max\n");
        let mut curves = Vec::new();
        for (a, rs) in &runs {
            let per_seed: Vec<Vec<f64>> = rs
                .iter()
                .map(|r| moving_average(&r.rows.iter().map(value).collect::<Vec<_>>()))
                .collect();
            let len = per_seed.iter().map(Vec::len).min().unwrap_or(0);
            let stride = (len / 400).max(1);
            let mut points = Vec::new();
            for e in (0..len).filter(|e| e % stride == stride - 1 || *e + 1 == len) {
                let values: Vec<f64> = per_seed.iter().map(|s| s[e]).collect();
                let (mean, lo, hi) = spread(&values);
                points.push(((e + 1) as f64, mean, lo, hi));
                let _ = writeln!(csv, "{},{},{},{mean},{lo},{hi}", e + 1, a.name(), rs.len());
            }
            curves.push(Curve {
                label: format!(
                    "{} ({} seed{})",
                    a.label(),
                    rs.len(),
                    if rs.len() == 1 { "" } else { "s" }
                ),
                points,
            });
            let tail: Vec<f64> = rs
                .iter()
                .map(|r| {
                    let v: Vec<f64> = r.rows.iter().rev().take(100).map(value).collect();
                    spread(&v).0
                })
                .collect();
            let m4: Vec<f64> = rs
                .iter()
                .filter_map(|r| {
                    convergence_episode(&r.rows.iter().map(|x| x.reward).collect::<Vec<_>>())
                })
                .map(|e| e as f64)
                .collect();
            let (mean, lo, hi) = spread(&tail);
            let _ = writeln!(
                md,
                "| {} | {} | {mean:.3} | {lo:.3}-{hi:.3} | {:.0} |",
                a.label(),
                seeds_of(rs),
                spread(&m4).0
            );
        }
        md.push_str(after);
        plot::curves(&self.png(p), title, "episode", y_label, &curves)?;
        self.write(p, &csv, &md)
    }

    /// Figure 11's second table: what each ablation's policies fly on the held-out task
    /// spaces, over seeds and paired with the lawnmower, as Table 3 gives it.
    fn ablation_held_out(&self) -> anyhow::Result<String> {
        let runs = self.runs_of(&ABLATION)?;
        let mut md = format!(
            "\n## On the held-out task spaces\n\nEach policy flies {} episodes on each of {}; \
             the mean over seeds with its 95 % bootstrap interval over the seeds, and each \
             seed's mean over the same episodes minus the lawnmower's, over the seeds (as in \
             Table 3).\n\n| algorithm | seeds | completion time (s) | minus lawnmower (s) | \
             energy per UAV (kJ) | minus lawnmower (kJ) | coverage | reached M_th | near \
             events, collisions |\n|---|---|---|---|---|---|---|---|---|\n",
            self.eval_episodes(),
            self.held_out_terrains().join(", ")
        );
        for (a, rs) in &runs {
            let h = self.held_out_over_seeds(rs, true)?;
            let _ = writeln!(md, "{}", held_out_row(*a, rs, &h));
        }
        let mower = EvalSummary::over_tiles(&self.lawnmower(self.fleet)?, self.scenario.time.end_s);
        let _ = writeln!(
            md,
            "| lawnmower (classical) | - | {:.0} | - | {:.0} | - | {:.3} | {}/{} | {}, {} |",
            mower.completion_time_s,
            mower.energy_per_uav_j / 1000.0,
            mower.coverage,
            mower.completed,
            mower.episodes,
            mower.near_events,
            mower.collisions
        );
        Ok(md)
    }

    fn table4(&self) -> anyhow::Result<()> {
        let mut md = self.header(
            "Table 4: inference time per decision step against the number of UAVs",
            &[],
        );
        let _ = writeln!(
            md,
            "FA-EIMARL's decision step for the whole fleet (observations, FEN features, every \
             actor), median of 5 x 500 calls (`terrasweep bench policy --uavs N`), networks of \
             the preset's sizes.\n\n| UAVs | ours (ms) | paper (ms) |\n|---|---|---|"
        );
        let mut csv = String::from("uavs,inference_ms,paper_ms\n");
        let mut groups = Vec::new();
        for (i, &n) in FLEETS.iter().enumerate() {
            let ms = self.inference_ms(Algorithm::FaEimarl, n)?;
            let _ = writeln!(md, "| {n} | {ms:.4} | {} |", paper::TABLE4_MS[i]);
            let _ = writeln!(csv, "{n},{ms},{}", paper::TABLE4_MS[i]);
            groups.push((
                format!("{n} UAVs"),
                vec![Some(ms), Some(paper::TABLE4_MS[i])],
            ));
        }
        self.bars_beside_paper(
            Experiment::Table4,
            "Table 4: inference per decision step",
            "ms (log)",
            &groups,
            true,
        )?;
        self.write(Experiment::Table4, &csv, &md)
    }

    fn inference_ms(&self, algorithm: Algorithm, uavs: usize) -> anyhow::Result<f64> {
        let mut scenario = self.eval_scenario(uavs)?;
        scenario.fleet.uavs = uavs;
        let device = crate::device(crate::DeviceChoice::Cpu).map_err(anyhow::Error::msg)?;
        Ok(crate::bench::policy(algorithm, &self.options.preset, scenario, device)?.inference_ms)
    }

    /// Table 5 from one training: the preset fleet's FA-EIMARL policies flown by every fleet
    /// of [`TABLE5_FLEETS`] (the paper's and issue 18's), each beside the lawnmower with the
    /// same fleet on the same episodes.
    fn table5(&self) -> anyhow::Result<()> {
        let runs = self.runs(Algorithm::FaEimarl, self.fleet)?;
        if runs.is_empty() {
            bail!(
                "no complete FA-EIMARL run of {} UAVs in {} yet",
                self.fleet,
                self.out().display()
            );
        }
        let budget = [(Algorithm::FaEimarl, runs.clone())];
        let mut md = self.header("Table 5: reward against the number of UAVs", &budget);
        let _ = writeln!(
            md,
            "One training: FA-EIMARL's policies trained with {} UAVs (seeds {}), each flown by \
             every fleet below on the held-out task spaces ({} episodes each; a fleet larger \
             than the trained one takes the actors in turn), and the lawnmower with the same \
             fleet on the same episodes. Means over seeds with their 95 % bootstrap interval \
             over the seeds; \"minus lawnmower\" paired per episode, then over seeds. The \
             total task reward is the reward per agent times the fleet; the paper's absolute \
             rewards depend on unit choices it does not state (SPEC 11), so compare the \
             trend. \"bound\": the completion time no pilot can beat on these episodes \
             (`sim::bound`).\n\n| UAVs | reached M_th | completion time (s) | bound (s) | \
             lawnmower (s) | minus lawnmower (s) | energy per UAV (kJ) | lawnmower (kJ) | \
             reward per agent | lawnmower | total reward | paper total reward |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|",
            self.fleet,
            seeds_of(&runs),
            self.eval_episodes()
        );
        let mut csv = String::from(
            "uavs,seeds,completed,episodes,completion_time_s,completion_lo_s,completion_hi_s,\
             lawnmower_completion_time_s,minus_lawnmower_s,minus_lawnmower_lo_s,\
             minus_lawnmower_hi_s,energy_per_uav_j,energy_lo_j,energy_hi_j,\
             lawnmower_energy_per_uav_j,reward_per_agent,lawnmower_reward_per_agent,\
             total_reward,paper_total_reward,bound_s\n",
        );
        let mut groups = Vec::new();
        for &n in &TABLE5_FLEETS {
            let h = self.held_out_over_seeds_flown(&runs, true, n)?;
            let bound = self.bound_s(n)?;
            let mower = EvalSummary::over_tiles(&self.lawnmower(n)?, self.scenario.time.end_s);
            let paper = FLEETS
                .iter()
                .position(|f| *f == n)
                .map(|i| paper::TABLE5_REWARD[i]);
            let total = h.reward_per_agent * n as f64;
            let _ = writeln!(
                md,
                "| {n} | {}/{} | {} | {bound:.0} | {:.0} | {} | {} | {:.0} | {:.1} | {:.1} | \
                 {total:.1} | {} |",
                h.completed,
                h.episodes,
                shown(h.completion_s, h.seeds, 1.0),
                mower.completion_time_s,
                h.paired_completion_s
                    .map_or("-".into(), |d| shown(d, h.seeds, 1.0)),
                shown(h.energy_per_uav_j, h.seeds, 1e-3),
                mower.energy_per_uav_j / 1000.0,
                h.reward_per_agent,
                mower.reward_per_agent,
                paper.map_or("-".into(), |p| p.to_string())
            );
            let _ = writeln!(
                csv,
                "{n},{},{},{},{},{},{},{},{},{},{},{},{},{bound}",
                h.seeds,
                h.completed,
                h.episodes,
                cells(Some(h.completion_s)),
                mower.completion_time_s,
                cells(h.paired_completion_s),
                cells(Some(h.energy_per_uav_j)),
                mower.energy_per_uav_j,
                h.reward_per_agent,
                mower.reward_per_agent,
                total,
                paper.map_or(String::new(), |p| p.to_string())
            );
            groups.push((format!("{n} UAVs"), vec![Some(total), paper]));
        }
        self.bars_beside_paper(
            Experiment::Table5,
            "Table 5: total task reward against fleet size",
            "reward",
            &groups,
            false,
        )?;
        self.write(Experiment::Table5, &csv, &md)
    }

    /// The DQPN pretrained for the experiments (`OUT/dqpn/`), trained now if missing.
    fn dqpn_report(&self) -> anyhow::Result<crate::dqpn::DqpnReport> {
        let dir = self.out().join("dqpn");
        let path = dir.join("report.json");
        if let Ok(text) = terrasweep_core::io::read_text(&path)
            && let Ok(r) = serde_json::from_str(&text)
        {
            return Ok(r);
        }
        (self.say)("pretraining the DQPN");
        let device = crate::device(crate::DeviceChoice::Cpu).map_err(anyhow::Error::msg)?;
        crate::pretrain::pretrain_dqpn(
            &self.options.preset,
            &self.scenario,
            0,
            device,
            &dir,
            &mut |_| {},
        )
    }

    fn table6(&self) -> anyhow::Result<()> {
        let r = self.dqpn_report()?;
        let mut md = self.header(
            "Table 6: DQPN prediction against the exact computation",
            &[],
        );
        let (predict_ms, exact_ms) = (r.predict_us / 1e3, r.exact_us / 1e3);
        let _ = writeln!(
            md,
            "One DP's detection quality, as the simulator computes it: the DQPN's prediction \
             against the exact evaluation of its 10,000 cells (`terrasweep pretrain dqpn`, \
             {} epochs, held-out task spaces {:?}). Held-out MAE {:.4}, max error {:.4}.\n\n| approach | ours (ms) | paper (ms) |\n|---|---|---|\n| DQPN prediction | {predict_ms:.4} | 0.4442 |\n| direct computation | {exact_ms:.4} | 525.9 |\n\nSpeed-up: ours {:.1}x, the paper's 1184x.",
            r.epochs,
            self.options.preset.held_out_tiles,
            r.mae,
            r.max_error,
            exact_ms / predict_ms.max(1e-12)
        );
        let csv = format!(
            "approach,time_ms,paper_ms\ndqpn,{predict_ms},0.4442\nexact,{exact_ms},525.9\n"
        );
        let groups = vec![
            (
                "DQPN prediction".to_string(),
                vec![Some(predict_ms), Some(0.4442)],
            ),
            (
                "direct computation".to_string(),
                vec![Some(exact_ms), Some(525.9)],
            ),
        ];
        self.bars_beside_paper(
            Experiment::Table6,
            "Table 6: time per DP detection quality",
            "ms (log)",
            &groups,
            true,
        )?;
        self.write(Experiment::Table6, &csv, &md)
    }

    fn fig10(&self) -> anyhow::Result<()> {
        let r = self.dqpn_report()?;
        let mut md = self.header("Figure 10: DQPN loss during training", &[]);
        let _ = writeln!(
            md,
            "Mean squared error per epoch on the training samples and on the held-out task \
             spaces. The paper shows the loss falling quickly and staying low. Ours after {} \
             epochs: training MSE {:.5}, held-out MSE {:.5} (MAE {:.4}).",
            r.epochs,
            r.loss.last().map_or(f64::NAN, |l| l.0),
            r.loss.last().map_or(f64::NAN, |l| l.1),
            r.mae
        );
        let mut csv = String::from("epoch,train_mse,held_out_mse\n");
        for (i, (a, b)) in r.loss.iter().enumerate() {
            let _ = writeln!(csv, "{},{a},{b}", i + 1);
        }
        let curve = |label: &str, f: fn(&(f64, f64)) -> f64| Curve {
            label: label.into(),
            points: r
                .loss
                .iter()
                .enumerate()
                .map(|(i, l)| ((i + 1) as f64, f(l), f(l), f(l)))
                .collect(),
        };
        plot::curves(
            &self.png(Experiment::Fig10),
            "Figure 10: DQPN loss",
            "epoch",
            "MSE",
            &[curve("training", |l| l.0), curve("held out", |l| l.1)],
        )?;
        self.write(Experiment::Fig10, &csv, &md)
    }

    fn table7(&self) -> anyhow::Result<()> {
        let runs = self.runs_of(&[Algorithm::FaEimarl])?;
        let mut md = self.header("Table 7: the cost of elite imitation", &runs);
        let _ = writeln!(
            md,
            "Each imitation flies one evaluation episode without exploration noise and blends \
             the elite's parameters into every other actor (Eq. 39); its wall time is the \
             `ei_overhead_s` column of `metrics.csv`. Parameters: those of one actor times the \
             actors that copy it.\n\n| | imitations | mean overhead (ms) | parameters copied | total overhead (ms) | share of training time |\n|---|---|---|---|---|---|"
        );
        let mut csv = String::from(
            "seed,imitations,mean_overhead_ms,parameters,total_overhead_ms,share_of_training\n",
        );
        let mut mean_ms = Vec::new();
        let mut total_ms = Vec::new();
        for r in &runs[0].1 {
            let overheads: Vec<f64> = r
                .rows
                .iter()
                .filter(|x| x.ei_elite.is_some())
                .filter_map(|x| x.ei_overhead_s)
                .collect();
            let total = overheads.iter().sum::<f64>() * 1e3;
            let mean = total / overheads.len().max(1) as f64;
            let wall = r.rows.last().map_or(0.0, |x| x.wall_s);
            let parameters = self.copied_parameters(&r.dir)?;
            let _ = writeln!(
                md,
                "| seed {} | {} | {mean:.2} | {parameters} | {total:.1} | {:.3}% |",
                r.spec.seed,
                overheads.len(),
                100.0 * total / 1e3 / wall.max(1e-9)
            );
            let _ = writeln!(
                csv,
                "{},{},{mean},{parameters},{total},{}",
                r.spec.seed,
                overheads.len(),
                total / 1e3 / wall.max(1e-9)
            );
            mean_ms.push(mean);
            total_ms.push(total);
        }
        let _ = writeln!(md, "| paper | - | 85.09 | 2300 | 872.2 | - |");
        let _ = writeln!(csv, "paper,,85.09,2300,872.2,");
        let groups = vec![
            (
                "mean overhead (ms)".to_string(),
                vec![Some(spread(&mean_ms).0), Some(85.09)],
            ),
            (
                "total overhead (ms)".to_string(),
                vec![Some(spread(&total_ms).0), Some(872.2)],
            ),
        ];
        self.bars_beside_paper(
            Experiment::Table7,
            "Table 7: elite imitation overhead",
            "ms (log)",
            &groups,
            true,
        )?;
        self.write(Experiment::Table7, &csv, &md)
    }

    /// Parameters one imitation copies: one actor's, into every other actor.
    fn copied_parameters(&self, dir: &Path) -> anyhow::Result<usize> {
        let meta = Policy::read_meta(dir).context("the run has no readable policy")?;
        let feat = meta.fen.as_ref().map_or(0, |f| f.features);
        let mut sizes = vec![meta.obs_len + feat];
        sizes.extend(&meta.actor_hidden);
        sizes.push(crate::replay::ACTION_LEN);
        let per_actor: usize = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
        Ok(per_actor * meta.agents.saturating_sub(1))
    }

    fn table8(&self) -> anyhow::Result<()> {
        let mut md = self.header(
            "Table 8: inference time per decision step, per algorithm",
            &[],
        );
        let _ = writeln!(
            md,
            "One decision step for the {} UAVs (observations, FEN features where the algorithm \
             has them, every actor), median of 5 x 500 calls, networks of the preset's sizes. \
             Target: under 0.1 ms for every algorithm.\n\n| algorithm | ours (ms) | paper (ms) |\n|---|---|---|",
            self.fleet
        );
        let mut csv = String::from("algorithm,inference_ms,paper_ms\n");
        let mut groups = Vec::new();
        for a in COMPARISON {
            let ms = self.inference_ms(a, self.fleet)?;
            let paper = paper::table8_ms(a);
            let _ = writeln!(
                md,
                "| {} | {ms:.4} | {} |",
                a.label(),
                paper.map_or("-".into(), |p| p.to_string())
            );
            let _ = writeln!(
                csv,
                "{},{ms},{}",
                a.name(),
                paper.map_or(String::new(), |p| p.to_string())
            );
            groups.push((a.label().to_string(), vec![Some(ms), paper]));
        }
        self.bars_beside_paper(
            Experiment::Table8,
            "Table 8: inference per decision step",
            "ms (log)",
            &groups,
            true,
        )?;
        self.write(Experiment::Table8, &csv, &md)
    }

    fn fig9(&self) -> anyhow::Result<()> {
        // The FEN of FA-EIMARL's first seed is the preset's, pretrained with seed 0; otherwise
        // one is pretrained now.
        let seeded = RunSpec {
            algorithm: Algorithm::FaEimarl,
            uavs: self.fleet,
            seed: 0,
            preset_fleet: true,
        }
        .dir(self.out())
        .join("fen");
        let dir = if seeded.join("report.json").is_file() {
            seeded
        } else {
            self.out().join("fen")
        };
        let path = dir.join("report.json");
        let report: crate::fen::FenReport = match terrasweep_core::io::read_text(&path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
        {
            Some(r) => r,
            None => {
                (self.say)("pretraining the FEN");
                let device = crate::device(crate::DeviceChoice::Cpu).map_err(anyhow::Error::msg)?;
                crate::pretrain::pretrain_fen(
                    &self.options.preset,
                    &self.scenario,
                    0,
                    device,
                    &dir,
                    &mut |_| {},
                )?
                .1
            }
        };
        let mut md = self.header(
            "Figure 9: FEN cost against the number of sampled points",
            &[],
        );
        let _ = writeln!(
            md,
            "One forward pass of the FEN for 4 UAVs against the points each UAV's array holds \
             (`{}`). The paper: the cost grows less than linearly with the points and stays \
             small beside the UAVs' inference time.\n\n| points | ours (us) |\n|---|---|",
            path.display()
        );
        let mut csv = String::from("points,forward_us\n");
        for (p, us) in &report.cost_us_by_points {
            let _ = writeln!(md, "| {p} | {us:.1} |");
            let _ = writeln!(csv, "{p},{us}");
        }
        let points: Vec<(f64, f64, f64, f64)> = report
            .cost_us_by_points
            .iter()
            .map(|&(p, us)| (p as f64, us, us, us))
            .collect();
        plot::curves(
            &self.png(Experiment::Fig9),
            "Figure 9: FEN forward pass cost",
            "sampled points",
            "microseconds (4 UAVs)",
            &[Curve {
                label: "terrasweep".into(),
                points,
            }],
        )?;
        self.write(Experiment::Fig9, &csv, &md)
    }

    /// FA-EIMARL's first complete run: the policy the views fly.
    fn view_policy(&self) -> anyhow::Result<RunData> {
        self.runs(Algorithm::FaEimarl, self.fleet)?
            .into_iter()
            .next()
            .context("no complete FA-EIMARL run yet")
    }

    fn fig12(&self) -> anyhow::Result<()> {
        let run = self.view_policy()?;
        let terrain = self
            .held_out_terrains()
            .into_iter()
            .next()
            .context("the preset holds no task space out")?;
        let pilot = crate::policy::load_pilot(&run.dir).map_err(anyhow::Error::msg)?;
        let mission =
            evaluation::mission_over(&self.eval_scenario(self.fleet)?, &terrain, Path::new("."))?;
        let flown = evaluation::fly_episodes(&mission, &pilot, 1, EVAL_SEED, true, &mut |_| {});
        let Some((episode, Some(trajectory))) = flown.into_iter().next() else {
            bail!("the flight recorded no trajectory");
        };
        let side = mission.terrain.size_m;
        let posts = 200;
        let heights: Vec<f32> = (0..posts)
            .flat_map(|r| (0..posts).map(move |c| (r, c)))
            .map(|(r, c)| {
                let (x, y) = (
                    (c as f64 + 0.5) * side / posts as f64,
                    (r as f64 + 0.5) * side / posts as f64,
                );
                mission.terrain.elevation_m(x, y) as f32 + mission.terrain.base_elevation_m as f32
            })
            .collect();
        let paths: Vec<(String, Vec<(f64, f64)>)> = trajectory
            .tracks
            .iter()
            .enumerate()
            .map(|(i, t)| {
                (
                    format!("UAV {}", i + 1),
                    t.iter().map(|p| (p.position_m.x, p.position_m.y)).collect(),
                )
            })
            .collect();
        let m = &episode.metrics;
        let title = format!(
            "Figure 12: {} over {terrain}, coverage {:.3}",
            Algorithm::FaEimarl.label(),
            m.coverage
        );
        plot::top_view(
            &self.png(Experiment::Fig12),
            &title,
            &heights,
            posts,
            side,
            &paths,
        )?;
        let mut md = self.header(
            "Figure 12: trained trajectories over the elevation heatmap",
            &[],
        );
        let _ = writeln!(
            md,
            "FA-EIMARL (`{}`, seed {}) flies held-out task space {terrain} from start seed \
             {EVAL_SEED}: coverage {:.3}, completion time {}, {} redundant detections, {} \
             fly-outs. Elevations are above the geoid. The paper's figure shows high coverage \
             with little overlap, each UAV finding its own part of the task space. The \
             trajectory is `fig12.csv` (`terrasweep export` turns it into a QGroundControl plan).",
            run.dir.display(),
            run.spec.seed,
            m.coverage,
            m.completion_time_s
                .map_or("not reached".into(), |t| format!("{t:.0} s")),
            m.redundant,
            m.flyouts
        );
        self.write(Experiment::Fig12, &trajectory.to_csv(), &md)
    }

    fn fig13(&self) -> anyhow::Result<()> {
        let run = self.view_policy()?;
        let terrain = self
            .held_out_terrains()
            .into_iter()
            .next()
            .context("the preset holds no task space out")?;
        let exe = std::env::current_exe().context("cannot find the terrasweep binary")?;
        let png = self.png(Experiment::Fig13);
        let start_at = (self.scenario.time.end_s * 0.5).round();
        let policy = format!("policy:{}", run.dir.display());
        let args: Vec<String> = [
            "app",
            "--render",
            "offscreen",
            "--planner",
            &policy,
            "--terrain",
            &terrain,
            "--view",
            "3d",
            "--start-at",
            &start_at.to_string(),
            "--size",
            "1280x720",
            "--out",
            &png.display().to_string(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        (self.say)("rendering the 3D view");
        let output = std::process::Command::new(&exe)
            .args(&args)
            .output()
            .with_context(|| format!("cannot run {}", exe.display()))?;
        if !output.status.success() {
            bail!(
                "the app's offscreen render failed ({}): {}",
                output.status,
                String::from_utf8_lossy(&output.stderr).trim()
            );
        }
        let command = format!("terrasweep {}", args.join(" "));
        let mut md = self.header("Figure 13: the 3D view of trained trajectories", &[]);
        let _ = writeln!(
            md,
            "A headless render from the app (Vulkan, software rendering on a CPU-only machine): \
             FA-EIMARL flying held-out task space {terrain}, {start_at:.0} s into the mission, \
             with the coverage heatmap on the terrain. Made by `{command}`. The paper's figure \
             shows the UAVs keeping a steady height over the changing elevation."
        );
        self.write(Experiment::Fig13, &format!("command\n\"{command}\"\n"), &md)
    }
}

/// An interval over seeds in a markdown cell, scaled (1e-3: J to kJ); one seed has none.
fn shown(i: Interval, seeds: usize, scale: f64) -> String {
    let i = i.scaled(scale);
    if seeds > 1 {
        format!("{i:.0}")
    } else {
        format!("{:.0}", i.mean)
    }
}

/// An interval as three CSV cells (mean, lo, hi), empty without one.
fn cells(i: Option<Interval>) -> String {
    match i {
        Some(i) => format!("{},{},{}", i.mean, i.lo, i.hi),
        None => ",,".into(),
    }
}

/// A markdown row of an algorithm's held-out figures over seeds (Table 3's columns but the
/// paper's), ending in `|`.
fn held_out_row(a: Algorithm, runs: &[RunData], h: &OverSeeds) -> String {
    format!(
        "| {} | {} | {} | {} | {} | {} | {:.3} | {}/{} | {}, {} |",
        a.label(),
        seeds_of(runs),
        shown(h.completion_s, h.seeds, 1.0),
        h.paired_completion_s
            .map_or("-".into(), |d| shown(d, h.seeds, 1.0)),
        shown(h.energy_per_uav_j, h.seeds, 1e-3),
        h.paired_energy_per_uav_j
            .map_or("-".into(), |d| shown(d, h.seeds, 1e-3)),
        h.coverage,
        h.completed,
        h.episodes,
        h.near_events,
        h.collisions,
    )
}

fn seeds_of(runs: &[RunData]) -> String {
    runs.iter()
        .map(|r| r.spec.seed.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The runs `plan` needs that are not complete, for a message.
pub fn missing(plan: &super::Plan, options: &ExperimentOptions) -> Vec<String> {
    plan.pending(options)
        .iter()
        .map(|(r, _)| r.label())
        .collect()
}
