//! Moving a batch's structure-of-arrays data in and out of packets: the lanes `i..i + m` of a
//! batch (optionally through a sort order), their active bits, and masked stores back, one
//! vector or one vector per channel (channel-major outputs, `out[ch·n + j]`). Shared by every
//! batch driver, so the lane bookkeeping is written once.

use gonio_simd::Simd;

/// Where a packet sits in its batch: `n` entries in all, lanes `i..i + m`, the lanes of
/// `bits` to write, and the sort order that maps lane positions to entries (if any).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Span<'a> {
    pub n: usize,
    pub i: usize,
    pub m: usize,
    pub bits: u32,
    pub order: Option<&'a [u32]>,
}

impl<'a> Span<'a> {
    /// The span of the packet starting at `i` of an `n`-entry batch with `lanes` lanes, with
    /// the active lanes of `active` (all without a mask).
    #[inline(always)]
    pub(crate) fn new(
        n: usize,
        i: usize,
        lanes: usize,
        active: Option<&[bool]>,
        order: Option<&'a [u32]>,
    ) -> Self {
        let m = (n - i).min(lanes);
        let mut span = Span {
            n,
            i,
            m,
            bits: 0,
            order,
        };
        span.bits = match active {
            None => (1u32 << m) - 1,
            Some(act) => (0..m).fold(0, |acc, k| acc | (act[span.entry(k)] as u32) << k),
        };
        span
    }

    /// `P` consecutive packets from `i` where `P` full ones remain (the last one used
    /// `used − 1`), else the one packet at `i`: batches that overlap the latency of `P`
    /// packets' searches take them together.
    #[inline(always)]
    pub(crate) fn group<const P: usize>(
        n: usize,
        i: usize,
        lanes: usize,
        active: Option<&[bool]>,
    ) -> ([Span<'a>; P], usize) {
        let full = n - i >= P * lanes;
        let mut spans = [Span::new(n, i, lanes, active, None); P];
        if full {
            for (p, sp) in spans.iter_mut().enumerate().skip(1) {
                *sp = Span::new(n, i + p * lanes, lanes, active, None);
            }
        }
        (spans, if full { P } else { 1 })
    }

    /// The batch entry of lane `k`.
    #[inline(always)]
    pub(crate) fn entry(&self, k: usize) -> usize {
        self.order.map_or(self.i + k, |o| o[self.i + k] as usize)
    }

    /// True when every lane of a full packet, in order, is written.
    #[inline(always)]
    fn whole<S: Simd>(&self) -> bool {
        self.order.is_none() && self.bits == (1u32 << S::LANES) - 1
    }
}

/// Lanes of three slices (x, y, z) at a span, zero-padded.
#[inline(always)]
pub(crate) fn load3<S: Simd>(s: S, src: [&[f32]; 3], span: &Span) -> [S::F; 3] {
    let i = span.i;
    if span.order.is_none() && span.m == S::LANES {
        return [
            s.load(&src[0][i..]),
            s.load(&src[1][i..]),
            s.load(&src[2][i..]),
        ];
    }
    let mut buf = [[0f32; 16]; 3];
    for (a, row) in buf.iter_mut().enumerate() {
        for (k, slot) in row.iter_mut().enumerate().take(span.m) {
            *slot = src[a][span.entry(k)];
        }
    }
    [s.load(&buf[0]), s.load(&buf[1]), s.load(&buf[2])]
}

/// Lanes of two slices at a span, zero-padded.
#[inline(always)]
pub(crate) fn load2<S: Simd>(s: S, src: [&[f32]; 2], span: &Span) -> [S::F; 2] {
    let [a, b, _] = load3(s, [src[0], src[1], src[1]], span);
    [a, b]
}

/// Store the span's written lanes of `v` into `dst` (indexed by batch entry).
#[inline(always)]
pub(crate) fn scatter<S: Simd>(s: S, v: S::F, dst: &mut [f32], span: &Span) {
    if span.whole::<S>() {
        s.store(v, &mut dst[span.i..]);
        return;
    }
    let mut lanes = [0f32; 16];
    s.store(v, &mut lanes);
    for (k, x) in lanes.iter().enumerate().take(span.m) {
        if span.bits >> k & 1 != 0 {
            dst[span.entry(k)] = *x;
        }
    }
}

/// Store one vector per channel into channel-major `out` (`out[ch·n + entry]`).
#[inline(always)]
pub(crate) fn scatter_channels<S: Simd>(s: S, vs: &[S::F], out: &mut [f32], span: &Span) {
    for (ch, v) in vs.iter().enumerate() {
        scatter(s, *v, &mut out[ch * span.n..(ch + 1) * span.n], span);
    }
}

/// Build a vector from per-lane values computed by `f(k)` for the lanes in `bits` (0
/// elsewhere): the bridge from packets to scalar code.
#[inline(always)]
pub(crate) fn from_lanes<S: Simd>(s: S, bits: u32, mut f: impl FnMut(usize) -> f32) -> S::F {
    let mut lanes = [0f32; 16];
    for (k, l) in lanes.iter_mut().enumerate().take(S::LANES) {
        if bits >> k & 1 != 0 {
            *l = f(k);
        }
    }
    s.load(&lanes)
}
