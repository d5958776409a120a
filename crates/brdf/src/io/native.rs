//! gonio's native table format (`.gonio`): versioned, little-endian, with a 64-byte-aligned f32
//! payload that can be memory-mapped or read in one copy. The byte layout is documented in
//! `docs/format.md`; keep the two in step.

use super::bytes::Cursor;
use crate::error::{BrdfError, Location, Result};
use crate::model::axis::{Axis, AxisKind};
use crate::model::table::{
    checked_count, Channels, SpecularPart, Table, MAX_CHANNELS, MAX_SPECULAR_KNOTS,
};

/// The first 8 bytes of every native file.
pub const MAGIC: &[u8; 8] = b"GONIOTBL";
/// The version this gonio writes and reads.
pub const VERSION: u32 = 1;
/// Payload alignment in bytes.
pub const ALIGN: usize = 64;
/// Largest provenance text accepted (bytes).
const MAX_PROVENANCE: usize = 1 << 20;

const FLAG_TIS: u32 = 1;
const FLAG_SPECULAR: u32 = 2;
const FLAG_COSINE: u32 = 4;
const FLAG_TRANSMISSION: u32 = 8;
/// With [`FLAG_SPECULAR`]: the specular part depends on σ (a knot count and knots precede its
/// values). Without it, the part is constant and laid out as in files before this flag.
const FLAG_SPECULAR_SIGMA: u32 = 16;
/// The lobe axis is tilted (`Table::tilt`): one f32 offset (radians) per σ knot follows the
/// specular part.
const FLAG_TILT: u32 = 32;
const KNOWN_FLAGS: u32 =
    FLAG_TIS | FLAG_SPECULAR | FLAG_COSINE | FLAG_TRANSMISSION | FLAG_SPECULAR_SIGMA | FLAG_TILT;

fn perr(msg: impl Into<String>) -> BrdfError {
    BrdfError::Parse {
        at: Location::default(),
        msg: msg.into(),
    }
}

/// Serialise a table.
pub fn write(table: &Table) -> Vec<u8> {
    let c = table.channel_count();
    let mut h: Vec<u8> = Vec::new();
    let put_u32 = |h: &mut Vec<u8>, v: u32| h.extend_from_slice(&v.to_le_bytes());
    let put_f32 = |h: &mut Vec<u8>, v: f32| h.extend_from_slice(&v.to_le_bytes());
    let samples = table.samples();
    h.extend_from_slice(MAGIC);
    put_u32(&mut h, VERSION);
    put_u32(&mut h, 0); // header length, patched below
    h.extend_from_slice(&(samples.len() as u64).to_le_bytes());
    put_u32(&mut h, c as u32);
    put_u32(
        &mut h,
        match table.channels() {
            Channels::Mono => 0,
            Channels::Rgb => 1,
            Channels::Spectral(_) => 2,
        },
    );
    let flags = if table.tis.is_some() { FLAG_TIS } else { 0 }
        | if table.specular().is_some() {
            FLAG_SPECULAR
        } else {
            0
        }
        | if table.cosine_weighted {
            FLAG_COSINE
        } else {
            0
        }
        | if table.transmission {
            FLAG_TRANSMISSION
        } else {
            0
        }
        | match table.specular() {
            Some(s) if !(s.is_constant() && s.sigma_deg()[0] == 0.0) => FLAG_SPECULAR_SIGMA,
            _ => 0,
        }
        | if table.tilt().is_some() { FLAG_TILT } else { 0 };
    put_u32(&mut h, flags);
    put_u32(&mut h, 0);
    for a in table.axes() {
        put_u32(&mut h, a.kind().code());
        put_u32(&mut h, a.len() as u32);
    }
    for a in table.axes() {
        for &k in a.knots() {
            put_f32(&mut h, k);
        }
    }
    if let Channels::Spectral(w) = table.channels() {
        for &l in w {
            put_f32(&mut h, l);
        }
    }
    if let Some(tis) = &table.tis {
        for v in tis {
            put_f32(&mut h, v.unwrap_or(f32::NAN));
        }
    }
    if let Some(s) = table.specular() {
        if flags & FLAG_SPECULAR_SIGMA != 0 {
            put_u32(&mut h, s.sigma_deg().len() as u32);
            for &k in s.sigma_deg() {
                put_f32(&mut h, k);
            }
        }
        // The part's channels are the table's (Table::set_specular checks it).
        for &v in s.reflectance().iter().chain(s.transmittance()) {
            put_f32(&mut h, v);
        }
        put_f32(&mut h, s.ior());
    }
    for &o in table.tilt().unwrap_or_default() {
        put_f32(&mut h, o);
    }
    put_u32(&mut h, table.provenance.len() as u32);
    h.extend_from_slice(table.provenance.as_bytes());
    while !h.len().is_multiple_of(ALIGN) {
        h.push(0);
    }
    let hl = h.len() as u32;
    h[12..16].copy_from_slice(&hl.to_le_bytes());
    h.reserve(samples.len() * 4);
    for v in samples {
        put_f32(&mut h, v);
    }
    h
}

