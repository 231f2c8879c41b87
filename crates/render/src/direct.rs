//! Points answered without a tree (beyond the thesis). A tree pays for itself through the
//! points that share it: its polytopes, their location and its nodes serve every later query.
//! A tile of one or two points has no later queries, and building poly(S→O) for each of its
//! hundreds of candidates costs more than answering the point directly: the light part, clipped
//! to the point's upper side, minus the cone from the point through each candidate occluder
//! (clipped to the point's upper side and the light's emitting side with the coplanar band, as
//! the trees clip them; occluders in a plane through the point skipped, as the trees' lines
//! through the point are). What is left is the exact visible part, as convex pieces, and
//! Lambert's formula integrates it.
//!
//! The subtraction follows the trees' way of choosing, without their polytopes: each piece of
//! the light keeps the list of cones that can still meet it; a cone covering the whole piece
//! hides it, else the piece is cut by a cone through its centroid (or else by the first that
//! meets it), and the parts outside go on with the rest of the list. A cone is tested against
//! a piece by circular cones around both before any plane is evaluated. Same values as the
//! trees to rounding (checked by the `shadows` fuzz target and the tests of this module).
//!
//! Under finely tessellated closed surfaces, [`irradiance_union`] takes the occluders by their
//! silhouettes from the point instead: the light part minus the union of their central
//! projections onto the light's plane, whose shared edges cancel (see ARCHITECTURE.md).

use linespace_geom::meshlet::Meshlets;
use linespace_geom::plane::Plane;
use linespace_geom::polygon::{Polygon, Side, Vertices};
use linespace_geom::tolerance::{AREA_REL_EPS, COPLANAR_REL_EPS, PLANE_REL_EPS, SIDE_REL_EPS};
use linespace_geom::DVec3;
use linespace_visibility::polytope::{clip_occluder, ON_LINE_REL_EPS};
use smallvec::SmallVec;

/// Tiles of at most this many points are answered directly, not by a tree. Measured on the
/// harness's scenes at 640×360 (same points, one run): see ARCHITECTURE.md.
pub const DIRECT_MAX_POINTS: usize = 8;

/// A circular cone from the origin: its axis and the cosine and sine of its half-angle
/// (cosine −1: the whole sphere, for what is not inside a convex circular cone).
#[derive(Clone, Copy)]
struct Round {
    axis: DVec3,
    cos: f64,
    sin: f64,
}

impl Round {
    /// The whole sphere (what is not inside a convex circular cone).
    const WHOLE: Round = Round { axis: DVec3::Z, cos: -1.0, sin: 0.0 };

    /// A circular cone from the origin holding the points `v` (none at the origin), widened by
    /// a margin well above rounding (its cosine lowered by 1e-9): a miss must be certain.
    /// Half-angles of 90° or more (no longer a convex cone) stand for the whole sphere.
    #[inline]
    fn around(v: &[DVec3]) -> Round {
        let mut dirs = [DVec3::ZERO; 16];
        let n = v.len().min(16);
        if n < v.len() {
            return Round::WHOLE;
        }
        let mut axis = DVec3::ZERO;
        for (d, p) in dirs.iter_mut().zip(v) {
            *d = p.normalize_or_zero();
            axis += *d;
        }
        let axis = axis.normalize_or_zero();
        if axis == DVec3::ZERO {
            return Round::WHOLE;
        }
        let cos = dirs[..n].iter().map(|d| axis.dot(*d)).fold(1.0, f64::min) - 1e-9;
        if cos <= 0.0 {
            return Round::WHOLE;
        }
        Round { axis, cos, sin: (1.0 - cos * cos).max(0.0).sqrt() }
    }

    /// Whether the two cones are certainly apart: the angle between the axes exceeds the sum
    /// of the half-angles (both below 90°).
    #[inline]
    fn apart(&self, o: &Round) -> bool {
        if self.cos <= -1.0 || o.cos <= -1.0 {
            return false;
        }
        // cos(a + b), a + b < 180°.
        let sum = self.cos * o.cos - self.sin * o.sin;
        self.axis.dot(o.axis) < sum
    }
}

/// A cone from the point through one occluder: its planes (`start..start + len` in the
/// scratch's list: one per edge, inside positive, `g(y) = −y · w` with the point at the
/// origin, with its tolerance) and a circular cone around it.
struct Cone {
    start: u32,
    len: u32,
    round: Round,
}

type Planes = [(DVec3, f64)];

/// Whether the direction `d` is strictly inside the cone (beyond the tolerances).
#[inline]
fn holds(planes: &Planes, d: DVec3) -> bool {
    planes.iter().all(|&(w, tol)| -d.dot(w) > tol)
}

/// Whether the whole piece is inside the cone (every vertex on the inner side of every plane or
/// on it, as [`Polygon::split_affine`] snaps).
#[inline]
fn covers(planes: &Planes, p: &Polygon) -> bool {
    planes.iter().all(|&(w, tol)| matches!(p.side_affine(w, 0.0, tol), Some(Side::Positive) | None))
}

/// Cut the piece by the cone: its parts outside are pushed to `out` and true returned when the
/// cone meets its interior; else the piece itself is pushed, whole, and false returned.
fn cut(planes: &Planes, p: Polygon, out: &mut Vec<Polygon>) -> bool {
    // Wholly outside one plane: disjoint, found before any split (the loop below would split
    // it by the planes before that one, then put it back whole).
    if planes.iter().any(|&(w, tol)| p.outside_affine(w, 0.0, tol)) {
        out.push(p);
        return false;
    }
    let mark = out.len();
    let mut rest: Option<Polygon> = None;
    for &(w, tol) in planes {
        let cur = rest.as_ref().unwrap_or(&p);
        match cur.split_affine(w, 0.0, tol) {
            (Side::Positive, _) => {}
            (Side::Negative, _) => {
                // Disjoint after all: the piece whole, not cut in parts.
                out.truncate(mark);
                out.push(p);
                return false;
            }
            (Side::Straddling, parts) => {
                let (pos, neg) = parts.expect("split parts");
                if neg.len() >= 3 {
                    out.push(neg);
                }
                if pos.len() < 3 {
                    // What was left inside has no area: nothing was hidden.
                    out.truncate(mark);
                    out.push(p);
                    return false;
                }
                rest = Some(pos);
            }
        }
    }
    true
}

/// The two planes in a frame at x (the point at the origin) and the light clipped to x's
/// upper side, in that frame; nothing when no light reaches x (x on or behind the light's
/// plane, or the light wholly below x's).
fn at_point(light: &Polygon, light_plane: &Plane, xplane: &Plane, x: DVec3, scale: f64) -> Option<(Plane, Plane, Polygon)> {
    let local = |p: &Plane| Plane { n: p.n, d: p.d + p.n.dot(x) };
    let (lp, xp) = (local(light_plane), local(xplane));
    if !(lp.eval(DVec3::ZERO) > 0.0) {
        return None;
    }
    let light = light.translated(-x).clip_above(&xp, scale)?;
    Some((lp, xp, light))
}

/// Whether the triangle `o` (x at the origin, in the scene's winding) faces away from x,
/// strictly (beyond rounding).
#[inline]
fn seen_from_behind(o: &Polygon, scale: f64) -> bool {
    let n = (o.v[1] - o.v[0]).cross(o.v[2] - o.v[0]);
    n.dot(-o.v[0]) < -PLANE_REL_EPS * scale * n.length()
}

/// Whether the polygon with area vector `av` (x at the origin) lies in a plane through x:
/// it meets the segments to x at x at most. Within the trees' tolerance of a point on a line
/// (x nearer would make a cone's sides undefined); a looser one skipped a steep face 6e-10
/// from a point moved off its contact with the floor, which hides all the light beyond its
/// plane (fuzzed).
#[inline]
fn through_x(o: &Polygon, av: DVec3, scale: f64) -> bool {
    av.normalize_or_zero().dot(-o.v[0]).abs() <= ON_LINE_REL_EPS * scale
}

/// Scratch buffers of [`irradiance`], kept across the points of a run's thread.
#[derive(Default)]
pub struct Scratch {
    /// Triangles skipped as seen from behind on closed surfaces, since the counter was reset.
    pub culled: u64,
    cones: Vec<Cone>,
    planes: Vec<(DVec3, f64)>,
    stack: Vec<(Polygon, Vec<u32>)>,
    parts: Vec<Polygon>,
}

