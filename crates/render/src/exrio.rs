//! OpenEXR images: linear RGB (32-bit float) with the metadata of a render shard, written
//! atomically, read back with their metadata, and shards merged into the whole render.

use crate::render::{Image, Shard};
use crate::scene::{Settings, MAX_IMAGE_PIXELS, MAX_SPP};
use exr::block::writer::ChunksWriter;
use exr::block::{BlockIndex, UncompressedBlock};
use exr::prelude::{
    AttributeValue, Encoding, Image as ExrImage, Layer, LayerAttributes, ReadChannels, ReadLayers,
    SpecificChannels, Text, Vec2, WritableImage,
};
use glam::Vec3;
use rayon::prelude::*;
use std::borrow::Borrow;
use std::path::Path;

/// Largest EXR file read (bytes): a whole image at the pixel limit, uncompressed, with room
/// for its header.
pub const MAX_EXR_BYTES: u64 = MAX_IMAGE_PIXELS * 16 + (1 << 20);

/// What a render's EXR says about the part of the render it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardInfo {
    /// Size of the whole image, `[width, height]`.
    pub size: [u32; 2],
    /// The pixels held, `[x0, y0, x1, y1]` of the whole image (half-open).
    pub crop: [u32; 4],
    /// The sample indices each pixel averages, `[a, b]` (half-open).
    pub samples: [u32; 2],
    pub seed: u64,
    /// Identifies the scene and its settings (all but the seed): [`fingerprint`].
    pub scene: String,
    /// The scene's exposure (what a PNG made from the merged parts uses).
    pub exposure: f32,
}

impl ShardInfo {
    /// The metadata of a render of `shard` of a scene with `settings` and `fingerprint`.
    pub fn new(settings: &Settings, shard: &Shard, fingerprint: String) -> ShardInfo {
        ShardInfo {
            size: [settings.width, settings.height],
            crop: shard.crop,
            samples: shard.samples,
            seed: settings.seed,
            scene: fingerprint,
            exposure: settings.exposure,
        }
    }
}

/// A scene's identity for shard metadata: a 64-bit FNV-1a hash of its file's text and of
/// its render settings after command-line overrides, with the seed left out (shards with
/// different seeds are told apart by the seed itself).
///
/// ```
/// use gonio_render::exrio::fingerprint;
/// use gonio_render::scene::Settings;
/// let s = Settings::default();
/// let seeded = Settings { seed: 9, ..Settings::default() };
/// assert_eq!(fingerprint("a", &s), fingerprint("a", &seeded));
/// assert_ne!(fingerprint("a", &s), fingerprint("b", &s));
/// ```
pub fn fingerprint(text: &str, settings: &Settings) -> String {
    let s = Settings {
        seed: 0,
        ..settings.clone()
    };
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in text.bytes().chain(format!("{s:?}").into_bytes()) {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01B3);
    }
    format!("{h:016x}")
}

const KEYS: [&str; 6] = [
    "gonio:size",
    "gonio:crop",
    "gonio:samples",
    "gonio:seed",
    "gonio:scene",
    "gonio:exposure",
];

fn join<T: ToString>(v: &[T]) -> String {
    v.iter().map(T::to_string).collect::<Vec<_>>().join(" ")
}

/// Tiles of an EXR compressed together (each 64 × 64 pixels, 48 KB uncompressed): enough to
/// keep the threads busy, few enough that their compressed bytes are a small part of the file.
const EXR_BATCH_TILES: usize = 256;

/// Encode `img` (with `info`, when it is a render) as OpenEXR bytes: RLE in 64 × 64 tiles,
/// compressed in parallel on the current rayon pool (so `--threads` holds), the same bytes
/// as the crate's own sequential writer.
pub fn exr_bytes(img: &Image, info: Option<&ShardInfo>) -> Result<Vec<u8>, String> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    exr::block::write(&mut bytes, exr_headers(img, info), true, |meta, chunks| {
        let blocks: Vec<(usize, BlockIndex)> =
            exr::block::enumerate_ordered_header_block_indices(&meta.headers).collect();
        let rgb = channel_components(&meta.headers[0])?;
        // A batch at a time, so that only one batch's compressed tiles wait beside the file.
        for batch in blocks.chunks(EXR_BATCH_TILES) {
            let compressed: Vec<_> = batch
                .par_iter()
                .map(|&(i, index)| {
                    let data = block_samples(img, &rgb, index);
                    let block = UncompressedBlock { index, data };
                    Ok((i, block.compress_to_chunk(&meta.headers)?))
                })
                .collect::<exr::error::Result<_>>()?;
            for (i, chunk) in compressed {
                chunks.write_chunk(i, chunk)?;
            }
        }
        Ok(())
    })
    .map_err(|e| format!("encoding OpenEXR: {e}"))?;
    let mut bytes = bytes.into_inner();
    sort_header_attributes(&mut bytes)?;
    Ok(bytes)
}

/// The headers the crate's writer gives `img` as one RGB layer of f32 samples in
/// [`Encoding::FAST_LOSSLESS`], with `info` as text attributes (its per-pixel closure is
/// never called: [`block_samples`] reads the pixels).
fn exr_headers(img: &Image, info: Option<&ShardInfo>) -> exr::meta::Headers {
    let rgb = SpecificChannels::rgb(|_: Vec2<usize>| (0f32, 0f32, 0f32));
    let size = (img.width as usize, img.height as usize);
    let layer = Layer::new(size, exr_attributes(info), Encoding::FAST_LOSSLESS, rgb);
    ExrImage::from_layer(layer).write().infer_meta_data()
}

/// A render's `info` as the layer's text attributes.
fn exr_attributes(info: Option<&ShardInfo>) -> LayerAttributes {
    let mut attrs = LayerAttributes::default();
    if let Some(i) = info {
        let values = [
            join(&i.size),
            join(&i.crop),
            join(&i.samples),
            i.seed.to_string(),
            i.scene.clone(),
            i.exposure.to_string(),
        ];
        for (k, v) in KEYS.iter().zip(values) {
            attrs.other.insert(
                Text::from(*k),
                AttributeValue::Text(Text::new_or_panic(v.as_str())),
            );
        }
    }
    attrs
}

/// Which pixel component (0, 1, 2 for R, G, B) each channel of `header` holds, in the
/// header's order.
fn channel_components(header: &exr::meta::header::Header) -> exr::error::Result<Vec<usize>> {
    header
        .channels
        .list
        .iter()
        .map(|c| match c.name.to_string().as_str() {
            "R" => Ok(0),
            "G" => Ok(1),
            "B" => Ok(2),
            other => Err(exr::error::Error::Invalid(
                format!("channel {other}").into(),
            )),
        })
        .collect()
}