/// Parse a native file.
pub fn parse(bytes: &[u8]) -> Result<Table> {
    let mut c = Cursor::new(bytes);
    if c.take(8, "the magic number")? != MAGIC {
        return Err(perr(
            "not a gonio table (the file does not start with GONIOTBL)",
        ));
    }
    let version = c.u32("the version")?;
    if version != VERSION {
        let age = if version > VERSION {
            "a newer"
        } else {
            "an older"
        };
        return Err(perr(format!(
            "written in format version {version}, {age} version than this gonio reads ({VERSION}); convert it with a gonio that reads version {version}"
        )));
    }
    let header_len = c.u32("the header length")? as usize;
    let count = c.u64("the sample count")?;
    let nch = c.u32("the channel count")? as usize;
    let kind = c.u32("the channel kind")?;
    let flags = c.u32("the flags")?;
    let reserved = c.u32("the reserved word")?;
    if reserved != 0 {
        return Err(perr(format!(
            "the reserved header word is {reserved:#x}, not 0 (a newer or damaged file)"
        )));
    }
    if nch == 0 || nch > MAX_CHANNELS {
        return Err(perr(format!(
            "channel count {nch} outside 1..={MAX_CHANNELS}"
        )));
    }
    if flags & !KNOWN_FLAGS != 0 || (flags & FLAG_SPECULAR_SIGMA != 0 && flags & FLAG_SPECULAR == 0)
    {
        return Err(perr(format!("unknown flags {flags:#x}")));
    }
    let mut kinds = [AxisKind::Constant; 4];
    let mut lens = [0usize; 4];
    for i in 0..4 {
        let k = c.u32("an axis kind")?;
        kinds[i] = AxisKind::from_code(k)
            .ok_or_else(|| perr(format!("axis {i}: unknown kind code {k}")))?;
        lens[i] = c.u32("an axis length")? as usize;
        if lens[i] == 0 || lens[i] > crate::model::axis::MAX_KNOTS {
            return Err(perr(format!(
                "axis {i}: {} knots outside 1..={}",
                lens[i],
                crate::model::axis::MAX_KNOTS
            )));
        }
    }
    let expected = checked_count(lens.iter().copied(), nch).map_err(|e| perr(e.to_string()))?;
    if count != expected as u64 {
        return Err(perr(format!(
            "the header says {count} samples but the axes and channels give {expected}"
        )));
    }
    let names = crate::model::table::AXIS_NAMES;
    let mut axes = Vec::with_capacity(4);
    for i in 0..4 {
        let knots = c.f32s(lens[i], "axis knots")?;
        axes.push(Axis::new(kinds[i], knots).map_err(|e| perr(format!("{} axis: {e}", names[i])))?);
    }
    let channels = match kind {
        0 if nch == 1 => Channels::Mono,
        1 if nch == 3 => Channels::Rgb,
        2 => Channels::Spectral(c.f32s(nch, "wavelengths")?),
        _ => {
            return Err(perr(format!(
                "channel kind {kind} does not fit {nch} channels"
            )))
        }
    };
    let tis = if flags & FLAG_TIS != 0 {
        let v = c.f32s(lens[0] * lens[1] * nch, "the TIS values")?;
        // As the Zemax reader: the total integrated scatter is a fraction, never negative.
        if let Some((i, x)) = v.iter().enumerate().find(|(_, &x)| x < 0.0) {
            return Err(perr(format!("TIS value {i} is {x}: it cannot be negative")));
        }
        Some(v.into_iter().map(|x| x.is_finite().then_some(x)).collect())
    } else {
        None
    };
    let specular = if flags & FLAG_SPECULAR != 0 {
        let sigma = if flags & FLAG_SPECULAR_SIGMA != 0 {
            let n = c.u32("the specular knot count")? as usize;
            if n == 0 || n > MAX_SPECULAR_KNOTS {
                return Err(perr(format!(
                    "{n} specular σ knots: a specular part has 1 to {MAX_SPECULAR_KNOTS}"
                )));
            }
            c.f32s(n, "the specular σ knots")?
        } else {
            vec![0.0]
        };
        let reflectance = c.f32s(nch * sigma.len(), "the specular reflectance")?;
        let transmittance = c.f32s(nch * sigma.len(), "the specular transmittance")?;
        let ior = c.f32s(1, "the index of refraction")?[0];
        Some(
            SpecularPart::new(sigma, reflectance, transmittance, ior)
                .map_err(|e| perr(e.to_string()))?,
        )
    } else {
        None
    };
    let tilt = if flags & FLAG_TILT != 0 {
        Some(c.f32s(lens[1], "the axis offsets")?)
    } else {
        None
    };
    let plen = c.u32("the provenance length")? as usize;
    if plen > MAX_PROVENANCE {
        return Err(perr(format!(
            "provenance of {plen} bytes exceeds {MAX_PROVENANCE}"
        )));
    }
    let provenance = std::str::from_utf8(c.take(plen, "the provenance text")?)
        .map_err(|_| perr("the provenance text is not UTF-8"))?
        .to_string();
    if !header_len.is_multiple_of(ALIGN) || header_len < c.pos {
        return Err(perr(format!("bad header length {header_len}")));
    }
    let want_len = (header_len as u64).checked_add(count * 4);
    if want_len != Some(bytes.len() as u64) {
        return Err(perr(format!(
            "the file has {} bytes; header and {count} samples need {}",
            bytes.len(),
            want_len.unwrap_or(u64::MAX)
        )));
    }
    c.pos = header_len;
    let samples = c.f32s(expected, "the samples")?;
    let axes: [Axis; 4] = axes.try_into().expect("four axes");
    let mut table = Table::new(axes, channels, &samples).map_err(|e| perr(e.to_string()))?;
    table.tis = tis;
    if let Some(s) = specular {
        table.set_specular(s).map_err(|e| perr(e.to_string()))?;
    }
    table.set_tilt(tilt).map_err(|e| perr(e.to_string()))?;
    table.provenance = provenance;
    table.cosine_weighted = flags & FLAG_COSINE != 0;
    table.transmission = flags & FLAG_TRANSMISSION != 0;
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::generate::{generate, GridSpec};
    use crate::model::Model;

    fn sample_table() -> Table {
        let m = Model::AnisoGgx {
            kd: vec![0.2, 0.3, 0.4],
            f0: vec![0.5, 0.5, 0.5],
            alpha_x: 0.1,
            alpha_y: 0.3,
        };
        let mut t = generate(&m, &GridSpec::paper_4d()).unwrap();
        t.tis = Some(
            (0..17 * 7 * 3)
                .map(|i| if i % 5 == 0 { None } else { Some(i as f32) })
                .collect(),
        );
        t.set_specular(SpecularPart::constant(vec![0.1, 0.2, 0.3], vec![0.0; 3], 1.5).unwrap())
            .unwrap();
        t
    }

    #[test]
    fn write_read_identical() {
        let t = sample_table();
        let b = write(&t);
        assert_eq!(b.len() % 4, 0);
        let back = parse(&b).unwrap();
        assert_eq!(back, t);
        // A negative TIS is refused, as the Zemax reader refuses it.
        let mut neg = t.clone();
        neg.tis.as_mut().unwrap()[3] = Some(-0.5);
        let e = parse(&write(&neg)).unwrap_err().to_string();
        assert!(e.contains("TIS value 3 is -0.5"), "{e}");
        // A spectral 3D table too.
        let axes = t.axes().clone();
        let mut axes3 = axes.clone();
        axes3[0] = Axis::new(AxisKind::Constant, vec![0.0]).unwrap();
        let n = axes3.iter().map(|a| a.len()).product::<usize>() * 5;
        let s: Vec<f32> = (0..n).map(|i| i as f32 * 0.5).collect();
        let sp = Table::new(
            axes3,
            Channels::Spectral(vec![400.0, 450.0, 500.0, 550.0, 600.0]),
            &s,
        )
        .unwrap();
        assert_eq!(parse(&write(&sp)).unwrap(), sp);
    }

    #[test]
    fn other_versions_refused() {
        let mut b = write(&sample_table());
        b[8..12].copy_from_slice(&2u32.to_le_bytes());
        let e = parse(&b).unwrap_err().to_string();
        assert!(e.contains("version 2") && e.contains("newer"), "{e}");
        b[8..12].copy_from_slice(&0u32.to_le_bytes());
        let e = parse(&b).unwrap_err().to_string();
        assert!(e.contains("older"), "{e}");
    }

    #[test]
    fn truncations_and_corruptions_refused() {
        let b = write(&sample_table());
        for cut in [0, 7, 12, 30, 70, 200, b.len() / 2, b.len() - 4, b.len() - 1] {
            assert!(parse(&b[..cut]).is_err(), "cut at {cut}");
        }
        let mut big = b.clone();
        big[16..24].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(parse(&big).is_err());
        let mut nan = b.clone();
        let n = nan.len();
        nan[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(parse(&nan).unwrap_err().to_string().contains("finite"));
        let mut reserved = b.clone();
        reserved[36..40].copy_from_slice(&1u32.to_le_bytes());
        assert!(parse(&reserved)
            .unwrap_err()
            .to_string()
            .contains("reserved"));
        let mut huge_axis = b;
        huge_axis[44..48].copy_from_slice(&4_000_000u32.to_le_bytes());
        assert!(parse(&huge_axis).is_err());
    }
}