/// The Lambert integral (normal `xplane.n`) of the part of `light` (a convex polygon with
/// emitting side `light_plane`'s upper side) that `x` sees past `occluders`, all in world
/// coordinates; `scale` bounds the distances of the tile (its tolerances).
///
/// `closed[i]` (empty: none) names the closed component (`MeshTopology::closed_component`)
/// occluder `i` is a whole triangle of, in the scene's winding; when `cull` says that the
/// component's winding number is 0 at x (just off it, towards the light) and on the light,
/// its triangles that x sees from behind are skipped. A segment from x to the light that
/// crosses such a surface crosses it both ways (the winding numbers at its ends agree), so it
/// also crosses a triangle whose front faces x: the kept ones hide what all of them hide
/// (up to segments that only graze, a set of no measure).
#[allow(clippy::too_many_arguments)]
pub fn irradiance(
    light: &Polygon,
    light_plane: &Plane,
    xplane: &Plane,
    x: DVec3,
    occluders: &[(u32, Vertices)],
    closed: &[Option<u32>],
    cull: impl Fn(u32) -> bool,
    scale: f64,
    s: &mut Scratch,
) -> f64 {
    let Some((lp, xp, light)) = at_point(light, light_plane, xplane, x, scale) else { return 0.0 };
    s.cones.clear();
    s.planes.clear();
    let light_round = Round::around(&light.v);
    // Occluders well above both planes are kept whole by `clip_occluder` (its own test,
    // repeated here without building the polygon twice).
    let band = COPLANAR_REL_EPS * scale;
    let margin = |p: &Plane| 2.0 * (band + PLANE_REL_EPS * scale) * p.n.length();
    let (ml, mx) = (margin(&lp), margin(&xp));
    for (i, (_, v)) in occluders.iter().enumerate() {
        let o = Polygon { v: v.iter().map(|p| *p - x).collect() };
        // Seen from behind on a closed surface: skipped.
        if closed.get(i).copied().flatten().is_some_and(|c| seen_from_behind(&o, scale) && cull(c)) {
            s.culled += 1;
            continue;
        }
        // Around the whole occluder (its clipped part lies within): apart from the light's
        // cone, it hides nothing.
        let round = Round::around(&o.v);
        if round.apart(&light_round) {
            continue;
        }
        let o = if o.v.iter().all(|p| lp.eval(*p) > ml && xp.eval(*p) > mx) {
            if !(o.area_vector().length() > AREA_REL_EPS * scale * scale) {
                continue;
            }
            o
        } else {
            let Some(o) = clip_occluder(&lp, &xp, &o, scale) else { continue };
            o
        };
        if through_x(&o, o.area_vector(), scale) {
            continue;
        }
        let g = o.centroid();
        let k = o.v.len();
        let start = s.planes.len() as u32;
        s.planes.extend((0..k).map(|i| {
            let w0 = o.v[i].cross(o.v[(i + 1) % k]);
            let w = if w0.dot(g) > 0.0 { -w0 } else { w0 };
            (w, SIDE_REL_EPS * w.length() * scale)
        }));
        s.cones.push(Cone { start, len: k as u32, round });
    }
    // Widest first: they hide whole pieces or cut the largest parts off early.
    s.cones.sort_unstable_by(|a, b| a.round.cos.total_cmp(&b.round.cos));
    let mut e = 0.0;
    let all: Vec<u32> = (0..s.cones.len() as u32).collect();
    s.stack.clear();
    s.stack.push((light, all));
    let Scratch { cones, planes, stack, parts, .. } = s;
    let planes_of = |c: u32| {
        let c = &cones[c as usize];
        &planes[c.start as usize..(c.start + c.len) as usize]
    };
    'pieces: while let Some((piece, list)) = stack.pop() {
        let round = Round::around(&piece.v);
        let list: Vec<u32> = list.into_iter().filter(|&c| !cones[c as usize].round.apart(&round)).collect();
        // One pass: a cone hiding the whole piece settles it; else the first through its
        // centroid cuts it.
        let centre = piece.centroid();
        let mut pick = None;
        for (j, &c) in list.iter().enumerate() {
            let pl = planes_of(c);
            // A cone with the centroid outside it neither covers the piece nor holds its
            // centroid (one dot product for most).
            if !pl.iter().all(|&(w, tol)| -centre.dot(w) >= -tol) {
                continue;
            }
            if covers(pl, &piece) {
                continue 'pieces;
            }
            if pick.is_none() && holds(pl, centre) {
                pick = Some(j);
            }
        }
        // Else the first that meets it (those before it miss the piece, so its parts too).
        let mut rest = piece;
        let mut start = 0;
        let order = pick.into_iter().chain(0..list.len());
        for j in order {
            parts.clear();
            if cut(planes_of(list[j]), rest, parts) {
                let others: Vec<u32> = list[start..].iter().copied().filter(|&c| c != list[j]).collect();
                for part in parts.drain(..) {
                    stack.push((part, others.clone()));
                }
                continue 'pieces;
            }
            rest = parts.pop().expect("the piece back");
            if Some(j) != pick {
                start = j + 1;
            }
        }
        // No cone meets it: visible.
        e += linespace_geom::lambert::irradiance_factor(&rest, DVec3::ZERO, xplane.n);
    }
    e
}

/// A 2D point of the light's plane as the key of exact equality (its coordinates' bits),
/// hashed as one word (the standard `[u64; 2]` hash feeds its bytes one by one to the hasher).
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Key([u64; 2]);

impl std::hash::Hash for Key {
    #[inline]
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        h.write_u64(self.0[0].wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29) ^ self.0[1]);
    }
}

/// An edge between two keys (the smaller first), hashed as one word.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) struct EdgeKey(Key, Key);

impl std::hash::Hash for EdgeKey {
    #[inline]
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        let a = self.0 .0[0].wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29) ^ self.0 .0[1];
        let b = self.1 .0[0].wrapping_mul(0xc2b2_ae3d_27d4_eb4f).rotate_left(31) ^ self.1 .0[1];
        h.write_u64(a.wrapping_mul(0x1656_67b1_9e37_79f9) ^ b);
    }
}

#[inline]
fn key(p: [f64; 2]) -> Key {
    // +0 and −0 are one point.
    Key([(p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits()])
}

/// A fast hasher for [`Key`] pairs (the standard one's DoS resistance is not needed here).
#[derive(Default, Clone, Copy)]
pub(crate) struct KeyHasher(u64);

impl std::hash::Hasher for KeyHasher {
    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(*b as u64);
        }
    }
    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
}

pub(crate) type KeyMap<K, V> = std::collections::HashMap<K, V, std::hash::BuildHasherDefault<KeyHasher>>;

/// Scratch buffers of [`irradiance_union`], kept across the points of a run's thread.
#[derive(Default)]
pub struct UnionScratch {
    /// Triangles skipped as seen from behind on closed surfaces, since the counter was reset.
    pub culled: u64,
    /// Directed edges of the occluders' projections with their multiplicity (an edge and its
    /// reverse cancel).
    pub(crate) edges: KeyMap<EdgeKey, i32>,
    /// The edges left, directed, each as many times as its multiplicity, sorted by their start,
    /// and which of them a loop has taken.
    out: Vec<(Key, Key, u32)>,
    taken: Vec<bool>,
    /// A tile's paths ([`UnionTile`]) projected at the point, those chained as one edge each
    /// (its ends and the path's number + 1, as `out`'s third member; 0 for an edge), and the
    /// closed ones.
    path_pts: Vec<[f64; 2]>,
    path_out: Vec<(Key, Key, u32)>,
    path_closed: Vec<u32>,
    /// Of each start in `out`, the first of its edges not known to be taken.
    starts: KeyMap<Key, u32>,
    /// The loops chained from them, the loop being chained.
    pub(crate) loops: Vec<Vec<[f64; 2]>>,
    ring: Vec<[f64; 2]>,
    clip: Vec<[f64; 2]>,
    /// The faces of the tile being prepared ([`prepare_union`]).
    pub marks: FaceMarks,
    /// The occluders' parts within δ of an ambient-occlusion point, in its tangent frame
    /// ([`crate::ao_direct`]).
    pub(crate) parts: Vec<SmallVec<[[f64; 3]; 8]>>,
    /// Of the occluders, the whole faces, their edges left and the loops chained from them.
    pub(crate) whole: Vec<u32>,
    /// The multiples of the meshlets whole at the point, by meshlet.
    pub(crate) meshlet_marks: FaceMarks,
    pub(crate) edges3: crate::ao_direct::Edges3,
    pub(crate) loops3: Vec<Vec<[f64; 3]>>,
    /// The 2D boolean's buffers.
    pub boolean: crate::boolean::Boolean,
}

/// The light's plane's frame at a point (at the origin): origin at the light's centroid, axes
/// along its first edge, and a rectangle 1% larger than the light around it (it holds the
/// light part of every point, so the rectangle does not depend on the point).
struct Frame {
    o: DVec3,
    u: DVec3,
    w: DVec3,
    nl: DVec3,
    /// The plane's distance from the origin (x), and `o · u`, `o · w`.
    dist: f64,
    ou: f64,
    ow: f64,
    lo: [f64; 2],
    hi: [f64; 2],
    /// The rectangle's margin (1% of the light's larger side).
    m: f64,
}

impl Frame {
    /// `light` and `lp` in the point's frame (world coordinates give the world's frame).
    fn new(light: &Polygon, lp: &Plane) -> Frame {
        let o = light.centroid();
        let nl = lp.n.normalize();
        let u = (light.v[1] - light.v[0]).reject_from(nl).normalize();
        let w = nl.cross(u);
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for q in &light.v {
            let p = [(*q - o).dot(u), (*q - o).dot(w)];
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let m = 0.01 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let (lo, hi) = ([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m]);
        Frame { o, u, w, nl, dist: lp.d / lp.n.length(), ou: o.dot(u), ow: o.dot(w), lo, hi, m }
    }

    #[inline]
    fn to2(&self, q: DVec3) -> [f64; 2] {
        [(q - self.o).dot(self.u), (q - self.o).dot(self.w)]
    }

    /// Homogeneous coordinates of the projection from the origin onto the light's plane, in
    /// its frame: `(X, Y, W)` with `(X / W, Y / W)` the point where the line from the origin
    /// through p meets the plane (W > 0: towards the light). Linear in p, so a polygon clipped
    /// to the rectangle in these coordinates is the polygon clipped to the pyramid from the
    /// origin over the rectangle.
    #[inline]
    fn hom(&self, p: DVec3) -> [f64; 3] {
        let wh = -self.nl.dot(p);
        [self.dist * p.dot(self.u) - self.ou * wh, self.dist * p.dot(self.w) - self.ow * wh, wh]
    }

    /// The rectangle's sides as functions of (X, Y, W), inside where positive.
    #[inline]
    fn side(&self, k: usize, h: &[f64; 3]) -> f64 {
        window_side(self.lo, self.hi, k, h)
    }

    /// Whether the points (homogeneous coordinates) all lie outside one side of the pyramid.
    #[inline]
    fn outside<'a>(&self, h: impl Iterator<Item = &'a [f64; 3]> + Clone) -> bool {
        (0..4).any(|k| h.clone().all(|h| self.side(k, h) < 0.0))
    }

