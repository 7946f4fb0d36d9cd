//! GeoTIFF: the DEM reader on the `tiff` crate, and a writer of float32 bands (a survey's
//! coverage.tif).
//!
//! One band of int8/16/32, uint8/16/32 or float32/64 samples, stripped or tiled, in any
//! compression the crate decodes; geo-referenced by ModelPixelScale + ModelTiepoint or by a
//! non-rotated ModelTransformation, with the CRS from the GeoKey directory (see
//! [`geokeys`]) and voids from the GDAL no-data tag (42113). Classic TIFF or BigTIFF.

use crate::geometry::{Point2, Vector2};
use crate::terrain::TerrainError;
use crate::terrain::geokeys::{self, GeoKeys};
use crate::terrain::raster::{MAX_POSTS, PostTransform, Raster};
use std::io::{Read, Seek, SeekFrom};
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

/// Tag values (GeoKeys, tie points, chunk offsets) are read within this many bytes: a tag that
/// claims millions of values in a small file is refused before anything is allocated for it.
const TAG_VALUES_LIMIT_BYTES: usize = 16 * 1024 * 1024;

/// Every tag this reader asks the decoder for.
const TAGS_READ: [Tag; 14] = [
    Tag::SamplesPerPixel,
    Tag::BitsPerSample,
    Tag::Compression,
    Tag::StripOffsets,
    Tag::StripByteCounts,
    Tag::TileOffsets,
    Tag::TileByteCounts,
    Tag::ModelTransformationTag,
    Tag::ModelPixelScaleTag,
    Tag::ModelTiepointTag,
    Tag::GeoKeyDirectoryTag,
    Tag::GeoDoubleParamsTag,
    Tag::GeoAsciiParamsTag,
    Tag::GdalNodata,
];

/// Refuses a tag that claims more values than tags are read within, before the decoder reads
/// it: the decoder would refuse it too, but for a text tag it prints a debugging line on the
/// way, a second line beside the one error a user should see.
fn check_tag_size<R: Read + Seek>(decoder: &mut Decoder<R>, tag: Tag) -> Result<(), TerrainError> {
    const MAX_VALUES: u64 = (TAG_VALUES_LIMIT_BYTES / 32) as u64;
    match decoder.image_ifd().find_entry(tag) {
        Some(entry) if entry.count() > MAX_VALUES => Err(TerrainError::Invalid(format!(
            "the TIFF tag {tag:?} claims {} values; a DEM's tags hold at most {MAX_VALUES}",
            entry.count()
        ))),
        _ => Ok(()),
    }
}

/// No codec the `tiff` crate decodes here expands data more than this many times: deflate at
/// most 1032:1, LZW with 12-bit codes about 1280:1, PackBits 64:1.
const MAX_EXPANSION: u64 = 1300;

/// Reads a GeoTIFF DEM from any seekable source.
pub fn read_geotiff<R: Read + Seek>(mut source: R) -> Result<Raster, TerrainError> {
    let file_bytes = source
        .seek(SeekFrom::End(0))
        .and_then(|len| source.seek(SeekFrom::Start(0)).map(|_| len))
        .map_err(|e| TerrainError::Invalid(format!("cannot find the file's length: {e}")))?;
    let mut decoder = Decoder::new(source)?.with_limits(limits(TAG_VALUES_LIMIT_BYTES));
    for tag in TAGS_READ {
        check_tag_size(&mut decoder, tag)?;
    }

    let (width, height) = decoder.dimensions()?;
    Raster::check_dimensions(width as u64, height as u64)?;
    let bands = decoder
        .find_tag_unsigned::<u32>(Tag::SamplesPerPixel)?
        .unwrap_or(1);
    if bands != 1 {
        return Err(TerrainError::Invalid(format!(
            "the image has {bands} bands; a DEM must have exactly one"
        )));
    }
    check_data_is_there(&mut decoder, file_bytes, width as u64 * height as u64)?;

    let geokeys = read_geokeys(&mut decoder)?;
    let crs = geokeys.crs()?;
    let pixel_is_point =
        geokeys.short(geokeys::RASTER_TYPE) == Some(geokeys::RASTER_PIXEL_IS_POINT);
    let transform = read_transform(&mut decoder, pixel_is_point)?;
    let nodata = read_nodata(&mut decoder)?;
    // Room for the largest accepted raster in float64, and no more.
    let mut decoder = decoder.with_limits(limits((MAX_POSTS * 8) as usize));

    // No-data is compared in the samples' own type, as GDAL does, before they become f32: a
    // float64 no-data value that f32 cannot hold would otherwise be missed.
    let elevations_m = match decoder.read_image()? {
        DecodingResult::U8(v) => elevations(v, nodata),
        DecodingResult::I8(v) => elevations(v, nodata),
        DecodingResult::U16(v) => elevations(v, nodata),
        DecodingResult::I16(v) => elevations(v, nodata),
        DecodingResult::U32(v) => elevations(v, nodata),
        DecodingResult::I32(v) => elevations(v, nodata),
        DecodingResult::F32(v) => elevations(v, nodata),
        DecodingResult::F64(v) => elevations(v, nodata),
        _ => {
            return Err(TerrainError::Invalid(
                "unsupported sample type: expected int8/16/32, uint8/16/32 or float32/64".into(),
            ));
        }
    };
    Raster::new(
        width as usize,
        height as usize,
        elevations_m,
        crs,
        transform,
    )
}

