//! The unions' 2D booleans (beyond the thesis): the non-zero region of a sum of closed loops,
//! or a convex subject minus it, as contours to integrate ([`crate::direct::irradiance_union`]
//! for soft shadows, [`crate::ao_direct`] per half-cube face).
//!
//! Both sides of the boolean are snap-rounded onto an integer grid of [`UNION_GRID_BITS`]
//! over the union's window (a few ulps of its f64 coordinates, far below the tolerances), by a
//! power-of-two scale, so a vertex shared by two loops lands on the same grid point. The
//! boolean is Clipper2's (`clipper2-rust`, Vatti's sweep on i64 coordinates) for up to
//! [`CLIPPER2_MAX_LOOPS`] loops, and `i_overlay`'s (snap rounding with a segment tree) above
//! that, when Clipper2 reports a failure, and everywhere with
//! `LINESPACE_UNION_BOOLEAN=i_overlay` (for comparisons: the two libraries share no code).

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
/// scan line crosses active, so its cost grows with the loops side by side: on overlays sampled
/// from the dragon's shadows, Sibenik's AO (δ 2) and Conference's (δ 100), Clipper2 took 1.5–2×
/// less time than `i_overlay` up to 128 loops, 1.6× more from 128 to 512, and 5× more beyond
/// (Conference's points that see 2,500 chair loops within δ: 0.3–0.7 s against 0.06–0.08 s).
pub(crate) const CLIPPER2_MAX_LOOPS: usize = 128;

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

/// The two 2D boolean libraries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    Clipper2,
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
    /// `i_overlay`, and of those the fallbacks after Clipper2 reported a failure.
    counts: [u64; 3],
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
            Engine::Clipper2 => self.clipper2(rect, subject, loops),
            Engine::IOverlay => {
                self.i_overlay(rect, subject, loops);
                true
            }
        }
    }

    /// The counts since the last call, into `stats` (then reset).
    pub(crate) fn take_counts(&mut self, stats: &mut crate::stats::ShadeStats) {
        let [c, i, f] = std::mem::take(&mut self.counts);
        stats.union_booleans_clipper2 += c;
        stats.union_booleans_i_overlay += i;
        stats.union_boolean_fallbacks += f;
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