    /// The projection of a vertex (W > 0; the same arithmetic for every polygon that has it,
    /// so that shared edges cancel and loops chain by exact equality).
    #[inline]
    fn point(&self, h: &[f64; 3]) -> [f64; 2] {
        [h[0] / h[2], h[1] / h[2]]
    }
}

/// A tile's occluders prepared for [`irradiance_union`] at each of its points (beyond the
/// thesis). A whole triangle of a closed surface whose treatment is the same at every point of
/// the tile (kept or skipped the same way, seen from the same side, well between each point
/// and the light, off the light's coplanar band) contributes the same
/// multiple of its boundary to the sum of projected boundaries at every point; an edge between
/// two such faces sums their two contributions once for the tile. Edges between two faces seen
/// from the same side cancel there, once, instead of at every point: each point projects only
/// the edges left (the silhouette from the whole tile, the edges next to faces taken point by
/// point) and takes the other occluders one by one.
#[derive(Default)]
pub struct UnionTile {
    /// Occluders (indices into the tile's list) taken at each point.
    dynamic: Vec<u32>,
    /// Edges with the same multiplicity at every point: their ends (world) and multiplicity;
    /// those not chained into the paths below.
    edges: Vec<(DVec3, DVec3, i32)>,
    /// The other edges of multiplicity one, chained into paths (see [`chain_fixed`]): path
    /// `k`'s vertices (world) are `path_vertices[path_start[k]..path_start[k + 1]]`, in the
    /// edges' direction; a closed path repeats its first vertex last.
    path_vertices: Vec<DVec3>,
    path_start: Vec<u32>,
    /// The back faces culled among the faces taken once.
    culled: u64,
    /// The meshlets taken whole that count (not all culled or skipped).
    meshlets: Vec<u32>,
    /// Faces taken once for the tile (those that count and those culled or skipped).
    fixed: u64,
}

impl UnionTile {
    /// Faces taken once for the tile.
    pub fn fixed(&self) -> u64 {
        self.fixed
    }

    /// Occluders taken at each point.
    pub fn dynamic(&self) -> usize {
        self.dynamic.len()
    }

    /// Edges each point projects for the faces taken once.
    pub fn edges(&self) -> usize {
        self.edges.len() + self.path_vertices.len() - self.paths()
    }

    /// Paths the edges of the faces taken once are chained into.
    fn paths(&self) -> usize {
        self.path_start.len().saturating_sub(1)
    }

    /// Path `k`'s vertices.
    #[cfg(test)]
    fn path(&self, k: usize) -> &[DVec3] {
        &self.path_vertices[self.path_start[k] as usize..self.path_start[k + 1] as usize]
    }

    /// Meshlets taken whole for the tile (those that count).
    pub fn meshlets(&self) -> usize {
        self.meshlets.len()
    }
}

/// What [`prepare_union`] tests a tile's faces against: the box around its points (centre,
/// half-extents), their least distance from the light's plane, their receiver planes, and the
/// margins.
pub struct TileTests {
    ln: f64,
    centre: DVec3,
    half: DVec3,
    near: f64,
    planes: SmallVec<[Plane; 4]>,
    band: f64,
    ml: f64,
    face_tol: f64,
    scale: f64,
}

/// The distinct receiver planes of points `at` (a tile's one, or a cluster's points' own), in
/// their first points' order.
pub(crate) fn distinct_planes(at: &[(Plane, DVec3)]) -> SmallVec<[Plane; 4]> {
    let mut planes: SmallVec<[Plane; 4]> = SmallVec::new();
    for (p, _) in at {
        if !planes.iter().any(|q| q.n == p.n && q.d == p.d) {
            planes.push(*p);
        }
    }
    planes
}

/// The height above plane `p` (its units) below which a face may have a part in its
/// coplanar band at tolerance scale `scale`: twice the band and its margins. A face taken
/// once keeps its vertices above it on the light's plane ([`TileTests`]); `band_faces` and
/// `run_direct`'s packed meshlets use it on the receivers' planes.
pub(crate) fn band_top(p: &Plane, scale: f64) -> f64 {
    4.0 * (COPLANAR_REL_EPS * scale + PLANE_REL_EPS * scale) * p.n.length()
}

impl TileTests {
    /// The tests for points `at` (receiver planes and positions, world) and the light's plane;
    /// `None` without points or with one not strictly on the light's emitting side (nothing
    /// is taken once then).
    pub fn new(light_plane: &Plane, at: &[(Plane, DVec3)], scale: f64) -> Option<TileTests> {
        let ln = light_plane.n.length();
        let (mut blo, mut bhi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
        for (_, x) in at {
            blo = blo.min(*x);
            bhi = bhi.max(*x);
        }
        let near = at.iter().map(|(_, x)| light_plane.eval(*x)).fold(f64::INFINITY, f64::min) / ln;
        if at.is_empty() || !(near > 0.0) {
            return None;
        }
        let planes = distinct_planes(at);
        let band = COPLANAR_REL_EPS * scale;
        Some(TileTests {
            ln,
            centre: 0.5 * (blo + bhi),
            half: 0.5 * (bhi - blo),
            near,
            planes,
            band,
            ml: band_top(light_plane, scale),
            face_tol: 4.0 * PLANE_REL_EPS.max(ON_LINE_REL_EPS) * scale,
            scale,
        })
    }

    /// Whether heights `h` above the light's plane (its units) are all well off its band and
    /// well between every point and the light (at least a thousandth of the way).
    #[inline]
    fn between(&self, h: impl Iterator<Item = f64>) -> bool {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for h in h {
            lo = lo.min(h);
            hi = hi.max(h);
        }
        lo > self.ml && hi / self.ln < 0.999 * self.near
    }
}

/// A meshlet's multiples in a tile's union ([`meshlet_taken`]): one for all its faces (its
/// boundary counts it), or one per face (in [`Meshlets::faces`] order; the edges between
/// faces of different multiples count too).
#[derive(Clone, Debug, PartialEq)]
pub enum Multiple {
    Whole(i8),
    Faces(SmallVec<[i8; 32]>),
}

/// Whether meshlet `m` (of `meshlets`) is taken once for a tile by [`prepare_union`] as one
/// piece: `Some((multiples, culled))` when each of its faces would be taken once, with the
/// multiple the face-by-face tests give it (0 when skipped or culled, ±1 seen from the front
/// or from behind), and how many of its faces are culled; `cv` is the culling of its closed
/// component when the same at every point of the tile. Its vertices are tested as the faces'
/// would be (the same values bit for bit); the faces' sides against the tile's box, or else
/// against each of its points `at` (`TileTests::new`'s), with a slack for the planes'
/// rounding.
pub fn meshlet_taken(tt: &TileTests, at: &[(Plane, DVec3)], light_plane: &Plane, meshlets: &Meshlets, m: u32, cv: Option<bool>) -> Option<(Multiple, u64)> {
    let cv = cv?;
    if !meshlets.usable(m) || !(meshlets.min_area(m) > 4.0 * AREA_REL_EPS * tt.scale * tt.scale) {
        return None;
    }
    let verts = meshlets.vertices(m);
    if !tt.between(verts.iter().map(|v| light_plane.eval(*v))) {
        return None;
    }
    let (mut skipped, mut kept) = (true, true);
    for p in &tt.planes {
        let xband = tt.band * p.n.length();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in verts {
            let e = p.eval(*v);
            lo = lo.min(e);
            hi = hi.max(e);
        }
        skipped &= hi <= 0.5 * xband;
        kept &= lo > 2.0 * xband;
    }
    if skipped {
        return Some((Multiple::Whole(0), 0));
    }
    if !kept {
        return None;
    }
    let slack = 1e-12 * (tt.centre.abs().max_element() + tt.scale);
    // Front: +1; from behind: culled (0) or −1.
    let back = if cv { 0 } else { -1 };
    let mut c: SmallVec<[i8; 32]> = SmallVec::new();
    for p in meshlets.planes(m) {
        let (mid, spread) = (p.eval(tt.centre), p.n.abs().dot(tt.half) + tt.face_tol + slack);
        let front = if mid.abs() > spread {
            mid > 0.0
        } else {
            // Each point clear of the plane, on the first point's side.
            let side = |x: &DVec3| {
                let d = p.eval(*x);
                (d.abs() > tt.face_tol + slack).then_some(d > 0.0)
            };
            let first = side(&at[0].1)?;
            if !at[1..].iter().all(|(_, x)| side(x) == Some(first)) {
                return None;
            }
            first
        };
        c.push(if front { 1 } else { back });
    }
    let culled = if cv { c.iter().filter(|&&c| c == 0).count() as u64 } else { 0 };
    Some((if c.iter().all(|&k| k == c[0]) { Multiple::Whole(c[0]) } else { Multiple::Faces(c) }, culled))
}

/// Faces' multiples of their boundary for one tile, by scene triangle (a stamp per tile, so
/// that nothing is cleared between tiles).
#[derive(Default)]
pub struct FaceMarks {
    stamp: u32,
    marks: Vec<(u32, i8)>,
}

impl FaceMarks {
    pub(crate) fn next(&mut self) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.marks.iter_mut().for_each(|m| m.0 = 0);
            self.stamp = 1;
        }
    }

    pub(crate) fn set(&mut self, id: u32, c: i8) {
        let i = id as usize;
        if i >= self.marks.len() {
            self.marks.resize((i + 1).max(2 * self.marks.len()), (0, 0));
        }
        self.marks[i] = (self.stamp, c);
    }

    #[inline]
    pub(crate) fn get(&self, id: u32) -> Option<i8> {
        self.marks.get(id as usize).filter(|m| m.0 == self.stamp).map(|m| m.1)
    }
}