/// The uncompressed samples of block `index` of `img`: line by line, within a line the pixel
/// components `rgb` in the header's channel order ([`channel_components`]), native-endian f32.
fn block_samples(img: &Image, rgb: &[usize], index: BlockIndex) -> Vec<u8> {
    let (x0, y0) = (index.pixel_position.x(), index.pixel_position.y());
    let (bw, bh) = (index.pixel_size.x(), index.pixel_size.y());
    let w = img.width as usize;
    let mut data = Vec::with_capacity(bw * bh * rgb.len() * 4);
    for y in y0..y0 + bh {
        let row = &img.rgb[y * w + x0..y * w + x0 + bw];
        for &k in rgb {
            data.extend(row.iter().flat_map(|v| v[k].to_ne_bytes()));
        }
    }
    data
}

/// Put the attributes of a single-part EXR header in name order, in place. The encoder
/// writes custom attributes in a hash map's order, which changes from run to run, so the
/// same image would give different bytes; a permutation of the header's attributes keeps its
/// length, so the offset table after it stays right.
fn sort_header_attributes(bytes: &mut [u8]) -> Result<(), String> {
    let bad = || "encoding OpenEXR: unexpected header layout".to_string();
    // After the magic number and version: (name\0, type\0, i32 size, value)... then \0.
    let start = 8;
    let mut at = start;
    let mut attrs: Vec<(usize, usize)> = Vec::new();
    let nul = |from: usize| -> Result<usize, String> {
        let tail = bytes.get(from..).ok_or_else(bad)?;
        Ok(from + tail.iter().position(|&b| b == 0).ok_or_else(bad)?)
    };
    while *bytes.get(at).ok_or_else(bad)? != 0 {
        let type_end = nul(nul(at)? + 1)?;
        let size = bytes.get(type_end + 1..type_end + 5).ok_or_else(bad)?;
        let size = i32::from_le_bytes(size.try_into().map_err(|_| bad())?);
        let end = type_end + 5 + usize::try_from(size).map_err(|_| bad())?;
        if end > bytes.len() {
            return Err(bad());
        }
        attrs.push((at, end));
        at = end;
    }
    let header = &bytes[start..at];
    let name = |&(a, _): &(usize, usize)| {
        let n = &bytes[a..];
        n[..n.iter().position(|&b| b == 0).unwrap_or(n.len())].to_vec()
    };
    attrs.sort_by_key(name);
    let sorted: Vec<u8> = attrs
        .iter()
        .flat_map(|&(a, e)| header[a - start..e - start].iter().copied())
        .collect();
    bytes[start..at].copy_from_slice(&sorted);
    Ok(())
}

/// Write `img` as OpenEXR, atomically.
pub fn save_exr(img: &Image, info: Option<&ShardInfo>, path: &Path) -> Result<(), String> {
    let bytes = exr_bytes(img, info).map_err(|e| format!("{}: {e}", path.display()))?;
    gonio_brdf::io::write_atomic(path, &bytes).map_err(|e| e.to_string())
}

/// An EXR image's first RGB(A) layer (alpha dropped) and its layer's text attributes.
#[derive(Debug, Clone)]
pub struct ExrRgb {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<Vec3>,
    attrs: Vec<(String, String)>,
}

impl ExrRgb {
    /// Every text attribute of the layer, as (name, value).
    pub fn attrs(&self) -> &[(String, String)] {
        &self.attrs
    }

    /// Whether its layer has the size and attributes of `h`.
    fn has_header(&self, h: &ExrHeader) -> bool {
        (self.width, self.height) == (h.width, h.height) && self.attrs == h.attrs
    }

    /// Its layer's size and attributes: what [`exr_header`] reads of the same bytes.
    pub fn header(&self) -> ExrHeader {
        ExrHeader {
            width: self.width,
            height: self.height,
            attrs: self.attrs.clone(),
        }
    }

    /// A text attribute of the layer.
    pub fn attr(&self, key: &str) -> Option<&str> {
        attr_in(&self.attrs, key)
    }
}

/// The header of an EXR image's first RGB(A) layer, without its pixels: its size and text
/// attributes (what a merge plans from before it decodes any pixels).
///
/// ```
/// use gonio_render::exrio::{decode_exr, exr_bytes, exr_header};
/// use gonio_render::render::Image;
/// let img = Image { width: 3, height: 2, rgb: vec![glam::Vec3::ONE; 6] };
/// let bytes = exr_bytes(&img, None).unwrap();
/// let h = exr_header(&bytes).unwrap();
/// assert_eq!((h.width, h.height), (3, 2));
/// assert_eq!(h, decode_exr(&bytes).unwrap().header());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ExrHeader {
    /// The layer's width in pixels.
    pub width: u32,
    /// The layer's height in pixels.
    pub height: u32,
    attrs: Vec<(String, String)>,
}

impl ExrHeader {
    /// A text attribute of the layer.
    pub fn attr(&self, key: &str) -> Option<&str> {
        attr_in(&self.attrs, key)
    }
}

/// The header of EXR bytes, checked as [`decode_exr`] checks it, without decoding pixels.
pub fn exr_header(bytes: &[u8]) -> Result<ExrHeader, String> {
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
        .map_err(|e| format!("not a readable OpenEXR file ({e})"))?;
    rgb_header(&meta, bytes.len() as u64)
}

/// Where a part's pixels are when its turn comes to be merged: in its file (read again then)
/// or, for a pipe or device, which cannot be read twice, in the bytes read already.
#[derive(Debug)]
pub enum PartSource {
    /// A regular file, with its length and modification time when its header was read.
    File(std::path::PathBuf, Option<(u64, std::time::SystemTime)>),
    Bytes(Vec<u8>),
}

impl PartSource {
    /// The part's pixels; errors name it as `name`, and a file whose length or modification
    /// time is no longer what they were when its header was read is refused.
    pub fn decode(&self, name: &str) -> Result<ExrRgb, String> {
        match self {
            PartSource::File(p, stamp) => {
                let now = std::fs::File::open(p).ok().and_then(|f| file_stamp(&f));
                if now != *stamp {
                    return Err(format!("{name}: {CHANGED}"));
                }
                read_exr(p)
            }
            PartSource::Bytes(b) => decode_exr(b).map_err(|e| format!("{name}: {e}")),
        }
    }
}

