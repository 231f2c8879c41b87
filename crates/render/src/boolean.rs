//! The unions' 2D booleans (beyond the thesis): the non-zero region of a sum of closed loops,
//! or a convex subject minus it, as contours to integrate ([`crate::direct::irradiance_union`]
//! for soft shadows, [`crate::ao_direct`] per half-cube face).
//!
//! Both sides of the boolean are snap-rounded onto an integer grid of [`UNION_GRID_BITS`]
//! over the union's window (a few ulps of its f64 coordinates, far below the tolerances), by a
//! power-of-two scale, so a vertex shared by two loops lands on the same grid point. The
//! boolean is Clipper2's (`clipper2-rust`, Vatti's sweep on i64 coordinates; in vertical
//! strips from twice [`STRIP_VERTICES`] vertices) for up to [`CLIPPER2_MAX_LOOPS`] loops, and
//! `i_overlay`'s (snap rounding with a segment tree) above that, when Clipper2 reports a
//! failure, and everywhere with `LINESPACE_UNION_BOOLEAN=i_overlay` (for comparisons: the two
//! libraries share no code).

use clipper2_rust::{ClipType, Clipper64, FillRule, Path64, Paths64, Point64};

/// The bits of the integer grid over a union's window (i64 coordinates): a step of 2^-50 of the
/// window, a few ulps of its f64 coordinates. Finer grids than the coordinates themselves make
/// vertices that differ by rounding alone (the same point projected through different clips,
/// points a clip puts on the window's side) distinct; `i_overlay` then repeated its snapping
/// rounds (one 926-edge overlay of Conference's AO: 122 ms at 61 bits, 94 ms at 55, 1.4 ms at
/// 50, the same area to 1e-15; see ARCHITECTURE.md).
pub(crate) const UNION_GRID_BITS: u32 = 50;

/// [`UNION_GRID_BITS`], or `LINESPACE_UNION_GRID_BITS` (8 to 60; read once; for comparisons).
pub(crate) fn union_grid_bits() -> u32 {
    static BITS: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
    *BITS.get_or_init(|| std::env::var("LINESPACE_UNION_GRID_BITS").ok().and_then(|v| v.parse().ok()).filter(|b| (8..=60).contains(b)).unwrap_or(UNION_GRID_BITS))
}

/// The most loops Clipper2 is given; more go to `i_overlay`. Vatti's sweep keeps every edge the
/// scan line crosses active, so its cost grows with the loops side by side. In one sweep, on
/// overlays sampled from the dragon's shadows, Sibenik's AO (δ 2) and Conference's (δ 100),
/// Clipper2 took 1.5–2× less time than `i_overlay` up to 128 loops, 1.6× more from 128 to 512,
/// and 5× more beyond (Conference's points that see 2,500 chair loops within δ). Cut into
/// strips ([`STRIP_VERTICES`]) it beat `i_overlay` on all of Conference's AO (every point
/// by Clipper2: ×1.05 on the whole run), so only more loops than 512 per strip of the most
/// strips go to `i_overlay` (an extrapolation: no harness scene has that many).
pub(crate) const CLIPPER2_MAX_LOOPS: usize = 512 * MAX_STRIPS;

/// Vertices per vertical strip for Clipper2: a boolean of at least twice this many vertices (in
/// all its loops) is cut into strips of about this many at its vertices' x quantiles (at most
/// [`MAX_STRIPS`]), and each strip is swept apart (Vatti's sweep walks its whole active edge
/// list at every scanbeam, so its cost is the scanbeams times the edges side by side; a strip
/// has a fraction of both).
pub(crate) const STRIP_VERTICES: usize = 256;

/// The most strips of one boolean.
const MAX_STRIPS: usize = 16;

/// Whether the unions use `i_overlay` instead of Clipper2 (`LINESPACE_UNION_BOOLEAN=i_overlay`;
/// read once).
fn use_i_overlay() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var("LINESPACE_UNION_BOOLEAN").is_ok_and(|v| v == "i_overlay"))
}

