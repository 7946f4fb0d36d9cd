//! Checkpoint and model files: named tensors in one safetensors file, with a JSON document
//! describing them stored inside it as the tensor `meta.json` (bytes). Files are written to a
//! temporary name in the same folder and renamed, so a file is always whole.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tch::{Device, Kind, Tensor};

const META: &str = "meta.json";

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot write {path}: {message}")]
    Write { path: PathBuf, message: String },
    #[error("cannot read {path}: {message}")]
    Read { path: PathBuf, message: String },
}

/// Writes `tensors` and `meta` to `path` atomically.
pub fn save(
    path: &Path,
    tensors: &[(String, Tensor)],
    meta: &serde_json::Value,
) -> Result<(), CheckpointError> {
    let fail = |message: String| CheckpointError::Write {
        path: path.to_path_buf(),
        message,
    };
    let meta_bytes = serde_json::to_vec(meta).map_err(|e| fail(e.to_string()))?;
    let mut all: Vec<(String, Tensor)> = tensors
        .iter()
        .map(|(k, t)| (k.clone(), t.detach().to_device(Device::Cpu).contiguous()))
        .collect();
    all.push((META.into(), Tensor::from_slice(&meta_bytes)));
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| fail("not a file name".into()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = Tensor::write_safetensors(&all, &tmp)
        .map_err(|e| io_reason(&e.to_string()))
        .and_then(|()| {
            std::fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|e| e.to_string())
        })
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| e.to_string()));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(fail)
}

/// The operating system's words in a tch error that wraps an I/O error (`... IoError(Os {
/// code: 28, kind: StorageFull, message: "No space left on device" })`), or the error whole.
fn io_reason(error: &str) -> String {
    let words = error
        .split_once("message: \"")
        .and_then(|(_, rest)| rest.split_once('"'))
        .map(|(message, _)| message);
    let code = error
        .split_once("code: ")
        .and_then(|(_, rest)| rest.split(|c: char| !c.is_ascii_digit()).next());
    match (words, code) {
        (Some(w), Some(c)) if !c.is_empty() => format!("{w} (os error {c})"),
        (Some(w), _) => w.to_string(),
        _ => error.to_string(),
    }
}

/// Reads a file written by [`save`]: its tensors by name and its JSON document.
pub fn load(path: &Path) -> Result<(HashMap<String, Tensor>, serde_json::Value), CheckpointError> {
    let fail = |message: String| CheckpointError::Read {
        path: path.to_path_buf(),
        message,
    };
    if !path.is_file() {
        return Err(fail("no such file".into()));
    }
    let tensors = Tensor::read_safetensors(path)
        .map_err(|e| fail(format!("not a terrasweep checkpoint or model ({e})")))?;
    let mut map: HashMap<String, Tensor> = tensors.into_iter().collect();
    let meta = map
        .remove(META)
        .ok_or_else(|| fail("it has no description (meta.json)".into()))?;
    let bytes = Vec::<u8>::try_from(&meta.to_kind(Kind::Uint8)).map_err(|e| fail(e.to_string()))?;
    let meta = serde_json::from_slice(&bytes).map_err(|e| fail(format!("meta.json: {e}")))?;
    Ok((map, meta))
}

/// A u128 (a generator's word position) as two i64 words, high first.
pub fn u128_words(v: u128) -> [i64; 2] {
    [(v >> 64) as u64 as i64, v as u64 as i64]
}

fn get<'a>(from: &'a HashMap<String, Tensor>, name: &str) -> Result<&'a Tensor, String> {
    from.get(name)
        .ok_or_else(|| format!("it has no tensor {name}"))
}

/// The u128 stored by [`u128_words`] under `name`.
pub fn word_pos(from: &HashMap<String, Tensor>, name: &str) -> Result<u128, String> {
    let words = Vec::<i64>::try_from(get(from, name)?).map_err(|e| e.to_string())?;
    match words[..] {
        [hi, lo] => Ok(((hi as u64 as u128) << 64) | lo as u64 as u128),
        _ => Err(format!("{name} must hold two words")),
    }
}

/// A single integer stored under `name`.
pub fn int(from: &HashMap<String, Tensor>, name: &str) -> Result<i64, String> {
    let v = Vec::<i64>::try_from(get(from, name)?).map_err(|e| e.to_string())?;
    v.first().copied().ok_or_else(|| format!("{name} is empty"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_io_error_inside_a_tch_error_is_said_in_the_systems_words() {
        let e = "safetensors error /x/.c.tmp-1: IoError(Os { code: 28, kind: StorageFull, \
                 message: \"No space left on device\" })";
        assert_eq!(io_reason(e), "No space left on device (os error 28)");
        assert_eq!(io_reason("something else"), "something else");
    }

    #[test]
    fn a_file_round_trips_exactly_and_bad_files_are_errors() {
        let dir = std::env::temp_dir().join(format!("terrasweep-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.safetensors");
        let t = Tensor::from_slice(&[1.5f32, -2.25, 3.0]).view([3, 1]);
        let meta = serde_json::json!({"episode": 7, "algo": "fa-eimarl"});
        save(&path, &[("x".into(), t.shallow_clone())], &meta).unwrap();
        let (m, back) = load(&path).unwrap();
        assert_eq!(back, meta);
        assert_eq!(
            Vec::<f32>::try_from(&m["x"].flatten(0, -1)).unwrap(),
            vec![1.5, -2.25, 3.0]
        );
        assert_eq!(
            word_pos(
                &HashMap::from([("w".into(), Tensor::from_slice(&u128_words(u128::MAX - 5)))]),
                "w"
            )
            .unwrap(),
            u128::MAX - 5
        );

        std::fs::write(&path, b"not a checkpoint").unwrap();
        assert!(load(&path).is_err());
        assert!(load(&dir.join("missing")).is_err());
        let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert_eq!(leftovers.len(), 1, "no temporary file is left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