/// What a part that is not what it was when the merge planned from it is told.
const CHANGED: &str =
    "the part is not the one whose header was read (it changed while the parts were merged)";

/// A render part's header, read from its file without its pixels (at most
/// [`MAX_EXR_BYTES`]), and where to find its pixels later. Errors name the file.
pub fn open_part(path: &Path) -> Result<(ExrHeader, PartSource), String> {
    let name = path.display();
    let (file, len) =
        gonio_brdf::io::open_within(path, MAX_EXR_BYTES).map_err(|e| e.to_string())?;
    let Some(len) = len else {
        // A pipe or device, held open (`file`) while it is read: past its first bytes only
        // when they are EXR's magic.
        let bytes = gonio_brdf::io::read_bytes_within_if(path, MAX_EXR_BYTES, 4, exr_magic)
            .map_err(|e| e.to_string())?;
        drop(file);
        let header = exr_header(&bytes).map_err(|e| format!("{name}: {e}"))?;
        return Ok((header, PartSource::Bytes(bytes)));
    };
    let stamp = file_stamp(&file);
    let reader = std::io::BufReader::new(std::io::Read::take(file, MAX_EXR_BYTES));
    let meta = exr::meta::MetaData::read_from_buffered(reader, false)
        .map_err(|e| format!("{name}: not a readable OpenEXR file ({e})"))?;
    let header = rgb_header(&meta, len).map_err(|e| format!("{name}: {e}"))?;
    Ok((header, PartSource::File(path.to_path_buf(), stamp)))
}

/// What tells a file rewritten between two reads: its length and modification time.
fn file_stamp(f: &std::fs::File) -> Option<(u64, std::time::SystemTime)> {
    let m = f.metadata().ok()?;
    Some((m.len(), m.modified().ok()?))
}

/// The first four bytes of every OpenEXR file.
pub(crate) const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// Whether `head` starts as an OpenEXR file, or the error that says it does not.
fn exr_magic(head: &[u8]) -> Result<(), String> {
    if head.starts_with(&EXR_MAGIC) {
        Ok(())
    } else {
        Err(format!(
            "not an OpenEXR file: it starts with {:02x?}, not the magic {EXR_MAGIC:02x?}",
            &head[..head.len().min(4)]
        ))
    }
}

/// Read an EXR file (at most [`MAX_EXR_BYTES`], an image of at most [`MAX_IMAGE_PIXELS`]).
/// Errors name the file.
pub fn read_exr(path: &Path) -> Result<ExrRgb, String> {
    let name = path.display();
    let bytes =
        gonio_brdf::io::read_bytes_within(path, MAX_EXR_BYTES).map_err(|e| e.to_string())?;
    decode_exr(&bytes).map_err(|e| format!("{name}: {e}"))
}

/// Most decoded bytes per byte of file for each OpenEXR compression the decoder takes, where
/// the format bounds it: deflate packs at most 1032:1 (ZIP, and PXR24's 3 bytes per f32), RLE
/// 128 bytes into 2, PIZ's run codes 255 16-bit values into 9 bits. DWAA/DWAB and HTJ2K have no
/// such bound: their layers are held to [`MAX_IMAGE_PIXELS`] alone.
fn max_packing(c: exr::compression::Compression) -> Option<u64> {
    use exr::compression::Compression::*;
    match c {
        Uncompressed => Some(1),
        RLE => Some(64),
        ZIP1 | ZIP16 | PIZ | B44 | B44A => Some(1032),
        PXR24 => Some(1376),
        _ => None,
    }
}

/// A layer's pixels, decoded, fit the file's `file_len` bytes under its compression's
/// [`max_packing`]: checked before the decoder allocates them (a 4 KB file whose header
/// claimed 8192 × 8192 pixels had 800 MB allocated, then failed on missing bytes).
fn check_packing(h: &exr::meta::header::Header, file_len: u64) -> Result<(), String> {
    // Deep parts hold any number of samples a pixel (and the reader skips them).
    let Some(ratio) = max_packing(h.compression).filter(|_| !h.deep) else {
        return Ok(());
    };
    let (w, hh) = (h.layer_size.width() as u64, h.layer_size.height() as u64);
    // Each channel's samples (a subsampled one has fewer), at its sample size.
    let need: u64 = h
        .channels
        .list
        .iter()
        .map(|c| {
            let (sx, sy) = (c.sampling.x().max(1) as u64, c.sampling.y().max(1) as u64);
            c.sample_type.bytes_per_sample() as u64 * (w / sx) * (hh / sy)
        })
        .sum();
    if need > file_len.saturating_mul(ratio) {
        return Err(format!(
            "{w}×{hh} pixels need {need} bytes decoded, more than its compression ({:?}, at most {ratio}:1) packs into the file's {file_len} bytes: the file is truncated or its header is wrong",
            h.compression,
        ));
    }
    Ok(())
}

/// The header of the first layer with R, G and B channels, once every layer's size is within
/// [`MAX_IMAGE_PIXELS`] and fits the file's `file_len` bytes ([`check_packing`]).
fn rgb_header(meta: &exr::meta::MetaData, file_len: u64) -> Result<ExrHeader, String> {
    for (k, h) in meta.headers.iter().enumerate() {
        let (w, hh) = (h.layer_size.width() as u64, h.layer_size.height() as u64);
        if w == 0 || hh == 0 || w * hh > MAX_IMAGE_PIXELS {
            return Err(format!(
                "OpenEXR layer {}: {w}×{hh} pixels; need 1 to {MAX_IMAGE_PIXELS} (MAX_IMAGE_PIXELS)",
                k + 1
            ));
        }
    }
    for (k, h) in meta.headers.iter().enumerate() {
        check_packing(h, file_len).map_err(|e| format!("OpenEXR layer {}: {e}", k + 1))?;
    }
    // The layer the decoder takes: flat, with R, G and B at full resolution.
    let full = |h: &exr::meta::header::Header, n: &str| {
        h.channels
            .list
            .iter()
            .any(|c| c.name == *n && c.sampling == Vec2(1, 1))
    };
    let h = meta
        .headers
        .iter()
        .find(|h| !h.deep && full(h, "R") && full(h, "G") && full(h, "B"))
        .ok_or("OpenEXR: no layer has R, G and B channels (flat, not subsampled)")?;
    Ok(ExrHeader {
        width: h.layer_size.width() as u32,
        height: h.layer_size.height() as u32,
        attrs: text_attrs(&h.own_attributes),
    })
}

/// The value of the attribute `key` among `attrs`.
fn attr_in<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