/// `v` rounded to the nearest integer (ties to even), as [`f64::round_ties_even`] but without
/// its library call for |v| < 2^51 (the 50-bit grid; the call was 2% of the dragon's shadow
/// run): adding and subtracting 1.5 · 2^52 leaves no fraction bits (IEEE arithmetic, which
/// Rust does not reassociate). Finer grids (`LINESPACE_UNION_GRID_BITS` above 50) take the call.
#[inline]
fn to_grid(v: f64) -> i64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    if v.abs() < 2_251_799_813_685_248.0 {
        ((v + SHIFT) - SHIFT) as i64
    } else {
        v.round_ties_even() as i64
    }
}

/// The closed loop `src` (its x range `r`) cut to the strip `l ≤ x ≤ h` into `dst`: the
/// points where its edges cross the strip's sides inserted, every x clamped to the strip, and
/// the points between two others on the same side dropped (see [`Boolean::clipper2_strips`]).
fn cut_to_strip(src: &[[f64; 2]], r: [f64; 2], l: f64, h: f64, dst: &mut Vec<[f64; 2]>) {
    dst.clear();
    if r[0] >= l && r[1] <= h {
        dst.extend_from_slice(src);
        return;
    }
    let mut push = |p: [f64; 2]| {
        let q = [p[0].clamp(l, h), p[1]];
        let k = dst.len();
        if k >= 2 && (q[0] == l || q[0] == h) && dst[k - 1][0] == q[0] && dst[k - 2][0] == q[0] {
            dst[k - 1] = q;
        } else {
            dst.push(q);
        }
    };
    // Where the edge a–b crosses x = c, from its end of smaller x (the same bits whichever
    // way a loop runs along it).
    let cross = |a: [f64; 2], b: [f64; 2], c: f64| -> [f64; 2] {
        let (p, q) = if a[0] < b[0] { (a, b) } else { (b, a) };
        [c, p[1] + (c - p[0]) / (q[0] - p[0]) * (q[1] - p[1])]
    };
    let m = src.len();
    for i in 0..m {
        let (a, b) = (src[i], src[(i + 1) % m]);
        push(a);
        let crosses = |c: f64| (a[0] < c && c < b[0]) || (b[0] < c && c < a[0]);
        match (crosses(l), crosses(h)) {
            (true, true) if a[0] < b[0] => {
                push(cross(a, b, l));
                push(cross(a, b, h));
            }
            (true, true) => {
                push(cross(a, b, h));
                push(cross(a, b, l));
            }
            (true, false) => push(cross(a, b, l)),
            (false, true) => push(cross(a, b, h)),
            (false, false) => {}
        }
    }
}

/// The two 2D boolean libraries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// Clipper2, strip by strip from twice [`STRIP_VERTICES`] vertices (the default's).
    Clipper2,
    /// Clipper2 in one sweep (for comparisons).
    Clipper2OneSweep,
    IOverlay,
}

/// A union's window, with the margin the contours may reach: `[min_x, min_y, max_x, max_y]`.
pub type Rect = [f64; 4];

/// Scratch buffers of [`Boolean::nonzero`], kept across a thread's points.
#[derive(Default)]
pub struct Boolean {
    clipper: Clipper64,
    subject: Paths64,
    clip: Paths64,
    out: Paths64,
    /// The result's contours in window coordinates (outer ones counter-clockwise, holes
    /// clockwise).
    pub contours: Vec<Vec<[f64; 2]>>,
    /// Counts since the last [`Boolean::take_counts`]: booleans answered by Clipper2, by
    /// `i_overlay`, of those the fallbacks after Clipper2 reported a failure, and the strips
    /// Clipper2 swept.
    counts: [u64; 4],
    /// The strips' buffers: the vertices' x, the loops' x ranges, the loops and the subject
    /// cut to a strip.
    xs: Vec<f64>,
    ranges: Vec<[f64; 2]>,
    strip_loops: Vec<Vec<[f64; 2]>>,
    strip_subject: Vec<[f64; 2]>,
}

