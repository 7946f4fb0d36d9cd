//! An experiment's plan as Slurm jobs (`--emit slurm`): a job array with one
//! `terrasweep train` per run (each resumes from its checkpoint when it has one, so a task
//! that was preempted or timed out can simply be resubmitted), and a collection job that
//! depends on the whole array and builds the same products as a local run
//! (`terrasweep experiment NAME --collect OUT`). Paths are absolute, for a shared file system.

use super::{ExperimentOptions, Plan};
use anyhow::Context;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `'text'` for the shell.
fn quoted(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

/// What `--emit slurm` wrote.
#[derive(Debug, Clone)]
pub struct Emitted {
    pub dir: PathBuf,
    pub tasks: usize,
    pub submit: PathBuf,
}

/// `--preset` for a script that runs elsewhere: a path made absolute, a bundled name as is.
fn preset_argument(preset: &str) -> String {
    let path = Path::new(preset);
    if matches!(preset, "quick" | "paper") || !path.exists() {
        return preset.to_string();
    }
    std::path::absolute(path).map_or(preset.to_string(), |p| p.display().to_string())
}

/// The `terrasweep train` command of each run of the plan (without `--resume`).
pub fn train_commands(
    plan: &Plan,
    options: &ExperimentOptions,
    out: &Path,
) -> anyhow::Result<Vec<(PathBuf, Vec<String>)>> {
    let preset = preset_argument(&options.preset_arg);
    let mut commands = Vec::new();
    for run in &plan.runs {
        let dir = run.dir(out);
        let mut args: Vec<String> = [
            "train",
            "--algo",
            run.algorithm.name(),
            "--preset",
            &preset,
            "--seed",
            &run.seed.to_string(),
            "--episodes",
            &options.episodes.to_string(),
            "--device",
            &options.device_arg,
            "--out",
            &dir.display().to_string(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        if !run.preset_fleet {
            let scenario = out
                .join("scenarios")
                .join(format!("uavs-{}.toml", run.uavs));
            args.push("--scenario".into());
            args.push(scenario.display().to_string());
        }
        commands.push((dir, args));
    }
    Ok(commands)
}

/// Writes `OUT/slurm/`: `train.sbatch` (the array), `collect.sbatch`, `plan.txt` (the train
/// commands, one per array index) and `submit.sh`; and the scenario files of other fleets.
pub fn emit(
    plan: &Plan,
    options: &ExperimentOptions,
    extra_args: &[String],
) -> anyhow::Result<Emitted> {
    let out =
        std::path::absolute(&options.out).context("cannot make the output folder absolute")?;
    let dir = out.join("slurm");
    std::fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("cannot create {}", dir.display()))?;
    for run in plan.runs.iter().filter(|r| !r.preset_fleet) {
        let path = out
            .join("scenarios")
            .join(format!("uavs-{}.toml", run.uavs));
        let text = options.scenario_for(run.uavs).to_toml()?;
        std::fs::create_dir_all(out.join("scenarios"))
            .with_context(|| format!("cannot create {}", out.join("scenarios").display()))?;
        terrasweep_core::io::write_atomically(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let exe = std::env::current_exe().context("cannot find the terrasweep binary")?;
    let exe = exe.display().to_string();
    let name = plan.experiment.name();
    let commands = train_commands(plan, options, &out)?;
    let write = |file: &str, text: &str| -> anyhow::Result<PathBuf> {
        let path = dir.join(file);
        terrasweep_core::io::write_atomically(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(path)
    };

    let mut plan_txt = String::new();
    for (_, args) in &commands {
        let _ = writeln!(
            plan_txt,
            "terrasweep {}",
            args.iter().map(|a| quoted(a)).collect::<Vec<_>>().join(" ")
        );
    }
    write("plan.txt", &plan_txt)?;

    let mut array = format!(
        "#!/bin/bash\n\
         # terrasweep experiment {name}: one training run per array index (plan.txt lists them).\n\
         # A run that has a checkpoint resumes from it; a finished one returns at once.\n\
         #SBATCH --job-name=terrasweep-{name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={logs}/train-%a.txt\n\
         set -euo pipefail\n\
         TERRASWEEP=${{TERRASWEEP:-{exe}}}\n\
         case \"$SLURM_ARRAY_TASK_ID\" in\n",
        last = commands.len().saturating_sub(1),
        logs = dir.join("logs").display(),
        exe = quoted(&exe),
    );
    for (i, (run_dir, args)) in commands.iter().enumerate() {
        let _ = writeln!(
            array,
            "  {i}) out={}; args=({}) ;;",
            quoted(&run_dir.display().to_string()),
            args.iter().map(|a| quoted(a)).collect::<Vec<_>>().join(" ")
        );
    }
    array.push_str(
        "  *) echo \"no run $SLURM_ARRAY_TASK_ID in this plan\" >&2; exit 2 ;;\n\
         esac\n\
         if [ -f \"$out/checkpoint.safetensors\" ]; then args+=(--resume); fi\n\
         exec \"$TERRASWEEP\" \"${args[@]}\"\n",
    );
    write("train.sbatch", &array)?;

    let mut collect_args = vec![
        "experiment".to_string(),
        name.to_string(),
        "--preset".into(),
        preset_argument(&options.preset_arg),
        "--collect".into(),
        out.display().to_string(),
    ];
    collect_args.extend(extra_args.iter().cloned());
    let collect = format!(
        "#!/bin/bash\n\
         # terrasweep experiment {name}: the tables and plots, once every training run is done.\n\
         #SBATCH --job-name=terrasweep-{name}-collect\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={log}\n\
         set -euo pipefail\n\
         TERRASWEEP=${{TERRASWEEP:-{exe}}}\n\
         exec \"$TERRASWEEP\" {args}\n",
        log = dir.join("logs").join("collect.txt").display(),
        exe = quoted(&exe),
        args = collect_args
            .iter()
            .map(|a| quoted(a))
            .collect::<Vec<_>>()
            .join(" "),
    );
    write("collect.sbatch", &collect)?;

    let submit_text = format!(
        "#!/bin/bash\n\
         # Submits the training array, then the collection job to run after all of it succeeded.\n\
         # Extra arguments go to both sbatch calls (a partition, an account: -p NAME -A NAME).\n\
         set -euo pipefail\n\
         cd {dir}\n\
         {runs}\
         echo \"collection job $(sbatch --parsable \"$@\" ${{dependency[@]+\"${{dependency[@]}}\"}} collect.sbatch)\"\n",
        dir = quoted(&dir.display().to_string()),
        runs = if commands.is_empty() {
            "dependency=()\n".to_string()
        } else {
            "array=$(sbatch --parsable \"$@\" train.sbatch)\n\
             echo \"training array $array\"\n\
             dependency=(--dependency=afterok:\"$array\")\n"
                .to_string()
        },
    );
    let submit = write("submit.sh", &submit_text)?;
    Ok(Emitted {
        dir,
        tasks: commands.len(),
        submit,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Algorithm;
    use crate::experiment::Experiment;
    use crate::preset::Preset;

    #[test]
    fn the_array_names_one_resumable_train_per_run_and_the_collection_depends_on_it() {
        let out = std::env::temp_dir().join(format!("terrasweep-slurm-{}", std::process::id()));
        let options = ExperimentOptions {
            preset_arg: "quick".into(),
            preset: Preset::named("quick").unwrap(),
            out: out.clone(),
            seeds: 1,
            only: Some(vec![Algorithm::FaEimarl, Algorithm::Mappo]),
            episodes: 2,
            resume: false,
            jobs: 1,
            device: tch::Device::Cpu,
            device_arg: "cpu".into(),
        };
        let plan = Plan::new(Experiment::Table3, &options).unwrap();
        let e = emit(&plan, &options, &["--seeds".into(), "1".into()]).unwrap();
        assert_eq!(e.tasks, 2);
        let array = std::fs::read_to_string(e.dir.join("train.sbatch")).unwrap();
        assert!(array.contains("#SBATCH --array=0-1"), "{array}");
        assert!(array.contains("'--algo' 'fa-eimarl'") && array.contains("'--algo' 'mappo'"));
        assert!(array.contains("'--episodes' '2'") && array.contains("args+=(--resume)"));
        let collect = std::fs::read_to_string(e.dir.join("collect.sbatch")).unwrap();
        assert!(
            collect.contains("'--collect'") && collect.contains("'--seeds' '1'"),
            "{collect}"
        );
        let submit = std::fs::read_to_string(&e.submit).unwrap();
        assert!(submit.contains("--dependency=afterok"), "{submit}");
        let plan_txt = std::fs::read_to_string(e.dir.join("plan.txt")).unwrap();
        assert_eq!(plan_txt.lines().count(), 2);
        std::fs::remove_dir_all(&out).unwrap();
    }

    #[test]
    fn quoting_survives_quotes() {
        assert_eq!(quoted("a'b"), r"'a'\''b'");
    }
}