/// A layer's text attributes, as (name, value), by name (the crate keeps them in a hash
/// map, whose order differs between two reads of the same file).
fn text_attrs(a: &LayerAttributes) -> Vec<(String, String)> {
    let mut attrs: Vec<(String, String)> = a
        .other
        .iter()
        .filter_map(|(k, v)| match v {
            AttributeValue::Text(t) => Some((k.to_string(), t.to_string())),
            _ => None,
        })
        .collect();
    attrs.sort();
    attrs
}

/// The decoder's pixel storage: the image row-major, and a bit per pixel set once decoded.
struct Pixels {
    width: usize,
    rgb: Vec<Vec3>,
    written: Vec<u64>,
}

/// Decode EXR bytes (see [`read_exr`]): the first layer with R, G and B channels (any pixel
/// type, alpha ignored). Every layer's size is checked in the header before any pixel is
/// decoded, and a panic of the decoder on malformed data becomes an error.
pub fn decode_exr(bytes: &[u8]) -> Result<ExrRgb, String> {
    use std::io::Cursor;
    exr_header(bytes)?;
    let result = std::panic::catch_unwind(|| {
        exr::prelude::read()
            .no_deep_data()
            .largest_resolution_level()
            .rgb_channels(
                |size: Vec2<usize>, _| {
                    let n = size.width() * size.height();
                    Pixels {
                        width: size.width(),
                        rgb: vec![Vec3::ZERO; n],
                        written: vec![0; n.div_ceil(64)],
                    }
                },
                |px: &mut Pixels, p: Vec2<usize>, (r, g, b): (f32, f32, f32)| {
                    let i = p.y() * px.width + p.x();
                    if let Some(v) = px.rgb.get_mut(i) {
                        *v = Vec3::new(r, g, b);
                        px.written[i / 64] |= 1 << (i % 64);
                    }
                },
            )
            .first_valid_layer()
            .all_attributes()
            .non_parallel()
            .from_buffered(Cursor::new(bytes))
    });
    let img = match result {
        Ok(Ok(img)) => img,
        Ok(Err(e)) => return Err(format!("OpenEXR: {e}")),
        Err(_) => return Err("OpenEXR: the decoder failed on malformed data".into()),
    };
    let layer = img.layer_data;
    let px = layer.channel_data.pixels;
    // The decoder places each chunk where its header says: a chunk whose place was changed
    // (a duplicate) leaves another unwritten, which would read as black.
    if let Some(i) = (0..px.rgb.len()).find(|&i| px.written[i / 64] & (1 << (i % 64)) == 0) {
        return Err(format!(
            "OpenEXR: pixel (x {}, y {}) is in no chunk: a chunk is missing or duplicated",
            i % px.width.max(1),
            i / px.width.max(1)
        ));
    }
    let attrs = text_attrs(&layer.attributes);
    let size = layer.size;
    Ok(ExrRgb {
        width: size.width() as u32,
        height: size.height() as u32,
        rgb: px.rgb,
        attrs,
    })
}

/// The shard metadata of a part read from `name`, or an error saying what is missing.
pub fn shard_info(name: &str, part: &ExrHeader) -> Result<ShardInfo, String> {
    let get = |k: &str| {
        part.attr(k).ok_or_else(|| {
            format!("{name}: not a gonio render part (no {k} attribute; render with -o part.exr)")
        })
    };
    fn nums<const N: usize, T: std::str::FromStr>(
        name: &str,
        k: &str,
        v: &str,
    ) -> Result<[T; N], String> {
        let bad = || {
            let what = if N == 1 { "a number" } else { "numbers" };
            let n = if N == 1 {
                String::new()
            } else {
                format!("{N} ")
            };
            format!("{name}: attribute {k} {v:?}: expected {n}{what} in range")
        };
        let parsed: Vec<T> = v
            .split_whitespace()
            .map(|t| t.parse().map_err(|_| bad()))
            .collect::<Result<_, _>>()?;
        parsed.try_into().map_err(|_| bad())
    }
    let info = ShardInfo {
        size: nums(name, KEYS[0], get(KEYS[0])?)?,
        crop: nums(name, KEYS[1], get(KEYS[1])?)?,
        samples: nums(name, KEYS[2], get(KEYS[2])?)?,
        seed: nums::<1, u64>(name, KEYS[3], get(KEYS[3])?)?[0],
        scene: get(KEYS[4])?.to_string(),
        exposure: nums::<1, f32>(name, KEYS[5], get(KEYS[5])?)?[0],
    };
    if !(info.exposure.is_finite() && info.exposure > 0.0) {
        return Err(format!(
            "{name}: attribute {} {}: must be finite and > 0, as a scene's exposure is",
            KEYS[5], info.exposure
        ));
    }
    let [x0, y0, x1, y1] = info.crop;
    let [a, b] = info.samples;
    if !(x0 < x1 && y0 < y1 && x1 <= info.size[0] && y1 <= info.size[1] && a < b) {
        return Err(format!(
            "{name}: inconsistent metadata: crop {:?} of an image {:?}, samples {a}..{b}",
            info.crop, info.size
        ));
    }
    // No render makes a larger image or takes more samples (a sweep found such parts merged).
    let [w, h] = info.size;
    crate::scene::image_size(["gonio:size width", "height"], w, h)
        .map_err(|e| format!("{name}: metadata beyond any render: {e}"))?;
    if b > MAX_SPP {
        return Err(format!(
            "{name}: metadata beyond any render: samples {a}..{b}, at most {MAX_SPP} (MAX_SPP)"
        ));
    }
    if (part.width, part.height) != (x1 - x0, y1 - y0) {
        return Err(format!(
            "{name}: the image is {}×{} but its crop {:?} is {}×{}",
            part.width,
            part.height,
            info.crop,
            x1 - x0,
            y1 - y0
        ));
    }
    Ok(info)
}

/// A render writes finite values ≥ 0; a part holding anything else is not one of its parts.
fn check_pixels(name: &str, part: &ExrRgb) -> Result<(), String> {
    match part
        .rgb
        .iter()
        .position(|p| !(p.is_finite() && p.min_element() >= 0.0))
    {
        Some(k) => {
            let w = part.width.max(1) as usize;
            Err(format!(
                "{name}: pixel (x {}, y {}) = {:?}: a render part holds finite values ≥ 0",
                k % w,
                k / w,
                part.rgb[k]
            ))
        }
        None => Ok(()),
    }
}

fn overlap(a: [u32; 4], b: [u32; 4]) -> bool {
    a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3]
}