impl Boolean {
    /// The region where the loops' winding number is not zero, or with `subject` (a convex
    /// polygon, counter-clockwise) the subject minus that region, into `self.contours`: every
    /// vertex within `rect`.
    pub fn nonzero(&mut self, rect: Rect, subject: Option<&[[f64; 2]]>, loops: &[Vec<[f64; 2]>]) {
        let clipper2 = !use_i_overlay() && loops.len() <= CLIPPER2_MAX_LOOPS;
        if clipper2 && self.nonzero_by(Engine::Clipper2, rect, subject, loops) {
            self.counts[0] += 1;
        } else {
            self.counts[1] += 1;
            self.counts[2] += clipper2 as u64;
            self.nonzero_by(Engine::IOverlay, rect, subject, loops);
        }
    }

    /// [`Boolean::nonzero`] by one engine (for benchmarks and comparisons): `false` when
    /// Clipper2 was asked and reported a failure (`self.contours` then empty).
    pub fn nonzero_by(&mut self, engine: Engine, rect: Rect, subject: Option<&[[f64; 2]]>, loops: &[Vec<[f64; 2]>]) -> bool {
        self.contours.clear();
        match engine {
            Engine::Clipper2 => self.clipper2_strips(rect, subject, loops),
            Engine::Clipper2OneSweep => self.clipper2(rect, subject, loops),
            Engine::IOverlay => {
                self.i_overlay(rect, subject, loops);
                true
            }
        }
    }

    /// The counts since the last call, into `stats` (then reset).
    pub(crate) fn take_counts(&mut self, stats: &mut crate::stats::ShadeStats) {
        let [c, i, f, k] = std::mem::take(&mut self.counts);
        stats.union_booleans_clipper2 += c;
        stats.union_booleans_i_overlay += i;
        stats.union_boolean_fallbacks += f;
        stats.union_boolean_strips += k;
    }

    /// Clipper2's answer, strip by strip when the loops have at least twice
    /// [`STRIP_VERTICES`] vertices; `false` when it reports a failure.
    ///
    /// A loop cut to the strip `l ≤ x ≤ h` keeps its winding number at every point inside:
    /// the points where its edges cross `x = l` and `x = h` are inserted, then every vertex's x
    /// is clamped to the strip, which moves the parts outside onto the strip's sides without
    /// crossing a point inside. A crossing is computed from its edge alone, so the two strips
    /// beside a cut put it on the same point, and every strip has the same grid (`rect`): the
    /// contours of neighbouring strips meet along the cut, where their edges go both ways and
    /// cancel in the boundary integrals that use them.
    fn clipper2_strips(&mut self, rect: Rect, subject: Option<&[[f64; 2]]>, loops: &[Vec<[f64; 2]>]) -> bool {
        let n: usize = loops.iter().map(Vec::len).sum();
        let k = (n / STRIP_VERTICES).clamp(1, MAX_STRIPS);
        if k == 1 {
            return self.clipper2(rect, subject, loops);
        }
        let mut xs = std::mem::take(&mut self.xs);
        xs.clear();
        xs.extend(loops.iter().flatten().map(|p| p[0]));
        let mut cuts: smallvec::SmallVec<[f64; MAX_STRIPS]> = smallvec::SmallVec::new();
        for j in 1..k {
            let (_, v, _) = xs.select_nth_unstable_by(j * n / k, f64::total_cmp);
            cuts.push(*v);
        }
        self.xs = xs;
        cuts.sort_unstable_by(f64::total_cmp);
        cuts.dedup();
        let mut ranges = std::mem::take(&mut self.ranges);
        ranges.clear();
        let x_range = |l: &[[f64; 2]]| l.iter().fold([f64::INFINITY, f64::NEG_INFINITY], |r, p| [r[0].min(p[0]), r[1].max(p[0])]);
        ranges.extend(loops.iter().map(|l| x_range(l)));
        let sub_range = subject.map(x_range);
        let mut strip = std::mem::take(&mut self.strip_loops);
        let mut sub = std::mem::take(&mut self.strip_subject);
        let mut ok = true;
        for j in 0..=cuts.len() {
            let l = if j == 0 { f64::NEG_INFINITY } else { cuts[j - 1] };
            let h = cuts.get(j).copied().unwrap_or(f64::INFINITY);
            let subj = match (subject, sub_range) {
                (Some(sj), Some(r)) => {
                    if r[1] <= l || r[0] >= h {
                        continue;
                    }
                    cut_to_strip(sj, r, l, h, &mut sub);
                    Some(&sub[..])
                }
                _ => None,
            };
            let mut used = 0;
            for (lp, r) in loops.iter().zip(&ranges) {
                if r[1] <= l || r[0] >= h {
                    continue;
                }
                if used == strip.len() {
                    strip.push(Vec::new());
                }
                cut_to_strip(lp, *r, l, h, &mut strip[used]);
                used += 1;
            }
            if used == 0 && subj.is_none() {
                continue;
            }
            self.counts[3] += 1;
            if !self.clipper2(rect, subj, &strip[..used]) {
                ok = false;
                break;
            }
        }
        self.ranges = ranges;
        self.strip_loops = strip;
        self.strip_subject = sub;
        ok
    }