/// Prepare a tile for [`irradiance_union`]: `at` are its points' receiver planes and
/// positions (world), `occluders` and `closed` as for [`irradiance_union`]; `cull(c)` is the
/// culling of closed component `c` when it is the same at every point of the tile (`None`
/// when it differs: its faces are taken point by point); `neighbour(t, k)` the triangle across
/// edge `k` of scene triangle `t` and whether it runs the edge the same way
/// (`MeshTopology::neighbour`).
///
/// A face is taken once when its tests hold at every point of the tile, with margins far
/// above rounding. They are linear in the point (the sides of the face's plane and of the
/// light's), so they hold at the points when they hold on the box around them, which is tried
/// first; a face whose plane crosses the box is then tried point by point (on the dragon, 28%
/// fewer faces left to each point than by the box alone). Its projection is not clipped to the
/// rectangle (only the loops of what is left are, at each point), so a face taken once needs
/// only to lie well between every point and the light.
#[allow(clippy::too_many_arguments)]
pub fn prepare_union(
    light_plane: &Plane,
    at: &[(Plane, DVec3)],
    occluders: &[(u32, Vertices)],
    closed: &[Option<u32>],
    cull: impl Fn(u32) -> Option<bool>,
    neighbour: impl Fn(u32, usize) -> Option<(u32, bool)>,
    scale: f64,
    marks: &mut FaceMarks,
    whole: Option<WholeMeshlets>,
) -> UnionTile {
    let mut t = UnionTile::default();
    let Some(tt) = TileTests::new(light_plane, at, scale) else {
        t.dynamic.extend(0..occluders.len() as u32);
        return t;
    };
    let (centre, half, band, face_tol, planes) = (tt.centre, tt.half, tt.band, tt.face_tol, &tt.planes);
    marks.next();
    let mut fixed: Vec<u32> = Vec::new();
    for (i, (id, v)) in occluders.iter().enumerate() {
        let taken = (|| {
            let cv = closed.get(i).copied().flatten().and_then(&cull)?;
            let n = (v[1] - v[0]).cross(v[2] - v[0]);
            let nn = n.length();
            // Off the area threshold, well off the light's band, and well between every point
            // and the light (at least a thousandth of the way: no large projections).
            if !(nn > 4.0 * AREA_REL_EPS * scale * scale) || !tt.between(v.iter().map(|p| light_plane.eval(*p))) {
                return None;
            }
            // Wholly below (or within the coplanar band of) every point's plane: skipped at
            // each. Above it somewhere, or wholly below it well off its band, at every point:
            // kept (what is below x's plane projects below its horizon, outside its light
            // part: the point's own test skipping it or not makes no difference).
            let (mut skipped, mut kept) = (true, true);
            for p in planes {
                let xband = band * p.n.length();
                let e = [p.eval(v[0]), p.eval(v[1]), p.eval(v[2])];
                skipped &= e.iter().all(|&d| d <= 0.5 * xband);
                kept &= e.iter().any(|&d| d > 2.0 * xband) || e.iter().all(|&d| d < -2.0 * xband);
            }
            if skipped {
                return Some(0);
            }
            if !kept {
                return None;
            }
            // Seen from the same side from every point, never nearly edge-on: from the whole
            // box, or else from each point.
            let tol = face_tol * nn;
            let (mid, spread) = (n.dot(centre - v[0]), n.abs().dot(half) + tol);
            let front = if mid.abs() > spread {
                mid > 0.0
            } else {
                // One pass: every point clear of the plane, on the first point's side.
                let side = |x: &DVec3| {
                    let d = n.dot(*x - v[0]);
                    (d.abs() > tol).then_some(d > 0.0)
                };
                let first = side(&at[0].1)?;
                if !at[1..].iter().all(|(_, x)| side(x) == Some(first)) {
                    return None;
                }
                first
            };
            if !front && cv {
                t.culled += 1;
                return Some(0);
            }
            // Seen from the front, its projection is positive in the scene's winding (the
            // projection keeps the orientation seen from the point, and the frame's normal
            // faces the point); from behind, negative.
            Some(if front { 1 } else { -1 })
        })();
        match taken {
            None => t.dynamic.push(i as u32),
            Some(c) => {
                t.fixed += 1;
                if c != 0 {
                    marks.set(*id, c);
                    fixed.push(i as u32);
                }
            }
        }
    }
    // The meshlets taken whole: marked by meshlet when one multiple is all their faces',
    // else their faces marked one by one (those that count).
    let mut mixed: Vec<(u32, &[i8])> = Vec::new();
    let whole = whole.map(|w| {
        w.marks.next();
        t.culled += w.culled;
        for (m, c) in w.taken {
            let faces = w.meshlets.faces(*m);
            t.fixed += faces.len() as u64;
            match c {
                Multiple::Whole(0) => {}
                Multiple::Whole(c) => {
                    w.marks.set(*m, *c);
                    t.meshlets.push(*m);
                }
                Multiple::Faces(c) => {
                    for (&f, &c) in faces.iter().zip(c) {
                        if c != 0 {
                            marks.set(f, c);
                        }
                    }
                    mixed.push((*m, c));
                }
            }
        }
        (w.meshlets, &*w.marks)
    });
    // The multiple of the face across an edge, in the edge's direction, and whether it is a
    // face taken once (else a meshlet taken whole).
    let across = |g: u32, same: bool| {
        let sign = |c: i8| if same { c as i32 } else { -(c as i32) };
        marks.get(g).map(|c| (true, sign(c))).or_else(|| whole.and_then(|(ml, wm)| wm.get(ml.of(g))).map(|c| (false, sign(c))))
    };
    for &i in &fixed {
        let (id, v) = &occluders[i as usize];
        let c = marks.get(*id).expect("marked") as i32;
        for k in 0..3 {
            let m = match neighbour(*id, k).and_then(|(g, same)| across(g, same).map(|a| (g, a))) {
                // Summed once, from the lower id (a face always sums its edges to meshlets).
                Some((g, (true, _))) if g < *id => continue,
                Some((_, (_, cg))) => c + cg,
                None => c,
            };
            if m != 0 {
                t.edges.push((v[k], v[(k + 1) % 3], m));
            }
        }
    }
    if let Some((ml, wm)) = whole {
        for &m in &t.meshlets {
            let c = wm.get(m).expect("marked") as i32;
            let vs = ml.vertices(m);
            for e in ml.boundary(m) {
                let n = match (e.across != linespace_geom::topology::NONE).then(|| across(e.across, e.same)).flatten() {
                    // A face taken once sums it; between two meshlets, the lower id.
                    Some((true, _)) => continue,
                    Some((false, _)) if ml.of(e.across) < m => continue,
                    Some((false, cg)) => c + cg,
                    None => c,
                };
                if n != 0 {
                    t.edges.push((vs[e.a as usize], vs[e.b as usize], n));
                }
            }
        }
        // Faces of different multiples: their boundary edges as faces taken once sum theirs,
        // and the edges between them with the difference of their multiples.
        for &(m, c) in &mixed {
            let (vs, faces) = (ml.vertices(m), ml.faces(m));
            for e in ml.boundary(m) {
                let cf = c[e.face as usize] as i32;
                if cf == 0 {
                    continue;
                }
                let n = match (e.across != linespace_geom::topology::NONE).then(|| across(e.across, e.same)).flatten() {
                    Some((true, _)) if e.across < faces[e.face as usize] => continue,
                    Some((_, cg)) => cf + cg,
                    None => cf,
                };
                if n != 0 {
                    t.edges.push((vs[e.a as usize], vs[e.b as usize], n));
                }
            }
            for e in ml.inner(m) {
                let n = c[e.f as usize] as i32 - c[e.g as usize] as i32;
                if n != 0 {
                    t.edges.push((vs[e.a as usize], vs[e.b as usize], n));
                }
            }
            t.meshlets.push(m);
        }
    }
    chain_fixed(&mut t, occluders);
    t
}