/// A band's sample type, and how GDAL matches its no-data value: the tag's number cast to the
/// band's type, then compared sample by sample. A float32 band's no-data written as a rounded
/// decimal (`-3.4028235e+38` for float32's lowest) is then still its lowest value, and an
/// integer band's no-data outside its type's range marks nothing.
trait Sample: Copy + PartialEq + Into<f64> {
    /// The no-data value in this type, if it has one there.
    fn nodata(value: f64) -> Option<Self>;

    fn is_nan(self) -> bool {
        false
    }
}

macro_rules! integer_sample {
    ($($t:ty),+) => {$(
        impl Sample for $t {
            fn nodata(value: f64) -> Option<$t> {
                // `as` truncates toward zero, as C's cast does.
                (value.is_finite() && (<$t>::MIN as f64..=<$t>::MAX as f64).contains(&value))
                    .then(|| value as $t)
            }
        }
    )+};
}

integer_sample!(u8, i8, u16, i16, u32, i32);

impl Sample for f32 {
    fn nodata(value: f64) -> Option<f32> {
        // Rounds to the nearest f32: within half a unit of float32's lowest is its lowest.
        Some(value as f32)
    }

    fn is_nan(self) -> bool {
        self.is_nan()
    }
}

impl Sample for f64 {
    fn nodata(value: f64) -> Option<f64> {
        Some(value)
    }

    fn is_nan(self) -> bool {
        self.is_nan()
    }
}

/// Elevations from samples: no-data (matched in the samples' own type), NaN, infinities and
/// float64 values beyond f32's range become NaN (a void). The last would otherwise become
/// infinities, and filling a void between +inf and -inf gives NaN again: a void left after
/// filling.
fn elevations<T: Sample>(samples: Vec<T>, nodata: Option<f64>) -> Vec<f32> {
    let nodata = nodata.and_then(T::nodata);
    samples
        .into_iter()
        .map(|s| {
            let is_nodata = nodata.is_some_and(|nd| s == nd || (nd.is_nan() && s.is_nan()));
            let v: f64 = s.into();
            if is_nodata || !v.is_finite() || v.abs() > f64::from(f32::MAX) {
                f32::NAN
            } else {
                v as f32
            }
        })
        .collect()
}

fn read_f64_tag<R: Read + Seek>(
    decoder: &mut Decoder<R>,
    tag: Tag,
) -> Result<Option<Vec<f64>>, TerrainError> {
    Ok(match decoder.find_tag(tag)? {
        Some(value) => Some(value.into_f64_vec()?),
        None => None,
    })
}

fn limits(decoding_buffer_bytes: usize) -> Limits {
    let mut limits = Limits::default();
    limits.decoding_buffer_size = decoding_buffer_bytes;
    limits
}