    /// Clipper2's answer; `false` when it reports a failure.
    fn clipper2(&mut self, rect: Rect, subject: Option<&[[f64; 2]]>, loops: &[Vec<[f64; 2]>]) -> bool {
        let (cx, cy) = (0.5 * (rect[0] + rect[2]), 0.5 * (rect[1] + rect[3]));
        let radius = (0.5 * (rect[2] - rect[0])).max(0.5 * (rect[3] - rect[1]));
        if !(radius > 0.0 && radius.is_finite()) {
            return false;
        }
        // A power of two, so that scaling back is exact.
        let scale = (union_grid_bits() as f64 - radius.log2().ceil()).exp2();
        let inv = 1.0 / scale;
        let path = |l: &[[f64; 2]]| -> Path64 { l.iter().map(|p| Point64::new(to_grid((p[0] - cx) * scale), to_grid((p[1] - cy) * scale))).collect() };
        self.subject.clear();
        self.clip.clear();
        self.clipper.clear();
        let clip_type = match subject {
            Some(s) => {
                self.subject.push(path(s));
                self.clip.extend(loops.iter().map(|l| path(l)));
                self.clipper.add_clip(&self.clip);
                ClipType::Difference
            }
            None => {
                self.subject.extend(loops.iter().map(|l| path(l)));
                ClipType::Union
            }
        };
        self.clipper.add_subject(&self.subject);
        if !self.clipper.execute(clip_type, FillRule::NonZero, &mut self.out, None) {
            return false;
        }
        self.contours.extend(self.out.iter().filter(|c| c.len() >= 3).map(|c| c.iter().map(|p| [cx + p.x as f64 * inv, cy + p.y as f64 * inv]).collect()));
        true
    }

