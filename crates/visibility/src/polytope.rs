//! poly(S→O) (thesis 1.4.14, Theorem 2; Algorithm 1).
//!
//! For convex polygons S and O that each lie on one side of the other's support plane, the
//! lines stabbing S and then O form a polytope of Plücker space whose V-rep is the set of lines
//! joining a vertex of S to a vertex of O, and whose H-rep contains the hyperplanes of O's edge
//! lines. Theorem 2: the orientation of all these lines with respect to any hyperplane is that
//! of the V-rep lines when they agree, which is what conservative location relies on.

use linespace_geom::plane::Plane;
use linespace_geom::plucker::PluckerLine;
use linespace_geom::polygon::Polygon;
use linespace_geom::tolerance::SIDE_REL_EPS;

/// Orientation of a polytope's lines with respect to a hyperplane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    Positive,
    Negative,
    Both,
}

/// poly(S→O) for one light part and one (clipped) occluder.
#[derive(Clone, Debug)]
pub struct Polytope {
    /// Lines from each vertex of the light part to each vertex of O.
    pub vrep: Vec<PluckerLine>,
    /// O's edge lines, oriented so that lines through S then O are positive on each.
    pub hrep: Vec<PluckerLine>,
    /// Index of the scene triangle O comes from.
    pub source: u32,
}

impl Polytope {
    /// Algorithm 1 (`create5DOccluder`). `light_part` must lie on one side of O's support plane
    /// and O in front of the light's plane (the caller clips and splits).
    pub fn new(light_part: &Polygon, occluder: &Polygon, source: u32) -> Polytope {
        // V-representation: all vertex-to-vertex lines, from S to O.
        let mut vrep = Vec::with_capacity(light_part.len() * occluder.len());
        for s in &light_part.v {
            for o in &occluder.v {
                vrep.push(PluckerLine::through(*s, *o));
            }
        }
        // Partial H-representation: O's edge lines.
        let k = occluder.len();
        let mut hrep: Vec<PluckerLine> =
            (0..k).map(|i| PluckerLine::through(occluder.v[i], occluder.v[(i + 1) % k])).collect();
        // Orientation check: the line between the barycentres must be positive on every edge.
        let l = PluckerLine::through(light_part.centroid(), occluder.centroid());
        let s: f64 = hrep.iter().map(|h| h.side(&l)).sum();
        if s < 0.0 {
            for h in &mut hrep {
                *h = h.reversed();
            }
        }
        Polytope { vrep, hrep, source }
    }

    /// Where the polytope's lines lie with respect to hyperplane `h`, from the V-rep (Theorem 2).
    /// Sides within a relative tolerance of zero count as zero; lines on the hyperplane do not
    /// decide the side. Uncertain cases answer `Both`, which is always safe.
    #[inline]
    pub fn orientation(&self, h: &PluckerLine) -> Orientation {
        orientation_of(&self.vrep, h)
    }
}

/// Orientation of a set of lines (a V-rep) with respect to hyperplane `h`.
#[inline]
pub fn orientation_of(lines: &[PluckerLine], h: &PluckerLine) -> Orientation {
    let hm = h.magnitude();
    let (mut pos, mut neg) = (false, false);
    for v in lines {
        let s = h.side(v);
        let tol = SIDE_REL_EPS * hm.max(f64::MIN_POSITIVE).sqrt() * v.magnitude().sqrt();
        if s > tol {
            pos = true;
        } else if s < -tol {
            neg = true;
        }
        if pos && neg {
            return Orientation::Both;
        }
    }
    match (pos, neg) {
        (true, false) => Orientation::Positive,
        (false, true) => Orientation::Negative,
        _ => Orientation::Both,
    }
}

/// The polytopes of one occluder against the light, with the degenerate cases handled:
/// O is clipped to the emitting side of the light's plane and to the upper side of the
/// receiver's plane (Fig. 2.14), and the light is split by O's support plane when that plane
/// crosses it (Fig. 2.13). Returns nothing when no part of O can block a line from the light
/// to the receiver.
pub fn polytopes_for(
    light: &Polygon,
    light_plane: &Plane,
    receiver_plane: &Plane,
    occluder: &Polygon,
    source: u32,
    scale: f64,
    out: &mut Vec<Polytope>,
) {
    let Some(o) = occluder.clip_above(light_plane, scale) else { return };
    let Some(o) = o.clip_above(receiver_plane, scale) else { return };
    let av = o.area_vector();
    let area = av.length();
    if !(area > linespace_geom::tolerance::AREA_REL_EPS * scale * scale) {
        return;
    }
    let o_plane = Plane::from_point_normal(o.centroid(), av / area);
    let (above, below) = light.split_plane(&o_plane, scale);
    for part in [above, below].into_iter().flatten() {
        out.push(Polytope::new(&part, &o, source));
    }
}