/// Refuses an image whose header promises more samples than the file holds, before the decoder
/// allocates room for them all: every chunk must lie inside the file, uncompressed chunks must
/// hold every sample, and compressed ones cannot expand more than [`MAX_EXPANSION`] times.
fn check_data_is_there<R: Read + Seek>(
    decoder: &mut Decoder<R>,
    file_bytes: u64,
    posts: u64,
) -> Result<(), TerrainError> {
    let (offsets_tag, counts_tag) = match decoder.get_chunk_type() {
        tiff::decoder::ChunkType::Strip => (Tag::StripOffsets, Tag::StripByteCounts),
        tiff::decoder::ChunkType::Tile => (Tag::TileOffsets, Tag::TileByteCounts),
    };
    let offsets = decoder.get_tag_u64_vec(offsets_tag)?;
    let counts = decoder.get_tag_u64_vec(counts_tag)?;
    for (&offset, &count) in offsets.iter().zip(&counts) {
        if offset.saturating_add(count) > file_bytes {
            return Err(TerrainError::Invalid(format!(
                "the image data claims {count} bytes at offset {offset}, past the end of the \
                 {file_bytes}-byte file"
            )));
        }
    }
    let stored: u64 = counts.iter().sum();
    let bits = decoder
        .find_tag_unsigned::<u32>(Tag::BitsPerSample)?
        .unwrap_or(1);
    let decoded = posts.saturating_mul(u64::from(bits)).div_ceil(8);
    let uncompressed = decoder
        .find_tag_unsigned::<u16>(Tag::Compression)?
        .is_none_or(|c| c == 1);
    let most = if uncompressed {
        stored
    } else {
        stored.saturating_mul(MAX_EXPANSION)
    };
    if decoded > most {
        return Err(TerrainError::Invalid(format!(
            "the header promises {posts} posts ({decoded} bytes) but the file holds {stored} \
             bytes of image data{}",
            if uncompressed {
                ""
            } else {
                ", too few for any compression"
            },
        )));
    }
    Ok(())
}

/// The centre of post (0, 0) and the step between posts, from the model tags.
fn read_transform<R: Read + Seek>(
    decoder: &mut Decoder<R>,
    pixel_is_point: bool,
) -> Result<PostTransform, TerrainError> {
    let (corner, step) = if let Some(m) = read_f64_tag(decoder, Tag::ModelTransformationTag)? {
        if m.len() < 16 {
            return Err(TerrainError::Invalid(format!(
                "ModelTransformation has {} values, expected 16",
                m.len()
            )));
        }
        if m[1] != 0.0 || m[4] != 0.0 {
            return Err(TerrainError::Invalid(
                "the ModelTransformation rotates the raster; only north-up DEMs are supported"
                    .into(),
            ));
        }
        (Point2::new(m[3], m[7]), Vector2::new(m[0], m[5]))
    } else {
        let scale = read_f64_tag(decoder, Tag::ModelPixelScaleTag)?.ok_or_else(|| {
            TerrainError::Invalid(
                "no geo-referencing: neither ModelTransformation nor ModelPixelScale is present"
                    .into(),
            )
        })?;
        let tie = read_f64_tag(decoder, Tag::ModelTiepointTag)?.ok_or_else(|| {
            TerrainError::Invalid("ModelPixelScale without a ModelTiepoint".into())
        })?;
        if scale.len() < 2 || tie.len() < 6 {
            return Err(TerrainError::Invalid(format!(
                "ModelPixelScale has {} values and ModelTiepoint {}; expected 3 and 6",
                scale.len(),
                tie.len()
            )));
        }
        // Raster point (i, j) maps to model point (x, y); rows advance southwards.
        let step = Vector2::new(scale[0], -scale[1]);
        let tie_raster = Vector2::new(tie[0], tie[1]);
        (
            Point2::new(tie[3], tie[4]) - tie_raster.component_mul(&step),
            step,
        )
    };
    // PixelIsArea: the model point of raster (0, 0) is the outer corner of the first post's
    // cell, so its centre is half a step further; PixelIsPoint: it is the post itself.
    let half = if pixel_is_point { 0.0 } else { 0.5 };
    Ok(PostTransform {
        origin: corner + half * step,
        step,
    })
}