/// Chain the edges of multiplicity one among `t.edges` into paths through the vertices where
/// nothing else meets (beyond the thesis): each point projects a path's vertices once and
/// chains it as one edge, where it projected, hashed, sorted and chained each edge (two
/// ends each). A path ends at a *junction*, a vertex of a face taken at each point (its edges
/// may cancel one of the path's there), of an edge of another multiplicity, or where the
/// edges in and out are not one each; a cycle with no junction is a closed path. Edges from
/// a junction to a junction stay edges. Deterministic: the paths start in the edges' order.
fn chain_fixed(t: &mut UnionTile, occluders: &[(u32, Vertices)]) {
    use crate::ao_direct::Key3;
    type Map<V> = KeyMap<Key3, V>;
    let key3 = |p: DVec3| crate::ao_direct::key3(p.to_array());
    let n = t.edges.len();
    if n == 0 {
        return;
    }
    // The directed edges of multiplicity one, their ends' keys, and at each vertex the edges
    // in and out (and the one out), the other edges' vertices marked as junctions.
    let mut deg: Map<(u32, u32, u32)> = Map::default();
    deg.reserve(n);
    let dir = |&(a, b, m): &(DVec3, DVec3, i32)| if m > 0 { (a, b) } else { (b, a) };
    for (j, e) in t.edges.iter().enumerate() {
        let (a, b) = dir(e);
        let big = e.2.abs() != 1;
        let da = deg.entry(key3(a)).or_insert((0, 0, u32::MAX));
        da.1 += if big { 2 } else { 1 };
        da.2 = j as u32;
        let db = deg.entry(key3(b)).or_insert((0, 0, u32::MAX));
        db.0 += if big { 2 } else { 1 };
    }
    for &i in &t.dynamic {
        for p in occluders[i as usize].1.iter() {
            if let Some(d) = deg.get_mut(&key3(*p)) {
                d.0 += 2;
            }
        }
    }
    let junction = |d: &(u32, u32, u32)| d.0 != 1 || d.1 != 1;
    let mut taken = vec![false; n];
    let mut plain = vec![false; n];
    let (mut verts, mut start) = (Vec::new(), vec![0u32]);
    // From each junction, then around what is left (cycles).
    for pass in 0..2 {
        for j in 0..n {
            if taken[j] || t.edges[j].2.abs() != 1 {
                continue;
            }
            let (a, b) = dir(&t.edges[j]);
            if pass == 0 && !junction(&deg[&key3(a)]) {
                continue;
            }
            taken[j] = true;
            let first = verts.len();
            verts.push(a);
            let mut cur = b;
            loop {
                verts.push(cur);
                if cur == a && pass == 1 {
                    break;
                }
                let d = deg[&key3(cur)];
                if junction(&d) || taken[d.2 as usize] {
                    break;
                }
                taken[d.2 as usize] = true;
                cur = dir(&t.edges[d.2 as usize]).1;
            }
            if verts.len() - first == 2 {
                // One edge: it stays an edge (it may cancel one of a face's).
                verts.truncate(first);
                plain[j] = true;
            } else {
                start.push(verts.len() as u32);
            }
        }
    }
    let mut j = 0;
    t.edges.retain(|e| {
        j += 1;
        e.2.abs() != 1 || plain[j - 1]
    });
    if start.len() > 1 {
        t.path_vertices = verts;
        t.path_start = start;
    }
}

/// The meshlets a tile takes whole for [`prepare_union`]: their multiples ([`meshlet_taken`]),
/// the faces culled among them (for the count), and a table to mark them in.
pub struct WholeMeshlets<'a> {
    pub meshlets: &'a Meshlets,
    pub taken: &'a [(u32, Multiple)],
    pub culled: u64,
    pub marks: &'a mut FaceMarks,
}

/// Add `n` times the edge from `a` to `b` to the sum (an edge and its reverse cancel; cancelled
/// edges leave the map, which holds only the edges still open).
#[inline]
pub(crate) fn add_edge(edges: &mut KeyMap<EdgeKey, i32>, a: [f64; 2], b: [f64; 2], n: i32) {
    let (ka, kb) = (key(a), key(b));
    if ka == kb {
        return;
    }
    // One entry per undirected edge: its multiplicity from the smaller end to the larger.
    let (k, n) = if ka < kb { (EdgeKey(ka, kb), n) } else { (EdgeKey(kb, ka), -n) };
    match edges.entry(k) {
        std::collections::hash_map::Entry::Occupied(mut o) => {
            *o.get_mut() += n;
            if *o.get() == 0 {
                o.remove();
            }
        }
        std::collections::hash_map::Entry::Vacant(v) => {
            v.insert(n);
        }
    }
}

/// [`irradiance`] by the boundary of the occluded part (beyond the thesis): the light part,
/// minus the union of the occluders' central projections onto the light's plane, integrated
/// by Lambert's formula over what is left.
///
/// Each occluder is clipped as [`irradiance`] clips it (the same skips: back faces of closed
/// surfaces, planes through x, the coplanar bands), then to the pyramid from x over a
/// rectangle around the light, and projected from x onto the light's plane, oriented
/// positively. The number of projections covering a point of the light is the winding number
/// of the sum of their boundaries, so the occluded part is where that sum winds non-zero;
/// an edge shared by two projections (two faces of a mesh seen from the same side, whatever
/// the file's winding) appears once each way and cancels, so what remains is the silhouette
/// from x, the boundary edges and the clipping's edges. The 2D difference is
/// [`crate::boolean`]'s, on an integer grid over the rectangle (a few ulps of the
/// coordinates, far below the tolerances).
///
/// With `prep` ([`prepare_union`] for the tile x belongs to), the faces it takes once add
/// their edges left, and only the others are taken one by one (same sum of boundaries).
#[allow(clippy::too_many_arguments)]
pub fn irradiance_union(
    light: &Polygon,
    light_plane: &Plane,
    xplane: &Plane,
    x: DVec3,
    occluders: &[(u32, Vertices)],
    closed: &[Option<u32>],
    cull: impl Fn(u32) -> bool,
    scale: f64,
    prep: Option<&UnionTile>,
    s: &mut UnionScratch,
) -> f64 {
    let Some((lp, xp, part)) = at_point(light, light_plane, xplane, x, scale) else { return 0.0 };
    let f = Frame::new(&light.translated(-x), &lp);
    let (lo, hi, m) = (f.lo, f.hi, f.m);
    let lv: Vec<[f64; 2]> = part.v.iter().map(|q| f.to2(*q)).collect();
    let band = COPLANAR_REL_EPS * scale;
    let xband = band * xp.n.length();
    let band_l = linespace_geom::tolerance::band_plane;
    let mut hv: Tagged = SmallVec::new();
    let mut tmp: Tagged = SmallVec::new();

    let ml = 2.0 * (band + PLANE_REL_EPS * scale) * lp.n.length();
    s.edges.clear();
    s.path_pts.clear();
    s.path_out.clear();
    s.path_closed.clear();
    // The faces taken once for the tile: their edges left, and their paths, each projected
    // vertex by vertex and chained as one edge (a path that ends where it starts is a loop).
    if let Some(t) = prep {
        for &(a, b, n) in &t.edges {
            add_edge(&mut s.edges, f.point(&f.hom(a - x)), f.point(&f.hom(b - x)), n);
        }
        s.path_pts.extend(t.path_vertices.iter().map(|v| f.point(&f.hom(*v - x))));
        for k in 0..t.paths() {
            let (a, b) = (key(s.path_pts[t.path_start[k] as usize]), key(s.path_pts[t.path_start[k + 1] as usize - 1]));
            if a == b {
                s.path_closed.push(k as u32);
            } else {
                s.path_out.push((a, b, k as u32 + 1));
            }
        }
        s.culled += t.culled;
    }
    let mut ring: Vec<[f64; 2]> = Vec::new();
    let mut every = 0..occluders.len() as u32;
    let mut dynamic = prep.map(|t| t.dynamic.iter().copied());
    let list: &mut dyn Iterator<Item = u32> = match &mut dynamic {
        Some(d) => d,
        None => &mut every,
    };
    for i in list {
        let i = i as usize;
        let v = &occluders[i].1;
        let o3 = Polygon { v: v.iter().map(|p| *p - x).collect() };
        hv.clear();
        hv.extend(o3.v.iter().map(|p| (f.hom(*p), 0u8)));
        // Wholly outside one side of the pyramid: hides nothing.
        if f.outside(hv.iter().map(|h| &h.0)) {
            continue;
        }
        // Wholly below x's plane or within its coplanar band: part of that plane, as the
        // trees take it. (Parts below it need no clipping: they project below the horizon,
        // outside the light part.)
        if o3.v.iter().all(|p| xp.eval(*p) <= xband) {
            continue;
        }
        if closed.get(i).copied().flatten().is_some_and(|c| seen_from_behind(&o3, scale) && cull(c)) {
            s.culled += 1;
            continue;
        }
        let mut av = o3.area_vector();
        let poly = if o3.v.iter().all(|p| lp.eval(*p) > ml) {
            o3
        } else {
            // The light's side of its plane, with its coplanar band (as `clip_occluder`).
            let Some(c) = o3.clip_above(&band_l(&lp, av, band), scale) else { continue };
            if c.v.iter().all(|p| lp.eval(*p) <= band * lp.n.length()) {
                continue;
            }
            hv.clear();
            hv.extend(c.v.iter().map(|p| (f.hom(*p), 0u8)));
            av = c.area_vector();
            c
        };
        if !(av.length() > AREA_REL_EPS * scale * scale) || through_x(&poly, av, scale) {
            continue;
        }
        if !clip_to_window(&mut hv, &mut tmp, lo, hi) {
            continue;
        }
        ring.clear();
        ring.extend(hv.iter().map(|(h, tag)| window_point(lo, hi, f.point(h), *tag)));
        if !orient_positively(&mut ring) {
            continue;
        }
        let k = ring.len();
        for j in 0..k {
            add_edge(&mut s.edges, ring[j], ring[(j + 1) % k], 1);
        }
    }
    // The edges left, chained into closed loops (every point has as many edges in as out).
    let total = outgoing(s) + s.path_closed.len() as u32;
    let lambert_of = |rings: &mut dyn Iterator<Item = &[[f64; 2]]>| {
        let mut sum = DVec3::ZERO;
        for r in rings {
            let k = r.len();
            if k < 3 {
                continue;
            }
            let to3 = |p: [f64; 2]| (f.o + f.u * p[0] + f.w * p[1]).normalize();
            let mut prev = to3(r[k - 1]);
            for p in r {
                let cur = to3(*p);
                sum += linespace_geom::lambert::edge_term(prev, cur);
                prev = cur;
            }
        }
        0.5 * xplane.n.dot(sum).abs()
    };
    if total == 0 {
        return lambert_of(&mut std::iter::once(&lv[..]));
    }
    let starts = prep.map_or(&[][..], |t| &t.path_start[..]);
    chain_loops(s, lo, hi, starts);
    for &k in &s.path_closed {
        s.ring.clear();
        s.ring.extend_from_slice(&s.path_pts[starts[k as usize] as usize..starts[k as usize + 1] as usize - 1]);
        clip_to_rect(&mut s.ring, &mut s.clip, lo, hi);
        if s.ring.len() >= 3 {
            s.loops.push(std::mem::take(&mut s.ring));
        }
    }
    let rect = [lo[0] - 4.0 * m, lo[1] - 4.0 * m, hi[0] + 4.0 * m, hi[1] + 4.0 * m];
    s.boolean.nonzero(rect, Some(&lv), &s.loops);
    lambert_of(&mut s.boolean.contours.iter().map(|c| &c[..]))
}