    /// `i_overlay`'s answer (the same grid).
    fn i_overlay(&mut self, rect: Rect, subject: Option<&[[f64; 2]]>, loops: &[Vec<[f64; 2]>]) {
        use i_overlay::core::fill_rule::FillRule;
        use i_overlay::core::overlay::ShapeType;
        use i_overlay::core::overlay_rule::OverlayRule;
        use i_overlay::i_float::float::rect::FloatRect;

        let rect = FloatRect { min_x: rect[0], min_y: rect[1], max_x: rect[2], max_y: rect[3] };
        let adapter = i_overlay::i_float::adapter::FloatPointAdapter::<[f64; 2], i64>::with_coordinate_bits(rect, union_grid_bits());
        let n = loops.iter().map(Vec::len).sum::<usize>() + subject.map_or(0, <[_]>::len);
        let mut ov = i_overlay::float::overlay::FloatOverlay::with_adapter(adapter, n);
        let (rule, loop_type) = match subject {
            Some(s) => {
                ov = ov.unsafe_add_contour(s, ShapeType::Subject);
                (OverlayRule::Difference, ShapeType::Clip)
            }
            None => (OverlayRule::Subject, ShapeType::Subject),
        };
        for l in loops {
            ov = ov.unsafe_add_contour(l, loop_type);
        }
        let shapes = ov.overlay(rule, FillRule::NonZero);
        self.contours.extend(shapes.into_iter().flatten().filter(|c| c.len() >= 3));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(contours: &[Vec<[f64; 2]>]) -> f64 {
        contours.iter().map(|c| (0..c.len()).map(|j| {
            let (a, b) = (c[j], c[(j + 1) % c.len()]);
            a[0] * b[1] - a[1] * b[0]
        }).sum::<f64>()).sum::<f64>() * 0.5
    }

    /// Both engines on one case: Clipper2's area and `i_overlay`'s.
    fn both(rect: Rect, subject: Option<&[[f64; 2]]>, loops: &[Vec<[f64; 2]>]) -> (f64, f64) {
        let mut b = Boolean::default();
        assert!(b.nonzero_by(Engine::Clipper2, rect, subject, loops));
        let a = area(&b.contours);
        assert!(b.nonzero_by(Engine::IOverlay, rect, subject, loops));
        (a, area(&b.contours))
    }

    /// The area and first moments of contours.
    fn moments(contours: &[Vec<[f64; 2]>]) -> [f64; 3] {
        let mut m = [0.0; 3];
        for c in contours {
            for j in 0..c.len() {
                let (a, b) = (c[j], c[(j + 1) % c.len()]);
                let cr = a[0] * b[1] - a[1] * b[0];
                m[0] += cr / 2.0;
                m[1] += cr * (a[0] + b[0]) / 6.0;
                m[2] += cr * (a[1] + b[1]) / 6.0;
            }
        }
        m
    }

    #[test]
    fn strips_agree_with_one_sweep_and_i_overlay() {
        // Jagged loops of many vertices, both orientations, some crossing the whole window
        // (every strip), vertices exactly on the cuts (they are vertices' x), edges along the
        // cuts' lines and the window's sides, with and without a subject.
        let mut rng = linespace_geom::rng::SplitMix64::new(11);
        let mut b = Boolean::default();
        for case in 0..24 {
            let n = 4 + case % 9;
            let mut loops: Vec<Vec<[f64; 2]>> = (0..n)
                .map(|i| {
                    let c = [rng.next_f64() * 2.0 - 1.0, rng.next_f64() * 2.0 - 1.0];
                    let r = if i == 0 { 1.3 } else { 0.1 + 0.5 * rng.next_f64() };
                    let m = 40 + (rng.next_f64() * 200.0) as usize;
                    let mut l: Vec<[f64; 2]> = (0..m)
                        .map(|k| {
                            let a = k as f64 / m as f64 * std::f64::consts::TAU;
                            let rr = r * (0.5 + rng.next_f64());
                            [(c[0] + rr * a.cos()).clamp(-1.2, 1.2), (c[1] + 0.3 * rr * a.sin()).clamp(-1.2, 1.2)]
                        })
                        .collect();
                    if i % 3 == 2 {
                        l.reverse();
                    }
                    l
                })
                .collect();
            // A comb along a vertical line through a vertex of another loop.
            let x0 = loops[1][0][0];
            loops.push(vec![[x0, -0.5], [x0, 0.5], [x0 + 0.2, 0.1], [x0, 0.05], [x0, -0.2], [x0 + 0.1, -0.3]]);
            let nv: usize = loops.iter().map(Vec::len).sum();
            assert!(nv >= 2 * STRIP_VERTICES, "{nv} vertices");
            let rect = [-1.3, -1.3, 1.3, 1.3];
            let light = [[-1.0, -0.8], [1.1, -1.0], [0.9, 0.9], [-1.0, 1.0]];
            for subject in [None, Some(&light[..])] {
                let mut m = Vec::new();
                for e in [Engine::Clipper2, Engine::Clipper2OneSweep, Engine::IOverlay] {
                    assert!(b.nonzero_by(e, rect, subject, &loops));
                    m.push(moments(&b.contours));
                }
                assert!(b.counts[3] > 0);
                for e in 1..3 {
                    for k in 0..3 {
                        assert!((m[0][k] - m[e][k]).abs() < 1e-12, "case {case}, subject {}: {:?} against {:?}", subject.is_some(), m[0], m[e]);
                    }
                }
                assert!(m[0][0] > 0.1, "{:?}", m[0]);
            }
        }
    }

    #[test]
    fn grid_rounding_is_round_ties_even() {
        let big = [2.0f64.powi(51) - 0.5, 2.0f64.powi(51), -(2.0f64.powi(52)) - 1.0, 2.0f64.powi(59) + 2048.0, -(2.0f64.powi(60))];
        for v in [0.0, 0.49999999999999994, 0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 1e15 + 0.5, -3.7, 2.0f64.powi(50) - 0.25, -(2.0f64.powi(50)) + 0.75, 123456.789].into_iter().chain(big) {
            assert_eq!(to_grid(v), v.round_ties_even() as i64, "{v}");
        }
    }

    #[test]
    fn overlapping_and_nested_loops_wind_non_zero() {
        let sq = |x0: f64, y0: f64, s: f64| vec![[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]];
        let rev = |mut l: Vec<[f64; 2]>| {
            l.reverse();
            l
        };
        let rect = [-0.1, -0.1, 1.1, 1.1];
        let light = sq(0.0, 0.0, 1.0);
        // Two overlapping squares (winding 2 where they meet), a hole in the first (winding 0),
        // and a square inside the hole again (winding 1).
        let loops = vec![sq(0.1, 0.1, 0.5), sq(0.3, 0.3, 0.5), rev(sq(0.15, 0.15, 0.1)), sq(0.17, 0.17, 0.05)];
        let covered = 0.25 + 0.25 - 0.09 - 0.01 + 0.0025;
        let (c, i) = both(rect, None, &loops);
        assert!((c - covered).abs() < 1e-12, "{c} {covered}");
        assert!((i - covered).abs() < 1e-12, "{i} {covered}");
        let (c, i) = both(rect, Some(&light), &loops);
        assert!((c - (1.0 - covered)).abs() < 1e-12, "{c}");
        assert!((i - (1.0 - covered)).abs() < 1e-12, "{i}");
        // A loop and its reverse cancel: nothing is covered.
        let (c, i) = both(rect, None, &[sq(0.2, 0.2, 0.3), rev(sq(0.2, 0.2, 0.3))]);
        assert!(c.abs() < 1e-15 && i.abs() < 1e-15, "{c} {i}");
    }

    #[test]
    fn self_intersecting_loops_and_edges_along_the_window() {
        // A bow tie (winding +1 and −1), a figure winding twice around a point, and loops with
        // edges both ways along the window's side (as clipping to the window leaves them).
        let rect = [-0.05, -0.05, 1.05, 1.05];
        let light = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let bow = vec![[0.1, 0.1], [0.4, 0.4], [0.4, 0.1], [0.1, 0.4]];
        let twice = vec![[0.6, 0.6], [0.9, 0.6], [0.9, 0.9], [0.6, 0.9], [0.6, 0.6], [0.9, 0.6], [0.9, 0.9], [0.6, 0.9]];
        let comb = vec![[0.0, 0.5], [0.0, 0.45], [0.2, 0.45], [0.0, 0.48], [0.0, 0.52], [0.2, 0.55], [0.0, 0.55], [0.0, 0.5]];
        let covered = 2.0 * 0.5 * 0.3 * 0.15 + 0.09;
        let loops = vec![bow, twice];
        let (c, i) = both(rect, None, &loops);
        assert!((c - covered).abs() < 1e-12 && (i - covered).abs() < 1e-12, "{c} {i} {covered}");
        let mut with_comb = loops.clone();
        with_comb.push(comb);
        let (c, i) = both(rect, Some(&light), &with_comb);
        assert!((c - i).abs() < 1e-12, "{c} {i}");
        assert!(c < 1.0 - covered && c > 1.0 - covered - 0.05, "{c}");
    }
}