/// Merge render parts (named for errors): crops are assembled and the parts of one crop
/// averaged weighted by their sample counts. Refused, saying which parts and why: different
/// scenes, seeds, image sizes or exposures, crops that overlap without being equal, overlapping sample
/// ranges, crops with different samples, and parts that do not fill their bounding box.
///
/// ```
/// use gonio_render::exrio::{decode_exr, exr_bytes, merge, ShardInfo};
/// use gonio_render::render::Image;
/// use glam::Vec3;
/// let part = |samples: [u32; 2], v: f32| {
///     let info = ShardInfo { size: [2, 1], crop: [0, 0, 2, 1], samples, seed: 0,
///                            scene: "s".into(), exposure: 1.0 };
///     let img = Image { width: 2, height: 1, rgb: vec![Vec3::splat(v); 2] };
///     decode_exr(&exr_bytes(&img, Some(&info)).unwrap()).unwrap()
/// };
/// let (img, info) = merge(&[("a", part([0, 1], 1.0)), ("b", part([1, 4], 3.0))]).unwrap();
/// assert_eq!(info.samples, [0, 4]);
/// assert!((img.rgb[0].x - 2.5).abs() < 1e-6); // (1·1 + 3·3) / 4
/// assert!(merge(&[("a", part([0, 2], 1.0)), ("b", part([1, 4], 3.0))]).is_err());
/// ```
pub fn merge(parts: &[(&str, ExrRgb)]) -> Result<(Image, ShardInfo), String> {
    let names: Vec<&str> = parts.iter().map(|p| p.0).collect();
    let headers: Vec<ExrHeader> = parts.iter().map(|p| p.1.header()).collect();
    merge_parts(&names, &headers, |k| Ok(&parts[k].1))
}

/// [`merge`] planned from the parts' headers (`headers[k]` of the part named `names[k]`),
/// each part's pixels got from `pixels(k)` only when its turn comes, as many at a time as the
/// thread pool has threads: memory holds the merged image and that many parts, however many
/// parts there are. The sums are [`merge`]'s, in its order, so the image is the same bits. A
/// part whose pixels come with another header than `headers[k]` (its file changed meanwhile)
/// is refused. Errors of the headers come first, of the first bad part in `names`' order;
/// then the plan's; then those of the pixels, in the order the merge adds the parts (crop by
/// crop, each in sample order).
///
/// ```
/// use gonio_render::exrio::{decode_exr, exr_bytes, exr_header, merge_parts, ShardInfo};
/// use gonio_render::render::Image;
/// use glam::Vec3;
/// let part = |samples: [u32; 2], v: f32| {
///     let info = ShardInfo { size: [1, 1], crop: [0, 0, 1, 1], samples, seed: 0,
///                            scene: "s".into(), exposure: 1.0 };
///     let img = Image { width: 1, height: 1, rgb: vec![Vec3::splat(v)] };
///     exr_bytes(&img, Some(&info)).unwrap()
/// };
/// let files = [part([0, 1], 1.0), part([1, 4], 3.0)];
/// let headers: Vec<_> = files.iter().map(|b| exr_header(b).unwrap()).collect();
/// // Each part's pixels decoded only when the merge takes it.
/// let (img, _) = merge_parts(&["a", "b"], &headers, |k| decode_exr(&files[k])).unwrap();
/// assert!((img.rgb[0].x - 2.5).abs() < 1e-6);
/// ```
pub fn merge_parts<P: Borrow<ExrRgb> + Send>(
    names: &[&str],
    headers: &[ExrHeader],
    pixels: impl Fn(usize) -> Result<P, String> + Sync,
) -> Result<(Image, ShardInfo), String> {
    assert_eq!(names.len(), headers.len(), "a name per header");
    let infos: Vec<ShardInfo> = names
        .iter()
        .zip(headers)
        .map(|(n, h)| shard_info(n, h))
        .collect::<Result<_, _>>()?;
    let plan = plan_merge(names, &infos)?;
    let bbox = plan.bbox;
    let (w, h) = (bbox[2] - bbox[0], bbox[3] - bbox[1]);
    let mut sum = vec![Vec3::ZERO; (w * h) as usize];
    // Each crop's parts in sample order: per pixel, the order of the sum.
    let order: Vec<(usize, [u32; 4])> = plan
        .groups
        .iter()
        .flat_map(|(crop, g)| g.iter().map(|&k| (k, *crop)))
        .collect();
    for batch in order.chunks(rayon::current_num_threads().max(1)) {
        let read: Vec<Result<P, String>> = batch.par_iter().map(|&(k, _)| pixels(k)).collect();
        for (&(k, crop), part) in batch.iter().zip(read) {
            let part = part?;
            let part = part.borrow();
            if !part.has_header(&headers[k]) {
                return Err(format!("{}: {CHANGED}", names[k]));
            }
            check_pixels(names[k], part)?;
            let n = (infos[k].samples[1] - infos[k].samples[0]) as f32;
            for_crop(crop, bbox, |i, at| sum[at] += part.rgb[i] * n);
        }
    }
    for (crop, g) in &plan.groups {
        let total: u32 = g
            .iter()
            .map(|&k| infos[k].samples[1] - infos[k].samples[0])
            .sum();
        for_crop(*crop, bbox, |_, at| sum[at] /= total as f32);
    }
    let info = ShardInfo {
        crop: bbox,
        samples: plan.samples,
        ..infos[0].clone()
    };
    let img = Image {
        width: w,
        height: h,
        rgb: sum,
    };
    Ok((img, info))
}

/// `f(i, at)` for each pixel of `crop`: `i` its index in the crop, `at` in the image of `bbox`.
fn for_crop(crop: [u32; 4], bbox: [u32; 4], mut f: impl FnMut(usize, usize)) {
    let (cw, w) = (crop[2] - crop[0], bbox[2] - bbox[0]);
    for i in 0..(cw * (crop[3] - crop[1])) as usize {
        let (x, y) = (
            crop[0] + i as u32 % cw - bbox[0],
            crop[1] + i as u32 / cw - bbox[1],
        );
        f(i, (y * w + x) as usize);
    }
}

/// How parts fit together: their crops (each with its parts in sample order), the bounding
/// box they fill and the sample range every pixel holds.
struct MergePlan {
    groups: Vec<([u32; 4], Vec<usize>)>,
    bbox: [u32; 4],
    samples: [u32; 2],
}