/// Vertices in homogeneous coordinates of a projection, each tagged with the sides of the
/// window it was put on by clipping (bit k: side k of [`window_side`]).
pub(crate) type Tagged = SmallVec<[([f64; 3], u8); 16]>;

/// The sides of the window `lo..hi` as functions of homogeneous coordinates (X, Y, W),
/// inside where positive (with W > 0: the pyramid from the origin over the window).
#[inline]
pub(crate) fn window_side(lo: [f64; 2], hi: [f64; 2], k: usize, h: &[f64; 3]) -> f64 {
    match k {
        0 => h[0] - lo[0] * h[2],
        1 => hi[0] * h[2] - h[0],
        2 => h[1] - lo[1] * h[2],
        _ => hi[1] * h[2] - h[1],
    }
}

/// The closed polyline `hv` clipped to the pyramid over the window `lo..hi`
/// (Sutherland–Hodgman in homogeneous coordinates, linear in the points), the new vertices
/// tagged with the side they lie on; `tmp` a scratch buffer. `false` when nothing is left.
pub(crate) fn clip_to_window(hv: &mut Tagged, tmp: &mut Tagged, lo: [f64; 2], hi: [f64; 2]) -> bool {
    for k in 0..4 {
        if hv.iter().all(|h| window_side(lo, hi, k, &h.0) >= 0.0) {
            continue;
        }
        tmp.clear();
        let n = hv.len();
        for j in 0..n {
            let (a, b) = (hv[j], hv[(j + 1) % n]);
            let (fa, fb) = (window_side(lo, hi, k, &a.0), window_side(lo, hi, k, &b.0));
            if fa >= 0.0 {
                tmp.push(a);
            }
            if (fa >= 0.0) != (fb >= 0.0) {
                let t = fa / (fa - fb);
                let q = [a.0[0] + t * (b.0[0] - a.0[0]), a.0[1] + t * (b.0[1] - a.0[1]), a.0[2] + t * (b.0[2] - a.0[2])];
                tmp.push((q, (a.1 & b.1) | (1 << k)));
            }
        }
        std::mem::swap(hv, tmp);
        if hv.len() < 3 {
            return false;
        }
    }
    true
}

/// A projected vertex `p` put exactly on the window's sides its tag names.
#[inline]
pub(crate) fn window_point(lo: [f64; 2], hi: [f64; 2], p: [f64; 2], tag: u8) -> [f64; 2] {
    let a = if tag & 1 != 0 { lo[0] } else if tag & 2 != 0 { hi[0] } else { p[0] };
    let b = if tag & 4 != 0 { lo[1] } else if tag & 8 != 0 { hi[1] } else { p[1] };
    [a, b]
}

/// The ring reversed if need be to wind positively; `false` when it has no signed area.
pub(crate) fn orient_positively(ring: &mut [[f64; 2]]) -> bool {
    let k = ring.len();
    let area: f64 = (0..k).map(|j| {
        let (a, b) = (ring[j], ring[(j + 1) % k]);
        a[0] * b[1] - a[1] * b[0]
    }).sum();
    if area < 0.0 {
        ring.reverse();
    }
    area != 0.0
}

/// The edges of `s.out` chained into closed loops (every point has as many edges in as out),
/// each clipped to the rectangle `lo..hi`, into `s.loops`. The faces a tile takes once are not
/// clipped before: Sutherland–Hodgman keeps the winding number inside a convex window,
/// whatever the loop. Where a point has several edges out, which loops they form does not
/// change their sum, but it changes the boolean's input: taken in the sorted order of
/// [`outgoing`], the loops are the same whatever the history of the thread's edge map (its
/// capacity sets its iteration order), so a point's value is the same bit for bit on any
/// number of threads (Clipper2's output follows its input's order; `i_overlay` sorts).
pub(crate) fn chain_loops(s: &mut UnionScratch, lo: [f64; 2], hi: [f64; 2], paths: &[u32]) {
    s.loops.clear();
    s.taken.clear();
    s.taken.resize(s.out.len(), false);
    // Each start's first edge by a hash (a binary search per step was a tenth of the dragon's
    // run); the map only looks up, so the order stays the sorted one.
    s.starts.clear();
    for (i, e) in s.out.iter().enumerate() {
        if i == 0 || s.out[i - 1].0 != e.0 {
            s.starts.insert(e.0, i as u32);
        }
    }
    // An edge out of `k` not yet taken, taken: its end and path.
    let take = |out: &[(Key, Key, u32)], taken: &mut [bool], starts: &mut KeyMap<Key, u32>, k: Key| -> Option<(Key, u32)> {
        let c = starts.get_mut(&k)?;
        let mut j = *c as usize;
        while j < out.len() && out[j].0 == k && taken[j] {
            j += 1;
        }
        *c = j as u32;
        if j < out.len() && out[j].0 == k {
            taken[j] = true;
            Some((out[j].1, out[j].2))
        } else {
            None
        }
    };
    // A path's vertices between its ends.
    let inner = |p: u32| -> std::ops::Range<usize> {
        match p {
            0 => 0..0,
            p => paths[p as usize - 1] as usize + 1..paths[p as usize] as usize - 1,
        }
    };
    for i in 0..s.out.len() {
        if s.taken[i] {
            continue;
        }
        s.taken[i] = true;
        let (st, first, p) = s.out[i];
        s.ring.clear();
        s.ring.push(point_of(st));
        s.ring.extend_from_slice(&s.path_pts[inner(p)]);
        let mut cur = first;
        while cur != st {
            s.ring.push(point_of(cur));
            match take(&s.out, &mut s.taken, &mut s.starts, cur) {
                Some((next, p)) => {
                    s.ring.extend_from_slice(&s.path_pts[inner(p)]);
                    cur = next
                }
                None => break,
            }
        }
        clip_to_rect(&mut s.ring, &mut s.clip, lo, hi);
        if s.ring.len() >= 3 {
            s.loops.push(std::mem::take(&mut s.ring));
        }
    }
}

/// The edges of `s.edges` with a non-zero multiplicity into `s.out`, directed (an edge of
/// multiplicity −n as its reverse), each as many times as its multiplicity, sorted; returns
/// the sum of the multiplicities.
pub(crate) fn outgoing(s: &mut UnionScratch) -> u32 {
    s.out.clear();
    let mut total = s.path_out.len() as u32;
    s.out.extend_from_slice(&s.path_out);
    for (&EdgeKey(ka, kb), &n) in &s.edges {
        let e = if n > 0 { (ka, kb, 0) } else { (kb, ka, 0) };
        s.out.extend(std::iter::repeat_n(e, n.unsigned_abs() as usize));
        total += n.unsigned_abs();
    }
    s.out.sort_unstable();
    total
}

/// Clip the closed loop `r` to the rectangle `lo..hi` (Sutherland–Hodgman; new vertices put on
/// its sides exactly), `tmp` a scratch buffer. The winding number of what is left is the loop's
/// at every point inside the rectangle (a non-convex loop may leave edges along its sides that
/// go both ways).
fn clip_to_rect(r: &mut Vec<[f64; 2]>, tmp: &mut Vec<[f64; 2]>, lo: [f64; 2], hi: [f64; 2]) {
    for k in 0..4 {
        let (axis, bound, sign) = match k {
            0 => (0, lo[0], 1.0),
            1 => (0, hi[0], -1.0),
            2 => (1, lo[1], 1.0),
            _ => (1, hi[1], -1.0),
        };
        let side = |p: &[f64; 2]| sign * (p[axis] - bound);
        if r.iter().all(|p| side(p) >= 0.0) {
            continue;
        }
        tmp.clear();
        let n = r.len();
        for j in 0..n {
            let (a, b) = (r[j], r[(j + 1) % n]);
            let (fa, fb) = (side(&a), side(&b));
            if fa >= 0.0 {
                tmp.push(a);
            }
            if (fa >= 0.0) != (fb >= 0.0) {
                let t = fa / (fa - fb);
                let mut q = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                q[axis] = bound;
                let o = 1 - axis;
                q[o] = q[o].clamp(a[o].min(b[o]), a[o].max(b[o]));
                tmp.push(q);
            }
        }
        std::mem::swap(r, tmp);
        if r.len() < 3 {
            r.clear();
            return;
        }
    }
}