fn read_nodata<R: Read + Seek>(decoder: &mut Decoder<R>) -> Result<Option<f64>, TerrainError> {
    let Some(value) = decoder.find_tag(Tag::GdalNodata)? else {
        return Ok(None);
    };
    let text = value.into_string()?;
    let text = text.trim_matches(|c: char| c.is_whitespace() || c == '\0');
    if text.eq_ignore_ascii_case("nan") {
        return Ok(Some(f64::NAN));
    }
    text.parse::<f64>().map(Some).map_err(|_| {
        TerrainError::Invalid(format!(
            "the GDAL no-data tag holds {text:?}, which is not a number"
        ))
    })
}

/// The GeoKey directory with its double and ASCII parameters.
fn read_geokeys<R: Read + Seek>(decoder: &mut Decoder<R>) -> Result<GeoKeys, TerrainError> {
    let Some(value) = decoder.find_tag(Tag::GeoKeyDirectoryTag)? else {
        return Err(TerrainError::Invalid(
            "no GeoKey directory: the file is a TIFF but not a GeoTIFF".into(),
        ));
    };
    let directory = value.into_u16_vec()?;
    let doubles = read_f64_tag(decoder, Tag::GeoDoubleParamsTag)?.unwrap_or_default();
    let ascii = match decoder.find_tag(Tag::GeoAsciiParamsTag)? {
        Some(value) => value.into_string()?,
        None => String::new(),
    };
    GeoKeys::parse(&directory, &doubles, &ascii)
}

/// Float32 bands on a north-up grid, to be written as a GeoTIFF.
#[derive(Debug, Clone, Copy)]
pub struct Bands<'a> {
    pub width: usize,
    pub height: usize,
    /// Each band row-major from the top, `width * height` samples.
    pub bands: &'a [&'a [f32]],
    /// Each band's name (GDAL's band description).
    pub names: &'a [&'a str],
    /// The top-left corner of the top-left pixel, in the CRS.
    pub top_left: [f64; 2],
    /// A pixel's size in the CRS's units, x and y (both positive; rows run south).
    pub pixel: [f64; 2],
    /// The CRS's EPSG code and whether it is geographic; none: no GeoKeys.
    pub epsg: Option<(u16, bool)>,
    pub nodata: f32,
}

/// One IFD entry: its tag, its TIFF type, and its values as little-endian bytes.
struct Entry {
    tag: u16,
    kind: u16,
    count: u32,
    bytes: Vec<u8>,
}

