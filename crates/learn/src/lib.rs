//! Learning (the `terrasweep-learn` crate): FA-EIMARL (SPEC 9, paper Sec 5), its ablations and
//! the four baselines on libtorch through tch, driving the one simulator.
//!
//! - `config` (a leaf): the algorithms, how each learns, the `[learner]` table they share;
//!   `clock` (a leaf): the civil date and time, UTC;
//! - `nn`: ensembles of MLPs, Adam with checkpointable state, soft updates and blending;
//! - `dqpn`, `fen`: the detection quality prediction and feature extraction networks;
//!   `pretrain`: their pretraining, alone or for a run;
//! - `replay`, `rollout`: the replay buffer and decision-level episodes over `sim::batch`,
//!   shared by every learner;
//! - `actor` (the actors' heads) and `critic` (the centralised view, the Q critics and the TD
//!   target), shared by `td3` (FA-EIMARL's learner, MATD3, MADDPG), `sac` (MASAC) and `ppo`
//!   (MAPPO); `preset` above them (the experiment's configuration, theirs included);
//!   `learner`, the dispatcher, on top; `elite`: elite imitation;
//! - `train`: Algorithm 3 with checkpoints and resume; `metrics`: metrics.csv; `steering`:
//!   changes to a running training (a reward weight, the elite-imitation schedule, imitate
//!   now, stop) and their log; `policy`: a trained policy as a pilot.
//!
//! libtorch runs with one intra-op thread per learner: on this kind of machine more threads
//! made small updates several times slower.

pub mod actor;
pub mod bench;
pub mod checkpoint;
pub mod clock;
pub mod config;
pub mod critic;
pub mod dqn;
pub mod dqpn;
pub mod elite;
pub mod experiment;
pub mod fen;
pub mod learner;
pub mod map_net;
pub mod map_ppo;
pub mod metrics;
pub mod nn;
pub mod policy;
pub mod ppo;
pub mod preset;
pub mod pretrain;
pub mod replay;
pub mod rollout;
pub mod sac;
pub mod steering;
pub mod td3;
pub mod teacher;
pub mod train;

use std::str::FromStr;
use tch::Device;

/// `--device`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceChoice {
    Cpu,
    Cuda,
    /// CUDA when libtorch sees a GPU, otherwise the CPU.
    Auto,
}

impl FromStr for DeviceChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "cpu" => Ok(DeviceChoice::Cpu),
            "cuda" => Ok(DeviceChoice::Cuda),
            "auto" => Ok(DeviceChoice::Auto),
            _ => Err(format!("unknown device {s:?}: expected cpu, cuda or auto")),
        }
    }
}

/// Where libtorch's libraries are (baked in at build time).
const LIBTORCH_LIB: Option<&str> = option_env!("TERRASWEEP_LIBTORCH_LIB");

/// Loads libtorch's CUDA library, which the linker leaves out when nothing names it; tch sees
/// a GPU only once it is loaded.
fn load_cuda() -> Result<(), String> {
    let dir = LIBTORCH_LIB.ok_or("this build does not know where libtorch is")?;
    let path = std::path::Path::new(dir).join("libtorch_cuda.so");
    if !path.is_file() {
        return Err(format!(
            "{} is missing: the libtorch installed is a CPU build",
            path.display()
        ));
    }
    let c_path =
        std::ffi::CString::new(path.to_string_lossy().as_bytes()).map_err(|e| e.to_string())?;
    // SAFETY: a valid NUL-terminated path; the library stays loaded for the process's life.
    let handle = unsafe { libc::dlopen(c_path.as_ptr(), libc::RTLD_NOW | libc::RTLD_GLOBAL) };
    if handle.is_null() {
        // SAFETY: dlerror returns a static NUL-terminated string or null.
        let reason = unsafe {
            let e = libc::dlerror();
            if e.is_null() {
                "unknown error".to_string()
            } else {
                std::ffi::CStr::from_ptr(e).to_string_lossy().into_owned()
            }
        };
        return Err(format!(
            "cannot load {}: {reason} (the CUDA libraries PyTorch needs are not installed; \
             `TERRASWEEP_CUDA=1 bash scripts/setup` installs them)",
            path.display()
        ));
    }
    Ok(())
}

/// Sets libtorch to one intra-op thread on the calling thread, once per thread. The setting
/// is partly each thread's own (OpenMP's thread count and MKL's local one): a thread that has
/// not made it runs each matrix product on a team of one OpenMP thread per core, with MKL
/// buffers of its own. The app flies a policy from Bevy's task threads, beside the renderer and
/// the trainer; a heap profile of the soak found a team and its growing MKL buffers there.
pub fn one_intra_op_thread_here() {
    thread_local!(static SET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) });
    SET.with(|set| {
        if !set.replace(true) {
            tch::set_num_threads(1);
        }
    });
}

/// The device a learner runs on, with libtorch set to one intra-op thread.
pub fn device(choice: DeviceChoice) -> Result<Device, String> {
    tch::set_num_threads(1);
    match choice {
        DeviceChoice::Cpu => Ok(Device::Cpu),
        DeviceChoice::Cuda => {
            load_cuda()?;
            if tch::Cuda::is_available() {
                Ok(Device::Cuda(0))
            } else {
                Err("--device cuda: libtorch sees no CUDA GPU on this machine".into())
            }
        }
        DeviceChoice::Auto => Ok(if load_cuda().is_ok() && tch::Cuda::is_available() {
            Device::Cuda(0)
        } else {
            Device::Cpu
        }),
    }
}
