//! Helpers shared by the integration tests: a small GeoTIFF writer for test DEMs, scratch
//! folders, and running the `terrasweep` binary.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Output;

/// A scratch folder removed when dropped.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(name: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("terrasweep-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    pub fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs the binary with `args` from the repository root.
pub fn terrasweep(args: &[&str]) -> Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_terrasweep"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the binary runs")
}

/// Runs the binary, expects success and one JSON object on stdout.
pub fn terrasweep_json(args: &[&str]) -> serde_json::Value {
    let out = terrasweep(args);
    assert!(
        out.status.success(),
        "terrasweep {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "terrasweep {args:?}: stdout is not one JSON object ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// A JSON array of numbers.
pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    let items = v
        .as_array()
        .unwrap_or_else(|| panic!("{v} is not an array"));
    items.iter().map(|x| x.as_f64().unwrap()).collect()
}

/// Runs the binary and expects a clean failure: exit code 1 or 2, a message on stderr, no
/// panic.
/// The app, offscreen, training `preset` into `run` in the background and quitting when it has
/// trained (the kill and lock tests' app).
pub fn app_training_args(run: &str, preset: &str, resume: bool) -> Vec<String> {
    let snapshot = format!("{run}.png");
    let mut args = vec![
        "app",
        "--render",
        "offscreen",
        "--terrain",
        "flat",
        "--size",
        "160x120",
        "--out",
        &snapshot,
        "--frames",
        "1000000000",
        "--train",
        "--preset",
        preset,
        "--train-out",
        run,
        "--quit-when-trained",
    ];
    if resume {
        args.push("--resume");
    }
    args.into_iter().map(String::from).collect()
}

pub fn terrasweep_fails(args: &[&str]) -> String {
    let out = terrasweep(args);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "terrasweep {args:?} should fail");
    assert!(
        matches!(out.status.code(), Some(1 | 2)),
        "{args:?}: {:?} {stderr}",
        out.status
    );
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    assert!(!stderr.trim().is_empty(), "{args:?}: no message");
    stderr
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SampleType {
    U8,
    I16,
    U16,
    I32,
    F32,
    F64,
}

impl SampleType {
    fn bits(self) -> u16 {
        match self {
            SampleType::U8 => 8,
            SampleType::I16 | SampleType::U16 => 16,
            SampleType::I32 | SampleType::F32 => 32,
            SampleType::F64 => 64,
        }
    }

    fn format(self) -> u16 {
        match self {
            SampleType::U8 | SampleType::U16 => 1,
            SampleType::I16 | SampleType::I32 => 2,
            SampleType::F32 | SampleType::F64 => 3,
        }
    }

    fn encode(self, v: f64, out: &mut Vec<u8>) {
        match self {
            SampleType::U8 => out.push(v as u8),
            SampleType::I16 => out.extend((v as i16).to_le_bytes()),
            SampleType::U16 => out.extend((v as u16).to_le_bytes()),
            SampleType::I32 => out.extend((v as i32).to_le_bytes()),
            SampleType::F32 => out.extend((v as f32).to_le_bytes()),
            SampleType::F64 => out.extend(v.to_le_bytes()),
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub enum Layout {
    Strips { rows_per_strip: u32 },
    Tiles { width: u32, height: u32 },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Compression {
    None,
    Deflate,
}

/// How the test GeoTIFF is geo-referenced.
#[derive(Clone, Debug)]
pub enum Georeference {
    /// ModelPixelScale + ModelTiepoint: the outer corner of pixel (0, 0) and the pixel size.
    ScaleTiepoint { corner: [f64; 2], pixel: [f64; 2] },
    /// ModelTransformation with the same meaning.
    Transformation { corner: [f64; 2], pixel: [f64; 2] },
    /// No model tags at all.
    Missing,
}

#[derive(Clone, Debug)]
pub struct TestTiff {
    pub width: u32,
    pub height: u32,
    pub bands: u16,
    pub sample: SampleType,
    pub layout: Layout,
    pub compression: Compression,
    pub georeference: Georeference,
    /// (GTModelType, EPSG): 2 geographic with GeographicType, 1 projected with ProjectedCSType.
    pub crs: Option<(u16, u16)>,
    pub nodata: Option<String>,
}

impl TestTiff {
    /// A geographic int16 DEM near Fuji, stripped, uncompressed.
    pub fn geographic(width: u32, height: u32) -> TestTiff {
        TestTiff {
            width,
            height,
            bands: 1,
            sample: SampleType::I16,
            layout: Layout::Strips { rows_per_strip: 3 },
            compression: Compression::None,
            georeference: Georeference::ScaleTiepoint {
                corner: [138.6, 35.4],
                pixel: [0.001, 0.001],
            },
            crs: Some((2, 4326)),
            nodata: None,
        }
    }

    /// Writes the image whose post (col, row) holds `value(col, row)` (every band the same).
    pub fn write(&self, path: &Path, value: impl Fn(u32, u32) -> f64) {
        std::fs::write(path, self.encode(value)).unwrap();
    }

    pub fn encode(&self, value: impl Fn(u32, u32) -> f64) -> Vec<u8> {
        let (cw, ch) = match self.layout {
            Layout::Strips { rows_per_strip } => (self.width, rows_per_strip.min(self.height)),
            Layout::Tiles { width, height } => (width, height),
        };
        let chunks_across = self.width.div_ceil(cw);
        let chunks_down = self.height.div_ceil(ch);
        let mut out = b"II*\0\0\0\0\0".to_vec();
        let (mut offsets, mut counts) = (Vec::new(), Vec::new());
        for cy in 0..chunks_down {
            for cx in 0..chunks_across {
                let mut raw = Vec::new();
                // Strips hold only the rows that exist; tiles are always full and padded.
                let rows = match self.layout {
                    Layout::Strips { .. } => ch.min(self.height - cy * ch),
                    Layout::Tiles { .. } => ch,
                };
                for r in 0..rows {
                    for c in 0..cw {
                        let (col, row) = (cx * cw + c, cy * ch + r);
                        let v = if col < self.width && row < self.height {
                            value(col, row)
                        } else {
                            0.0
                        };
                        for _ in 0..self.bands {
                            self.sample.encode(v, &mut raw);
                        }
                    }
                }
                let data = match self.compression {
                    Compression::None => raw,
                    Compression::Deflate => {
                        let mut z = flate2::write::ZlibEncoder::new(
                            Vec::new(),
                            flate2::Compression::default(),
                        );
                        z.write_all(&raw).unwrap();
                        z.finish().unwrap()
                    }
                };
                offsets.push(out.len() as u32);
                counts.push(data.len() as u32);
                out.extend(data);
            }
        }
        let mut tags: Vec<(u16, Value)> = vec![
            (256, Value::Long(vec![self.width])),
            (257, Value::Long(vec![self.height])),
            (
                258,
                Value::Short(vec![self.sample.bits(); self.bands as usize]),
            ),
            (
                259,
                Value::Short(vec![if self.compression == Compression::Deflate {
                    8
                } else {
                    1
                }]),
            ),
            (262, Value::Short(vec![1])),
            (277, Value::Short(vec![self.bands])),
            (284, Value::Short(vec![1])),
            (
                339,
                Value::Short(vec![self.sample.format(); self.bands as usize]),
            ),
        ];
        match self.layout {
            Layout::Strips { .. } => {
                tags.push((273, Value::Long(offsets)));
                tags.push((278, Value::Long(vec![ch])));
                tags.push((279, Value::Long(counts)));
            }
            Layout::Tiles { width, height } => {
                tags.push((322, Value::Long(vec![width])));
                tags.push((323, Value::Long(vec![height])));
                tags.push((324, Value::Long(offsets)));
                tags.push((325, Value::Long(counts)));
            }
        }
        match &self.georeference {
            Georeference::ScaleTiepoint { corner, pixel } => {
                tags.push((33550, Value::Double(vec![pixel[0], pixel[1], 0.0])));
                tags.push((
                    33922,
                    Value::Double(vec![0.0, 0.0, 0.0, corner[0], corner[1], 0.0]),
                ));
            }
            Georeference::Transformation { corner, pixel } => {
                let m = vec![
                    pixel[0], 0.0, 0.0, corner[0], 0.0, -pixel[1], 0.0, corner[1], 0.0, 0.0, 0.0,
                    0.0, 0.0, 0.0, 0.0, 1.0,
                ];
                tags.push((34264, Value::Double(m)));
            }
            Georeference::Missing => {}
        }
        if let Some((model, epsg)) = self.crs {
            let key = if model == 2 { 2048 } else { 3072 };
            tags.push((
                34735,
                Value::Short(vec![
                    1, 1, 0, 3, 1024, 0, 1, model, 1025, 0, 1, 1, key, 0, 1, epsg,
                ]),
            ));
        }
        if let Some(nd) = &self.nodata {
            let mut text = nd.as_bytes().to_vec();
            text.push(0);
            tags.push((42113, Value::Ascii(text)));
        }
        tags.sort_by_key(|t| t.0);
        // Out-of-line values, then the directory.
        let mut entries = Vec::new();
        for (tag, value) in &tags {
            let (typ, count, bytes) = value.encode();
            let field = if bytes.len() <= 4 {
                let mut inline = bytes.clone();
                inline.resize(4, 0);
                inline
            } else {
                if out.len() % 2 == 1 {
                    out.push(0);
                }
                let at = out.len() as u32;
                out.extend(&bytes);
                at.to_le_bytes().to_vec()
            };
            entries.push((*tag, typ, count, field));
        }
        if out.len() % 2 == 1 {
            out.push(0);
        }
        let ifd = out.len() as u32;
        out[4..8].copy_from_slice(&ifd.to_le_bytes());
        out.extend((entries.len() as u16).to_le_bytes());
        for (tag, typ, count, field) in entries {
            out.extend(tag.to_le_bytes());
            out.extend(typ.to_le_bytes());
            out.extend(count.to_le_bytes());
            out.extend(field);
        }
        out.extend(0u32.to_le_bytes());
        out
    }
}

enum Value {
    Short(Vec<u16>),
    Long(Vec<u32>),
    Double(Vec<f64>),
    Ascii(Vec<u8>),
}

impl Value {
    fn encode(&self) -> (u16, u32, Vec<u8>) {
        match self {
            Value::Short(v) => (
                3,
                v.len() as u32,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Value::Long(v) => (
                4,
                v.len() as u32,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Value::Double(v) => (
                12,
                v.len() as u32,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Value::Ascii(v) => (2, v.len() as u32, v.clone()),
        }
    }
}

/// The reference SRTM crop: `../shared/terrain/fuji_srtm1_crop.tif` beside the checkout (always
/// there in CI), or wherever `TERRASWEEP_REFERENCE_DEM` points. A missing file fails the test that
/// needs it, never passes it silently.
pub fn reference_dem() -> PathBuf {
    let path = std::env::var_os("TERRASWEEP_REFERENCE_DEM")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/terrain/fuji_srtm1_crop.tif")
        });
    assert!(
        path.is_file(),
        "the reference DEM {} is missing: check out the repository beside shared/ or set \
         TERRASWEEP_REFERENCE_DEM to the crop",
        path.display()
    );
    path
}