fn shorts(tag: u16, values: &[u16]) -> Entry {
    Entry {
        tag,
        kind: 3,
        count: values.len() as u32,
        bytes: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

fn longs(tag: u16, values: &[u32]) -> Entry {
    Entry {
        tag,
        kind: 4,
        count: values.len() as u32,
        bytes: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

fn doubles(tag: u16, values: &[f64]) -> Entry {
    Entry {
        tag,
        kind: 12,
        count: values.len() as u32,
        bytes: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

fn ascii(tag: u16, text: &str) -> Entry {
    let mut bytes = text.as_bytes().to_vec();
    bytes.push(0);
    Entry {
        tag,
        kind: 2,
        count: bytes.len() as u32,
        bytes,
    }
}

/// A baseline little-endian TIFF of the bands, uncompressed, pixel-interleaved, one strip a
/// row, with ModelPixelScale, ModelTiepoint and the GeoKeys of its EPSG code, GDAL's no-data
/// tag and its band names (GDAL_METADATA): what GDAL, and so QGIS, reads as a georeferenced
/// raster of as many bands.
pub fn write_geotiff(b: &Bands) -> Vec<u8> {
    let n = b.bands.len().max(1);
    let row_bytes = b.width * n * 4;
    let mut names = String::from("<GDALMetadata>");
    for (k, name) in b.names.iter().enumerate() {
        names.push_str(&format!(
            "<Item name=\"DESCRIPTION\" sample=\"{k}\" role=\"description\">{name}</Item>"
        ));
    }
    names.push_str("</GDALMetadata>");
    let mut entries = vec![
        longs(256, &[b.width as u32]),
        longs(257, &[b.height as u32]),
        shorts(258, &vec![32; n]),
        shorts(259, &[1]),
        shorts(262, &[1]),
        longs(273, &vec![0; b.height]),
        shorts(277, &[n as u16]),
        longs(278, &[1]),
        longs(279, &vec![row_bytes as u32; b.height]),
        shorts(284, &[1]),
    ];
    if n > 1 {
        entries.push(shorts(338, &vec![0; n - 1]));
    }
    entries.push(shorts(339, &vec![3; n]));
    entries.push(doubles(33550, &[b.pixel[0], b.pixel[1], 0.0]));
    entries.push(doubles(
        33922,
        &[0.0, 0.0, 0.0, b.top_left[0], b.top_left[1], 0.0],
    ));
    if let Some((code, geographic)) = b.epsg {
        entries.push(shorts(
            34735,
            &geokeys::directory_for_epsg(code, geographic),
        ));
    }
    entries.push(ascii(42112, &names));
    entries.push(ascii(42113, &format!("{}", b.nodata)));
    entries.sort_by_key(|e| e.tag);
    let ifd_len = 2 + 12 * entries.len() + 4;
    let mut extra_at = 8 + ifd_len;
    // Where each entry's values go: inline (4 bytes or fewer) or after the IFD.
    let mut placed = Vec::with_capacity(entries.len());
    for e in &entries {
        if e.bytes.len() <= 4 {
            placed.push(None);
        } else {
            placed.push(Some(extra_at));
            extra_at += e.bytes.len() + (e.bytes.len() % 2);
        }
    }
    let data_at = extra_at;
    let strip_offsets: Vec<u32> = (0..b.height)
        .map(|r| (data_at + r * row_bytes) as u32)
        .collect();
    if let Some(e) = entries.iter_mut().find(|e| e.tag == 273) {
        e.bytes = strip_offsets.iter().flat_map(|v| v.to_le_bytes()).collect();
    }
    let mut out = Vec::with_capacity(data_at + row_bytes * b.height);
    out.extend_from_slice(b"II");
    out.extend_from_slice(&42u16.to_le_bytes());
    out.extend_from_slice(&8u32.to_le_bytes());
    out.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    for (e, at) in entries.iter().zip(&placed) {
        out.extend_from_slice(&e.tag.to_le_bytes());
        out.extend_from_slice(&e.kind.to_le_bytes());
        out.extend_from_slice(&e.count.to_le_bytes());
        match at {
            Some(offset) => out.extend_from_slice(&(*offset as u32).to_le_bytes()),
            None => {
                let mut v = e.bytes.clone();
                v.resize(4, 0);
                out.extend_from_slice(&v);
            }
        }
    }
    out.extend_from_slice(&0u32.to_le_bytes());
    for (e, at) in entries.iter().zip(&placed) {
        if at.is_some() {
            out.extend_from_slice(&e.bytes);
            if e.bytes.len() % 2 == 1 {
                out.push(0);
            }
        }
    }
    for r in 0..b.height {
        for c in 0..b.width {
            for band in b.bands {
                let v = band.get(r * b.width + c).copied().unwrap_or(b.nodata);
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::elevations;

    #[test]
    fn written_bands_decode_with_their_values_place_and_crs() {
        // Two float32 bands, 3 x 2 pixels of 5 m in UTM 54N: the tiff crate reads them back
        // pixel-interleaved, and the GeoKeys name EPSG:32654.
        use super::{Bands, write_geotiff};
        use tiff::decoder::{Decoder, DecodingResult};
        use tiff::tags::Tag;
        let count = [1.0f32, 2.0, 3.0, 4.0, 5.0, -9999.0];
        let gsd = [2.4f32, 2.5, 2.6, 2.7, 2.8, -9999.0];
        let bytes = write_geotiff(&Bands {
            width: 3,
            height: 2,
            bands: &[&count, &gsd],
            names: &["overlap_count", "best_gsd_cm"],
            top_left: [300_000.0, 3_900_000.0],
            pixel: [5.0, 5.0],
            epsg: Some((32654, false)),
            nodata: -9999.0,
        });
        let mut d = Decoder::new(std::io::Cursor::new(bytes.clone())).unwrap();
        assert_eq!(d.dimensions().unwrap(), (3, 2));
        assert_eq!(
            d.find_tag_unsigned::<u32>(Tag::SamplesPerPixel).unwrap(),
            Some(2)
        );
        let Ok(DecodingResult::F32(v)) = d.read_image() else {
            panic!("not float32");
        };
        assert_eq!(v[..4], [1.0, 2.4, 2.0, 2.5]);
        assert_eq!(v[10..], [-9999.0, -9999.0]);
        let mut d = Decoder::new(std::io::Cursor::new(bytes)).unwrap();
        let dir = d
            .find_tag(Tag::GeoKeyDirectoryTag)
            .unwrap()
            .unwrap()
            .into_u16_vec()
            .unwrap();
        let keys = crate::terrain::geokeys::GeoKeys::parse(&dir, &[], "").unwrap();
        assert_eq!(keys.crs().unwrap().epsg(), Some(32654));
        let tie = d
            .find_tag(Tag::ModelTiepointTag)
            .unwrap()
            .unwrap()
            .into_f64_vec()
            .unwrap();
        assert_eq!(tie[3..5], [300_000.0, 3_900_000.0]);
        let nodata = d
            .find_tag(Tag::GdalNodata)
            .unwrap()
            .unwrap()
            .into_string()
            .unwrap();
        assert_eq!(nodata.trim_end_matches('\0'), "-9999");
    }

    #[test]
    fn float64_no_data_that_f32_cannot_hold_is_still_a_void() {
        // 0.1 has no exact f32: compared after conversion it was missed.
        let e = elevations(vec![0.1f64, 12.5, f64::INFINITY], Some(0.1));
        assert!(e[0].is_nan() && e[2].is_nan(), "{e:?}");
        assert_eq!(e[1], 12.5);
        let e = elevations(vec![-32768i16, 3], Some(-32768.0));
        assert!(e[0].is_nan());
        assert_eq!(e[1], 3.0);
        let e = elevations(vec![f32::NAN, 1.0], Some(f64::NAN));
        assert!(e[0].is_nan());
        assert_eq!(e[1], 1.0);
    }

    #[test]
    fn issue_21_a_float32_no_data_written_as_a_rounded_decimal_is_still_a_void() {
        // float32's lowest, written with fewer digits than a double needs: GDAL casts the
        // no-data value to float32 before comparing, and so does the reader.
        for text in [
            "-3.4028235e+38",
            "-3.40282347e+38",
            "-3.4028234663852886e+38",
        ] {
            let nodata: f64 = text.parse().unwrap();
            let e = elevations(vec![f32::MIN, 1200.0], Some(nodata));
            assert!(e[0].is_nan(), "{text}: {e:?}");
            assert_eq!(e[1], 1200.0);
        }
    }

    #[test]
    fn no_data_is_cast_to_the_band_type_as_gdal_casts_it() {
        // Each integer type matches its no-data cast to it, and none outside its range.
        assert!(elevations(vec![255u8, 7], Some(255.0))[0].is_nan());
        assert!(!elevations(vec![255u8, 7], Some(-9999.0))[0].is_nan());
        assert!(elevations(vec![-128i8, 7], Some(-128.0))[0].is_nan());
        assert!(elevations(vec![65535u16, 7], Some(65535.0))[0].is_nan());
        assert!(!elevations(vec![0u16, 7], Some(-32768.0))[0].is_nan());
        assert!(elevations(vec![-32768i16, 7], Some(-32768.0))[0].is_nan());
        assert!(elevations(vec![u32::MAX, 7], Some(4294967295.0))[0].is_nan());
        assert!(elevations(vec![-9999i32, 7], Some(-9999.0))[0].is_nan());
        assert!(elevations(vec![-9999.0f64, 7.0], Some(-9999.0))[0].is_nan());
        for e in [
            elevations(vec![7u8], Some(255.0)),
            elevations(vec![7i32], Some(-9999.0)),
        ] {
            assert_eq!(e, vec![7.0]);
        }
    }
}