/// One edge out of `k` (its end), taken out of a map of edges by their start (each end with
/// its multiplicity).
pub(crate) fn pop_edge<K: std::hash::Hash + Eq, E: Copy, S: std::hash::BuildHasher>(out: &mut std::collections::HashMap<K, SmallVec<[(E, u32); 2]>, S>, k: K) -> Option<E> {
    let list = out.get_mut(&k)?;
    let last = list.last_mut()?;
    let end = last.0;
    last.1 -= 1;
    if last.1 == 0 {
        list.pop();
    }
    Some(end)
}

/// The point of a key (keys are its coordinates' exact bits).
#[inline]
fn point_of(k: Key) -> [f64; 2] {
    [f64::from_bits(k.0[0]), f64::from_bits(k.0[1])]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{sphere, Lcg};
    use linespace_visibility::occlusion::OcclusionTree;

    fn light() -> Polygon {
        // 2 × 1 at y = 3, emitting down.
        Polygon::from_slice(&[DVec3::new(-1.0, 3.0, -0.5), DVec3::new(1.0, 3.0, -0.5), DVec3::new(1.0, 3.0, 0.5), DVec3::new(-1.0, 3.0, 0.5)])
    }

    /// The direct answer and the tree's at `x` on the floor y = 0, for triangles `occ`.
    fn both(occ: &[[DVec3; 3]], x: DVec3) -> (f64, f64, f64) {
        let l = light();
        let receiver = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
        let lp = Plane::from_point_normal(l.v[0], l.area_vector().normalize());
        let scale = 8.0;
        let ids: Vec<(u32, [DVec3; 3])> = occ.iter().copied().enumerate().map(|(i, t)| (i as u32, t)).collect();
        let mut tree = OcclusionTree::new(&l, receiver, scale, ids.iter().copied(), 1);
        let mut free = OcclusionTree::new(&l, receiver, scale, std::iter::empty::<(u32, [DVec3; 3])>(), 0);
        let v: Vec<(u32, Vertices)> = ids.iter().map(|(i, t)| (*i, Vertices::from_slice(t))).collect();
        let d = irradiance(&l, &lp, &receiver, x, &v, &[], |_| false, scale, &mut Scratch::default());
        let du = irradiance_union(&l, &lp, &receiver, x, &v, &[], |_| false, scale, None, &mut UnionScratch::default());
        let e0 = free.irradiance_factor(x, DVec3::Y);
        assert!((d - du).abs() <= 1e-9 * e0, "at {x}: cones {d}, union {du} (unoccluded {e0})");
        (d, tree.irradiance_factor(x, DVec3::Y), free.irradiance_factor(x, DVec3::Y))
    }

    #[test]
    fn agrees_with_the_tree_on_random_overlapping_triangles() {
        let mut r = Lcg(7);
        let mut partial = 0;
        for case in 0..60 {
            let n = 1 + case % 40;
            let occ: Vec<[DVec3; 3]> = (0..n)
                .map(|_| {
                    let c = r.v(DVec3::new(-1.5, 0.2, -1.0), DVec3::new(1.5, 2.8, 1.0));
                    let s = 0.1 + 0.6 * r.f();
                    [c + r.v(DVec3::splat(-s), DVec3::splat(s)), c + r.v(DVec3::splat(-s), DVec3::splat(s)), c + r.v(DVec3::splat(-s), DVec3::splat(s))]
                })
                .collect();
            for _ in 0..5 {
                let x = DVec3::new(2.0 * r.f() - 1.0, 0.0, 2.0 * r.f() - 1.0);
                let (d, t, e0) = both(&occ, x);
                assert!((d - t).abs() <= 1e-9 * e0, "case {case} at {x}: direct {d}, tree {t} (unoccluded {e0})");
                partial += (t > 1e-3 * e0 && t < 0.999 * e0) as usize;
            }
        }
        assert!(partial > 100, "the cases must be penumbrae mostly ({partial} of 300)");
    }

    #[test]
    fn agrees_where_occluders_touch_cross_or_pass_the_point() {
        let x = DVec3::new(0.1, 0.0, 0.05);
        let cases: Vec<Vec<[DVec3; 3]>> = vec![
            // A wall standing on the floor through x (in a plane through x: hides nothing).
            vec![[DVec3::new(0.1, 0.0, -1.0), DVec3::new(0.1, 0.0, 1.0), DVec3::new(0.1, 2.0, 0.0)]],
            // A wall whose base passes x a little off, leaning over it.
            vec![[DVec3::new(0.15, 0.0, -1.0), DVec3::new(0.15, 0.0, 1.0), DVec3::new(-0.3, 2.0, 0.0)]],
            // A triangle crossing the floor under x's light.
            vec![[DVec3::new(-0.5, -0.5, -0.5), DVec3::new(0.6, 1.0, -0.4), DVec3::new(0.0, 1.2, 0.6)]],
            // Beyond the light's plane and below the floor: nothing.
            vec![[DVec3::new(-1.0, 3.5, -1.0), DVec3::new(1.0, 3.5, -1.0), DVec3::new(0.0, 3.5, 1.0)], [DVec3::new(-1.0, -0.5, -1.0), DVec3::new(1.0, -0.5, -1.0), DVec3::new(0.0, -0.5, 1.0)]],
            // Above the floor but on the far side of x from the light (x's plane up to y = 0.3).
            vec![[DVec3::new(3.0, 0.2, -1.0), DVec3::new(4.0, 0.3, 1.0), DVec3::new(5.0, 0.1, 0.0)]],
            // Two triangles sharing an edge over x (a fold), and a sliver along the shared edge.
            vec![
                [DVec3::new(-0.5, 1.0, -0.5), DVec3::new(0.5, 1.0, -0.5), DVec3::new(0.0, 1.5, 0.5)],
                [DVec3::new(0.5, 1.0, -0.5), DVec3::new(-0.5, 1.0, -0.5), DVec3::new(0.0, 0.8, -1.2)],
                [DVec3::new(-0.5, 1.0, -0.5), DVec3::new(0.5, 1.0, -0.5), DVec3::new(0.0, 1.0 + 1e-9, -0.5)],
            ],
            // A light-sized sheet in the light's plane band (coplanar with it: no occluder).
            vec![[DVec3::new(-1.0, 3.0 - 1e-13, -0.5), DVec3::new(1.0, 3.0 - 1e-13, -0.5), DVec3::new(0.0, 3.0 - 1e-13, 0.5)]],
        ];
        for (k, occ) in cases.iter().enumerate() {
            let (d, t, e0) = both(occ, x);
            assert!((d - t).abs() <= 1e-9 * e0, "case {k}: direct {d}, tree {t} (unoccluded {e0})");
        }
        // The wall through x hides nothing; the leaning wall hides part; the sheet in the
        // light's band nothing.
        let (d0, _, e0) = both(&cases[0], x);
        assert!((d0 - e0).abs() <= 1e-12 * e0);
        let (d1, _, _) = both(&cases[1], x);
        assert!(d1 < 0.9 * e0 && d1 > 0.05 * e0, "{d1} of {e0}");
        let (d6, _, _) = both(&cases[6], x);
        assert!((d6 - e0).abs() <= 1e-12 * e0);
    }

    #[test]
    fn a_prepared_tile_agrees_with_each_point_and_the_cones() {
        use linespace_geom::topology::MeshTopology;
        // A closed sphere of 2,048 faces resting on the floor (its lowest vertex on it), a
        // second one crossing it, and an open sheet over both (taken point by point).
        let mut tris = sphere(DVec3::new(0.0, 0.6, 0.0), 0.6, 4);
        let s1 = tris.len();
        tris.extend(sphere(DVec3::new(0.5, 0.9, 0.2), 0.35, 3));
        tris.push([DVec3::new(-0.9, 1.9, -0.2), DVec3::new(-0.3, 1.8, -0.1), DVec3::new(-0.6, 2.0, 0.4)]);
        let topo = MeshTopology::build(&tris, |t| (t[1] - t[0]).cross(t[2] - t[0]).length() > 0.0);
        let l = light();
        let lp = Plane::from_point_normal(l.v[0], l.area_vector().normalize());
        let floor = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
        let scale = 8.0;
        let occ: Vec<(u32, Vertices)> = tris.iter().enumerate().map(|(i, t)| (i as u32, Vertices::from_slice(t))).collect();
        let closed: Vec<Option<u32>> = (0..tris.len() as u32).map(|i| topo.closed_component(i)).collect();
        assert!(closed[0].is_some() && closed[s1].is_some() && closed[tris.len() - 1].is_none());
        let outside = |c: u32, x: DVec3| {
            let b = topo.closed_box(c);
            (0..3).any(|i| x[i] <= b[0][i] || x[i] >= b[1][i])
        };
        let mut r = Lcg(11);
        // Tiles: small patches on the floor in the umbra, the penumbra and at the contact;
        // a wide one; points on the first sphere (its own surface: not skipped).
        let mut tiles: Vec<Vec<(Plane, DVec3, Option<u32>)>> = Vec::new();
        for (c, w) in [(DVec3::new(0.1, 0.0, 0.05), 0.05), (DVec3::new(0.7, 0.0, -0.4), 0.1), (DVec3::new(0.0, 0.0, 0.0), 0.02), (DVec3::new(-0.3, 0.0, 0.5), 1.2)] {
            let mut t: Vec<(Plane, DVec3, Option<u32>)> = (0..12).map(|_| (floor, c + DVec3::new(w * (r.f() - 0.5), 0.0, w * (r.f() - 0.5)), None)).collect();
            if c == DVec3::ZERO {
                t.push((floor, DVec3::ZERO, None));
            }
            tiles.push(t);
        }
        // Faces of the first sphere facing up inside the second's box (there the second is
        // not culled: its back faces count, wound the other way).
        let inside2 = (0..s1).filter(|&k| {
            let v = tris[k];
            let g = (v[0] + v[1] + v[2]) / 3.0;
            (v[1] - v[0]).cross(v[2] - v[0]).normalize().y > 0.3 && !outside(closed[s1].unwrap(), g) && (g - DVec3::new(0.5, 0.9, 0.2)).length() > 0.4
        });
        let picks: Vec<usize> = [37usize, 900, 1500, 2000].into_iter().chain(inside2.step_by(5).take(4)).collect();
        assert!(picks.len() == 8, "faces inside the second sphere's box");
        for k in picks {
            let v = tris[k];
            let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
            let p = Plane::from_point_normal(v[0], n);
            tiles.push([v[0], 0.5 * (v[0] + v[1]), (v[0] + v[1] + v[2]) / 3.0].into_iter().map(|x| (p, x, closed[k])).collect());
        }
        let mut us = UnionScratch::default();
        let mut marks = FaceMarks::default();
        let mut fixed = 0;
        // Each tile with back faces culled where the rules allow, and with none culled (back
        // faces then count, wound the other way).
        for (tile, culling) in tiles.iter().flat_map(|t| [(t, true), (t, false)]) {
            let at: Vec<(Plane, DVec3)> = tile.iter().map(|(p, x, _)| (*p, *x)).collect();
            let culls = |c: u32, k: usize| culling && Some(c) != tile[k].2 && outside(c, tile[k].1);
            let same = |c: u32| {
                let v = culls(c, 0);
                (1..tile.len()).all(|k| culls(c, k) == v).then_some(v)
            };
            let prep = prepare_union(&lp, &at, &occ, &closed, same, |i, e| topo.neighbour(i, e), scale, &mut marks, None);
            fixed += prep.fixed();
            for (k, (p, x, _)) in tile.iter().enumerate() {
                let cull = |c: u32| culls(c, k);
                let e0 = irradiance(&l, &lp, p, *x, &[], &[], |_| false, scale, &mut Scratch::default());
                let with = irradiance_union(&l, &lp, p, *x, &occ, &closed, cull, scale, Some(&prep), &mut us);
                let without = irradiance_union(&l, &lp, p, *x, &occ, &closed, cull, scale, None, &mut us);
                let cones = irradiance(&l, &lp, p, *x, &occ, &closed, cull, scale, &mut Scratch::default());
                assert!((with - without).abs() <= 1e-9 * e0 && (with - cones).abs() <= 1e-9 * e0, "at {x}: prepared {with}, each point {without}, cones {cones} (unoccluded {e0})");
            }
        }
        // Most faces taken once for their tile.
        assert!(fixed as usize > tiles.len() * tris.len(), "{fixed} faces taken once");
    }

    /// Meshlets taken whole for a tile ([`meshlet_taken`], [`prepare_union`] with
    /// [`WholeMeshlets`]) give the same edges with the same multiples as their faces taken one
    /// by one, exactly: bumpy closed spheres (meshlets seen from one side, straddling the
    /// silhouette with back faces culled or counted, next to faces taken one by one and to
    /// other meshlets), tiles on the floor small and wide, and on a sphere.
    #[test]
    fn meshlets_taken_whole_give_the_faces_edges() {
        use linespace_geom::bvh::SceneBvh;
        let bump = |c: DVec3, r: f64, levels: u32, a: f64| -> Vec<[DVec3; 3]> {
            sphere(DVec3::ZERO, 1.0, levels).into_iter().map(|t| t.map(|p| c + p * r * (1.0 + a * (9.0 * p.x).sin() * (7.0 * p.y).cos() * (5.0 * p.z + 1.0).sin()))).collect()
        };
        let mut tris = bump(DVec3::new(0.0, 0.8, 0.0), 0.6, 5, 0.02);
        tris.extend(bump(DVec3::new(0.6, 1.1, 0.3), 0.35, 4, 0.05));
        let has_plane = |t: &[DVec3; 3]| (t[1] - t[0]).cross(t[2] - t[0]).length() > 0.0;
        let bvh = SceneBvh::build(&tris);
        let topo = bvh.topology(has_plane);
        let ml = bvh.meshlets_of(has_plane, 32);
        let l = light();
        let lp = Plane::from_point_normal(l.v[0], l.area_vector().normalize());
        let floor = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
        let scale = 8.0;
        let closed: Vec<Option<u32>> = (0..tris.len() as u32).map(|i| topo.closed_component(i)).collect();
        assert!(closed.iter().all(|c| c.is_some()));
        let mut r = Lcg(5);
        let mut tiles: Vec<Vec<(Plane, DVec3)>> = Vec::new();
        for (c, w, n) in [(DVec3::new(0.1, 0.0, 0.05), 0.02, 3), (DVec3::new(0.3, 0.0, -0.2), 0.1, 12), (DVec3::new(-0.5, 0.0, 0.4), 0.4, 12), (DVec3::new(0.0, 0.0, 0.0), 1.5, 20)] {
            tiles.push((0..n).map(|_| (floor, c + DVec3::new(w * (r.f() - 0.5), 0.0, w * (r.f() - 0.5)))).collect());
        }
        let t = tris[100];
        let p = Plane::from_point_normal(t[0], (t[1] - t[0]).cross(t[2] - t[0]).normalize());
        tiles.push(vec![(p, t[0]), (p, (t[0] + t[1] + t[2]) / 3.0)]);
        let (mut whole, mut mixed, mut marks, mut mmarks) = (0, 0, FaceMarks::default(), FaceMarks::default());
        let edges_of = |t: &UnionTile| {
            let mut m: std::collections::BTreeMap<([u64; 3], [u64; 3]), i32> = Default::default();
            let paths = (0..t.paths()).flat_map(|k| t.path(k).windows(2).map(|w| (w[0], w[1], 1)));
            for (a, b, n) in t.edges.iter().copied().chain(paths) {
                let (ka, kb) = (a.to_array().map(f64::to_bits), b.to_array().map(f64::to_bits));
                let (k, n) = if ka < kb { ((ka, kb), n) } else { ((kb, ka), -n) };
                *m.entry(k).or_default() += n;
            }
            m.retain(|_, n| *n != 0);
            m
        };
        for (tile, cv) in tiles.iter().flat_map(|t| [(t, true), (t, false)]) {
            let same = |_: u32| Some(cv);
            let all: Vec<(u32, Vertices)> = tris.iter().enumerate().map(|(i, t)| (i as u32, Vertices::from_slice(t))).collect();
            let one_by_one = prepare_union(&lp, tile, &all, &closed, same, |i, e| topo.neighbour(i, e), scale, &mut marks, None);
            let tt = TileTests::new(&lp, tile, scale).expect("points under the light");
            let (mut taken, mut rest, mut culled) = (Vec::new(), Vec::new(), 0);
            for m in 0..ml.len() as u32 {
                match meshlet_taken(&tt, tile, &lp, &ml, m, ml.component(m).map(|_| cv)) {
                    Some((c, k)) => {
                        whole += matches!(c, Multiple::Whole(_)) as usize;
                        mixed += matches!(c, Multiple::Faces(_)) as usize;
                        culled += k;
                        taken.push((m, c));
                    }
                    None => rest.extend_from_slice(ml.faces(m)),
                }
            }
            rest.sort_unstable();
            let occ: Vec<(u32, Vertices)> = rest.iter().map(|&i| (i, Vertices::from_slice(&tris[i as usize]))).collect();
            let cl: Vec<Option<u32>> = rest.iter().map(|&i| closed[i as usize]).collect();
            let w = WholeMeshlets { meshlets: &ml, taken: &taken, culled, marks: &mut mmarks };
            let by_meshlets = prepare_union(&lp, tile, &occ, &cl, same, |i, e| topo.neighbour(i, e), scale, &mut marks, Some(w));
            assert_eq!((by_meshlets.fixed(), by_meshlets.culled), (one_by_one.fixed(), one_by_one.culled), "{} points, culling {cv}", tile.len());
            assert_eq!(edges_of(&by_meshlets), edges_of(&one_by_one), "{} points, culling {cv}", tile.len());
        }
        assert!(whole > 200 && mixed > 50, "{whole} meshlets taken with one multiple, {mixed} with several");
    }

    #[test]
    fn a_point_behind_the_light_or_under_a_cover_gets_nothing() {
        let cover = [[DVec3::new(-5.0, 1.0, -5.0), DVec3::new(5.0, 1.0, -5.0), DVec3::new(0.0, 1.0, 5.0)]];
        let (d, t, e0) = both(&cover, DVec3::new(0.0, 0.0, 0.0));
        assert!(e0 > 0.0 && d == 0.0 && t == 0.0);
        let l = light();
        let lp = Plane::from_point_normal(l.v[0], l.area_vector().normalize());
        let above = Plane::from_point_normal(DVec3::new(0.0, 4.0, 0.0), DVec3::NEG_Y);
        assert_eq!(irradiance(&l, &lp, &above, DVec3::new(0.0, 4.0, 0.0), &[], &[], |_| false, 8.0, &mut Scratch::default()), 0.0);
    }
}