/// The plan of a merge of the parts named `names` with the metadata `infos`, or why they do
/// not fit together.
fn plan_merge(names: &[&str], infos: &[ShardInfo]) -> Result<MergePlan, String> {
    let Some(first_name) = names.first() else {
        return Err("no parts to merge".into());
    };
    let base = &infos[0];
    for (name, i) in names.iter().zip(infos).skip(1) {
        let differs = if i.scene != base.scene {
            Some("scenes (or settings)")
        } else if i.seed != base.seed {
            Some("seeds")
        } else if i.size != base.size {
            Some("image sizes")
        } else if i.exposure != base.exposure {
            Some("exposures")
        } else {
            None
        };
        if let Some(what) = differs {
            return Err(format!(
                "{first_name} and {name} are parts of different renders: their {what} differ \
                 ({first_name}: scene {}, seed {}, {}×{}; {name}: scene {}, seed {}, {}×{})",
                base.scene,
                base.seed,
                base.size[0],
                base.size[1],
                i.scene,
                i.seed,
                i.size[0],
                i.size[1]
            ));
        }
    }
    // Group the parts by crop window, each group's parts in sample order.
    let mut groups: Vec<([u32; 4], Vec<usize>)> = Vec::new();
    for (k, i) in infos.iter().enumerate() {
        if let Some((c, g)) = groups.iter_mut().find(|(c, _)| overlap(*c, i.crop)) {
            if *c != i.crop {
                let other = names[g[0]];
                return Err(format!(
                    "{} (crop {:?}) and {other} (crop {c:?}) overlap without holding the same pixels",
                    names[k], i.crop
                ));
            }
            g.push(k);
        } else {
            groups.push((i.crop, vec![k]));
        }
    }
    let mut samples: Option<([u32; 2], [u32; 4])> = None;
    for (crop, g) in &mut groups {
        g.sort_by_key(|&k| infos[k].samples);
        for w in g.windows(2) {
            let (a, b) = (&infos[w[0]], &infos[w[1]]);
            if b.samples[0] < a.samples[1] {
                return Err(format!(
                    "{} and {} hold overlapping samples ({}..{} and {}..{}) of the same pixels",
                    names[w[0]],
                    names[w[1]],
                    a.samples[0],
                    a.samples[1],
                    b.samples[0],
                    b.samples[1]
                ));
            }
        }
        let (lo, hi) = (infos[g[0]].samples[0], infos[g[g.len() - 1]].samples[1]);
        let count: u32 = g
            .iter()
            .map(|&k| infos[k].samples[1] - infos[k].samples[0])
            .sum();
        let got = if count == hi - lo {
            Some([lo, hi])
        } else {
            None
        };
        match (samples, got) {
            (_, None) => {
                return Err(format!(
                    "the parts of crop {crop:?} hold samples with a gap between {lo} and {hi}: merge needs one contiguous range"
                ))
            }
            (None, Some(r)) => samples = Some((r, *crop)),
            (Some((r0, c0)), Some(r)) if r0 != r => {
                return Err(format!(
                    "crop {crop:?} holds samples {}..{} but crop {c0:?} holds {}..{}: every pixel needs the same samples",
                    r[0], r[1], r0[0], r0[1]
                ))
            }
            _ => {}
        }
    }
    let bbox = groups.iter().fold([u32::MAX, u32::MAX, 0, 0], |b, (c, _)| {
        [
            b[0].min(c[0]),
            b[1].min(c[1]),
            b[2].max(c[2]),
            b[3].max(c[3]),
        ]
    });
    let area = |c: [u32; 4]| (c[2] - c[0]) as u64 * (c[3] - c[1]) as u64;
    let covered: u64 = groups.iter().map(|(c, _)| area(*c)).sum();
    if covered != area(bbox) {
        return Err(format!(
            "the parts cover {covered} of the {} pixels of their bounding box {bbox:?}: some are missing",
            area(bbox)
        ));
    }
    Ok(MergePlan {
        groups,
        bbox,
        samples: samples.map_or([0, 1], |s| s.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bytes of a grey `width` × `height` image with no part metadata, checked to read.
    fn grey_exr(width: u32, height: u32) -> Vec<u8> {
        let img = Image {
            width,
            height,
            rgb: vec![Vec3::splat(0.5); (width * height) as usize],
        };
        let bytes = exr_bytes(&img, None).unwrap();
        assert!(decode_exr(&bytes).is_ok());
        bytes
    }

    /// Parts whose metadata or pixels no render writes are refused, naming the part: an
    /// exposure that is NaN or negative, pixels that are NaN, infinite or negative, and two
    /// parts that differ in exposure (the merged PNG depended on their order).
    #[test]
    fn merge_refuses_forged_parts() {
        let part = |samples: [u32; 2], exposure: f32, v: f32| {
            let info = ShardInfo {
                size: [2, 1],
                crop: [0, 0, 2, 1],
                samples,
                seed: 0,
                scene: "s".into(),
                exposure,
            };
            let img = Image {
                width: 2,
                height: 1,
                rgb: vec![Vec3::new(0.5, 0.5, 0.5), Vec3::new(0.5, v, 0.5)],
            };
            decode_exr(&exr_bytes(&img, Some(&info)).unwrap()).unwrap()
        };
        assert!(merge(&[("a", part([0, 1], 1.0, 0.5)), ("b", part([1, 2], 1.0, 0.5))]).is_ok());
        for (e, v, want) in [
            (f32::NAN, 0.5, "gonio:exposure"),
            (-1.0, 0.5, "gonio:exposure"),
            (1.0, f32::NAN, "pixel (x 1, y 0)"),
            (1.0, f32::INFINITY, "pixel (x 1, y 0)"),
            (1.0, -0.25, "pixel (x 1, y 0)"),
        ] {
            let err = merge(&[("bad.exr", part([0, 1], e, v))]).unwrap_err();
            assert!(err.contains("bad.exr") && err.contains(want), "{err}");
        }
        let err =
            merge(&[("a", part([0, 1], 1.0, 0.5)), ("b", part([1, 2], 2.0, 0.5))]).unwrap_err();
        assert!(err.contains("exposures"), "{err}");
        // Sizes and sample counts beyond any render's (a sweep merged a 2³² − 1 square).
        let beyond = |size: [u32; 2], crop: [u32; 4], samples: [u32; 2]| {
            let info = ShardInfo {
                size,
                crop,
                samples,
                seed: 0,
                scene: "s".into(),
                exposure: 1.0,
            };
            let img = Image {
                width: 2,
                height: 1,
                rgb: vec![Vec3::splat(0.5); 2],
            };
            let p = decode_exr(&exr_bytes(&img, Some(&info)).unwrap()).unwrap();
            merge(&[("big.exr", p)]).unwrap_err()
        };
        let m = u32::MAX;
        for err in [
            beyond([m, m], [m - 2, m - 1, m, m], [0, 1]),
            beyond([crate::scene::MAX_IMAGE_SIDE + 1, 1], [0, 0, 2, 1], [0, 1]),
            beyond([2, 1], [0, 0, 2, 1], [0, MAX_SPP + 1]),
            beyond(
                [crate::scene::MAX_IMAGE_SIDE, crate::scene::MAX_IMAGE_SIDE],
                [0, 0, 2, 1],
                [0, 1],
            ),
        ] {
            assert!(
                err.contains("big.exr") && err.contains("beyond any render"),
                "{err}"
            );
        }
    }

    /// A chunk whose coordinates were changed (so one place is decoded twice, another never)
    /// is an error, not black pixels.
    #[test]
    fn a_missing_or_duplicated_chunk_of_rows_is_an_error() {
        let mut bytes = grey_exr(128, 16);
        // The offset table's first entry points just past the table.
        let meta =
            exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&bytes), false).unwrap();
        let n = meta.headers[0].chunk_count;
        assert!(n > 1, "{n} chunks");
        let u64_at = |b: &[u8], i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap());
        let table = (0..bytes.len() - 8)
            .find(|&i| u64_at(&bytes, i) == (i + n * 8) as u64)
            .unwrap();
        let chunk = u64_at(&bytes, table) as usize;
        // The writer's 64 × 64 tiles: the first chunk claims the second's place (tile x 1).
        let second = u64_at(&bytes, table + 8) as usize;
        assert_eq!(&bytes[chunk..chunk + 4], &0i32.to_le_bytes());
        bytes.copy_within(second..second + 4, chunk);
        let err = decode_exr(&bytes).unwrap_err();
        assert!(err.contains("pixel (x 0, y 0) is in no chunk"), "{err}");
    }

    /// A header whose data window needs more decoded bytes than its compression can pack into
    /// the file is refused before the decoder allocates them.
    #[test]
    fn a_header_claiming_more_pixels_than_the_file_can_hold_is_refused_before_decoding() {
        let mut bytes = grey_exr(16, 16);
        // The data window's maximum corner (two i32 after its minimum) made 8191, 8191:
        // 8192² pixels that a file of a few KB cannot hold under any compression it names.
        let key = b"dataWindow\0box2i\0";
        let at = bytes.windows(key.len()).position(|w| w == key).unwrap() + key.len() + 4;
        bytes[at + 8..at + 12].copy_from_slice(&8191i32.to_le_bytes());
        bytes[at + 12..at + 16].copy_from_slice(&8191i32.to_le_bytes());
        let err = decode_exr(&bytes).unwrap_err();
        assert!(
            err.contains("8192×8192") && err.contains("packs into"),
            "{err}"
        );
    }

    /// A merge from headers decodes at most a part per thread of the pool at once, whatever
    /// the number of parts, and gives [`merge`]'s image bit for bit; a part whose pixels come
    /// with another header than the one planned from is refused, named.
    #[test]
    fn merge_holds_a_part_per_thread_and_notices_a_changed_part() {
        use std::sync::atomic::{AtomicUsize, Ordering::SeqCst};
        // Two crops (the rows) of a 3 × 2 image, each in 6 sample ranges of 1 to 6 samples.
        let mut parts = Vec::new();
        for (row, k) in (0..2u32).flat_map(|r| (0..6u32).map(move |k| (r, k))) {
            let a = k * (k + 1) / 2;
            let info = ShardInfo {
                size: [3, 2],
                crop: [0, row, 3, row + 1],
                samples: [a, a + k + 1],
                seed: 1,
                scene: "s".into(),
                exposure: 1.0,
            };
            let v = |x: u32| 0.1 + 0.37 * (x + 3 * row + 7 * k) as f32;
            let img = Image {
                width: 3,
                height: 1,
                rgb: (0..3)
                    .map(|x| Vec3::new(v(x), v(x) * 0.5, 1.0 / v(x)))
                    .collect(),
            };
            let name = format!("r{row}k{k}.exr");
            parts.push((
                name,
                decode_exr(&exr_bytes(&img, Some(&info)).unwrap()).unwrap(),
            ));
        }
        let named: Vec<(&str, ExrRgb)> =
            parts.iter().map(|(n, p)| (n.as_str(), p.clone())).collect();
        let names: Vec<&str> = named.iter().map(|p| p.0).collect();
        let headers: Vec<ExrHeader> = named.iter().map(|p| p.1.header()).collect();
        let (want, want_info) = merge(&named).unwrap();
        // A part that counts how many are decoded at once.
        struct Held<'a>(ExrRgb, &'a AtomicUsize);
        impl Borrow<ExrRgb> for Held<'_> {
            fn borrow(&self) -> &ExrRgb {
                &self.0
            }
        }
        impl Drop for Held<'_> {
            fn drop(&mut self) {
                self.1.fetch_sub(1, SeqCst);
            }
        }
        let (live, most) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let pixels = |k: usize| {
            most.fetch_max(live.fetch_add(1, SeqCst) + 1, SeqCst);
            Ok(Held(named[k].1.clone(), &live))
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let (got, info) = pool
            .install(|| merge_parts(&names, &headers, pixels))
            .unwrap();
        assert!(
            most.load(SeqCst) <= 3,
            "{} parts held at once",
            most.load(SeqCst)
        );
        assert_eq!(live.load(SeqCst), 0);
        assert_eq!(info, want_info);
        assert_eq!(info.samples, [0, 21]);
        let bits = |i: &Image| {
            i.rgb
                .iter()
                .flat_map(|v| v.to_array())
                .map(f32::to_bits)
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&got), bits(&want));
        // Each pixel the average of its ranges weighted by their sample counts, summed from 0
        // in sample order, then divided (the merge before it streamed), bit for bit.
        for (at, v) in got.rgb.iter().enumerate() {
            let row = at / 3;
            let mut sum = Vec3::ZERO;
            for k in 0..6 {
                sum += parts[row * 6 + k].1.rgb[at % 3] * (k + 1) as f32;
            }
            let want = (sum / 21.0).to_array().map(f32::to_bits);
            assert_eq!(want, v.to_array().map(f32::to_bits), "pixel {at}");
        }
        // Part 8 rewritten (another crop) between its header and its pixels.
        let changed = |k: usize| {
            let mut p = named[k].1.clone();
            if k == 8 {
                p.attrs.retain(|(n, _)| n != "gonio:crop");
                p.attrs.push(("gonio:crop".into(), "0 0 3 1".into()));
            }
            Ok(p)
        };
        let err = merge_parts(&names, &headers, changed).unwrap_err();
        assert!(err.contains("r1k2.exr") && err.contains("changed"), "{err}");
    }

    /// A part rewritten between its header's read and its pixels' is refused, and a device
    /// given as a part is refused by its first bytes, not read to the limit.
    #[test]
    fn open_parts_notice_a_rewrite_and_refuse_devices_at_once() {
        let p = std::env::temp_dir().join(format!("gonio-open-part-{}.exr", std::process::id()));
        let img = |v: f32| Image {
            width: 2,
            height: 2,
            rgb: vec![Vec3::splat(v); 4],
        };
        save_exr(&img(0.5), Some(&whole_2x2()), &p).unwrap();
        let (h, src) = open_part(&p).unwrap();
        assert_eq!(shard_info("p", &h).unwrap(), whole_2x2());
        assert_eq!(src.decode("p").unwrap().rgb, img(0.5).rgb);
        // The same header, other pixels (and another length: RLE packs 0.25 otherwise).
        let other = Image {
            rgb: vec![
                Vec3::new(0.1, 0.7, 0.3),
                Vec3::ONE,
                Vec3::ZERO,
                Vec3::splat(2.0),
            ],
            ..img(0.0)
        };
        save_exr(&other, Some(&whole_2x2()), &p).unwrap();
        let e = src.decode("p").unwrap_err();
        assert!(e.contains("changed while the parts were merged"), "{e}");
        std::fs::remove_file(&p).unwrap();
        #[cfg(unix)]
        {
            let e = open_part(Path::new("/dev/zero")).unwrap_err();
            assert!(
                e.contains("/dev/zero") && e.contains("not an OpenEXR file"),
                "{e}"
            );
        }
    }

    /// The metadata of a whole 2 × 2 render of samples 0..4.
    fn whole_2x2() -> ShardInfo {
        ShardInfo {
            size: [2, 2],
            crop: [0, 0, 2, 2],
            samples: [0, 4],
            seed: 7,
            scene: "0123456789abcdef".into(),
            exposure: 1.0,
        }
    }

    /// The same image and metadata give the same bytes every time (the encoder's custom
    /// attributes come in a hash map, whose order changes with each map), and the sorted
    /// header still reads back.
    #[test]
    fn exr_bytes_do_not_depend_on_the_attribute_map_order() {
        let img = Image {
            width: 2,
            height: 2,
            rgb: vec![Vec3::ONE; 4],
        };
        let info = whole_2x2();
        let first = exr_bytes(&img, Some(&info)).unwrap();
        for _ in 0..8 {
            assert_eq!(exr_bytes(&img, Some(&info)).unwrap(), first);
        }
        assert_eq!(shard_info("x", &exr_header(&first).unwrap()).unwrap(), info);
    }

    /// The parallel block writer gives the bytes of the crate's own sequential writer of the
    /// same layer, on an image whose edges cut its tiles, with special values and metadata,
    /// at one thread and at three.
    #[test]
    fn exr_bytes_are_the_crates_own_writers_bytes() {
        let (width, height) = (130u32, 70u32);
        let special = [f32::NAN, f32::INFINITY, -0.0, -1.5, f32::MIN_POSITIVE, 1e30];
        let rgb: Vec<Vec3> = (0..width * height)
            .map(|i| {
                let f = |k: u32| special.get(((i + k) % 97) as usize).copied();
                let x = (i as f32 * 0.37).sin();
                Vec3::new(f(0).unwrap_or(x), f(40).unwrap_or(x * x), i as f32)
            })
            .collect();
        let img = Image { width, height, rgb };
        // Metadata that does not fit the image: only the bytes are compared here.
        let info = whole_2x2();
        let w = width as usize;
        let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
            let v = img.rgb[p.y() * w + p.x()];
            (v.x, v.y, v.z)
        });
        let size = (w, height as usize);
        let attrs = exr_attributes(Some(&info));
        let layer = Layer::new(size, attrs, Encoding::FAST_LOSSLESS, channels);
        let mut reference = std::io::Cursor::new(Vec::new());
        ExrImage::from_layer(layer)
            .write()
            .to_buffered(&mut reference)
            .unwrap();
        let mut reference = reference.into_inner();
        sort_header_attributes(&mut reference).unwrap();
        for threads in [1, 3] {
            let ours = crate::render::on_threads(threads, || exr_bytes(&img, Some(&info)));
            assert!(ours.as_ref().unwrap() == &reference, "{threads} threads");
        }
    }

    #[test]
    fn exr_round_trips_pixels_in_order_with_the_metadata() {
        let img = Image {
            width: 3,
            height: 2,
            rgb: (0..6)
                .map(|i| Vec3::new(i as f32, 0.5, 1.0 / (i + 1) as f32))
                .collect(),
        };
        let info = ShardInfo {
            size: [10, 8],
            crop: [4, 5, 7, 7],
            samples: [3, 9],
            seed: u64::MAX,
            scene: "0123456789abcdef".into(),
            exposure: 0.7,
        };
        let bytes = exr_bytes(&img, Some(&info)).unwrap();
        let read = decode_exr(&bytes).unwrap();
        assert_eq!((read.width, read.height), (3, 2));
        assert_eq!(read.rgb, img.rgb, "pixels in row-major order, bit for bit");
        // The header alone says what the decoded layer says.
        assert_eq!(exr_header(&bytes).unwrap(), read.header());
        assert_eq!(shard_info("x", &read.header()).unwrap(), info);
        // The metadata must agree with the image.
        let wrong = ShardInfo {
            crop: [4, 5, 8, 7],
            ..info
        };
        let read = exr_header(&exr_bytes(&img, Some(&wrong)).unwrap()).unwrap();
        assert!(shard_info("x", &read).unwrap_err().contains("its crop"));
    }

    #[test]
    fn exr_garbage_is_an_error() {
        assert!(decode_exr(b"").is_err());
        assert!(decode_exr(b"\x76\x2f\x31\x01garbage").is_err());
        let img = Image {
            width: 4,
            height: 4,
            rgb: vec![Vec3::ONE; 16],
        };
        let bytes = exr_bytes(&img, None).unwrap();
        for cut in [8, bytes.len() / 2, bytes.len() - 1] {
            assert!(decode_exr(&bytes[..cut]).is_err(), "cut at {cut}");
        }
    }
}
