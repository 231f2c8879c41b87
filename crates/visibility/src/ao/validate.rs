//! Self-checks of the visibility tree, for the tests.
//!
//! - [`VisibilityTree::validate`]: the structure is a tree (every inner node reached once),
//!   references are in range, leaves hold distinct valid polytopes, hit terminals name valid
//!   polytopes.
//! - [`VisibilityTree::check_ray`]: the classes are right for one ray from a point of the
//!   source: brute force over the clipped occluders gives the first hit; a free class must see
//!   none, a hit class must name a polytope at that depth, and an undefined leaf must hold (or
//!   inherit) one at that depth.

use super::{Kind, Ref, VisibilityTree};
use linespace_geom::polygon::Polygon;
use linespace_geom::DVec3;
use std::collections::HashSet;

#[derive(Debug, Clone, PartialEq)]
pub struct AoValidationError(pub String);

impl std::fmt::Display for AoValidationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "visibility tree invalid: {}", self.0)
    }
}

impl std::error::Error for AoValidationError {}

fn fail<T>(msg: String) -> Result<T, AoValidationError> {
    Err(AoValidationError(msg))
}

impl VisibilityTree {
    pub fn validate(&self) -> Result<(), AoValidationError> {
        let np = self.polytopes.len();
        let mut seen_nodes = vec![false; self.nodes.len()];
        let mut seen_leaves = HashSet::new();
        let mut stack = vec![self.root, self.near_root];
        while let Some(r) = stack.pop() {
            match r.kind() {
                Kind::Free => {}
                Kind::Hit(p) => {
                    if p as usize >= np {
                        return fail(format!("hit terminal names polytope {p} of {np}"));
                    }
                }
                Kind::Leaf(l) => {
                    let Some(leaf) = self.leaves.get(l) else { return fail(format!("leaf {l} out of range")) };
                    if !seen_leaves.insert(l) {
                        return fail(format!("leaf {l} referenced twice"));
                    }
                    if leaf.list.is_empty() {
                        return fail(format!("undefined leaf {l} with no occluders"));
                    }
                    if leaf.hit != super::NO_HIT && leaf.hit as usize >= np {
                        return fail(format!("leaf {l} inherits polytope {} of {np}", leaf.hit));
                    }
                    let distinct: HashSet<_> = leaf.list.iter().collect();
                    if distinct.len() != leaf.list.len() || leaf.list.iter().any(|&o| o as usize >= np) {
                        return fail(format!("leaf {l} holds repeated or invalid polytopes"));
                    }
                }
                Kind::Inner(i) => {
                    if i >= self.nodes.len() {
                        return fail(format!("inner node {i} out of range"));
                    }
                    if std::mem::replace(&mut seen_nodes[i], true) {
                        return fail(format!("inner node {i} reached twice"));
                    }
                    stack.extend(self.nodes[i].child);
                }
            }
        }
        if let Some(i) = seen_nodes.iter().position(|s| !s) {
            return fail(format!("inner node {i} unreachable"));
        }
        Ok(())
    }

    /// Check the class of the ray from `x` (world, on the source) in direction `dir` (upper
    /// side). Rays passing within `tol` (relative to the scale) of an occluder's boundary or
    /// of a node's plane are not decisive and always pass.
    pub fn check_ray(&self, x: DVec3, dir: DVec3, tol: f64) -> Result<(), AoValidationError> {
        let xl = x - self.origin;
        let xl = xl - self.up.n * self.up.eval(xl);
        let d = dir.normalize();
        let eps = tol * self.scale;
        // Brute force over the base polytopes' occluders: nearest hit depth, and whether the
        // ray passes near any boundary (then ambiguous).
        // With mesh events the near occluders are apart (their own tree): `best` is then over
        // the far ones, and `near_hit` says whether the ray meets a near one.
        let events = self.event_mode();
        let mut best = f64::INFINITY;
        let mut near_edge = false;
        let mut near_hit = false;
        for (i, p) in self.polytopes[..self.stats.polytopes].iter().enumerate() {
            if let Some((t, margin)) = ray_polygon(xl, d, &Polygon::from_slice(&p.occ)) {
                if margin < eps {
                    near_edge = true;
                }
                if events && self.is_near(i as u32) {
                    near_hit = true;
                } else {
                    best = best.min(t);
                }
            }
        }
        // The child of inner node i the ray goes to; `None` when it lies within `eps` of the
        // node's plane (not decisive).
        let step = |i: usize| {
            let node = &self.nodes[i];
            let (w, c) = node.line.side_plane_through(xl);
            let s = (xl + d).dot(w) - c;
            (s.abs() >= eps * (w.length() + 1e-300)).then(|| node.child[(s > 0.0) as usize])
        };
        // The near tree first: a hit terminal must meet a near occluder, its free terminal
        // none; an undefined leaf must hold one the ray meets.
        let mut r = if events { self.near_root } else { Ref::FREE };
        loop {
            match r.kind() {
                Kind::Inner(i) => match step(i) {
                    Some(c) => r = c,
                    None => return Ok(()),
                },
                Kind::Free => {
                    if near_hit && !near_edge {
                        return fail("near tree: free class but the ray meets a near occluder".into());
                    }
                    break;
                }
                Kind::Hit(p) => {
                    return if near_hit || near_edge { Ok(()) } else { fail(format!("near tree: occluded class {p} but the ray meets no near occluder")) };
                }
                Kind::Leaf(l) => {
                    let ok = !near_hit || near_edge || self.leaves[l].list.iter().any(|&p| self.depth_of(p, xl, d).is_some());
                    return if ok { Ok(()) } else { fail(format!("near leaf {l} misses the near occluder the ray meets")) };
                }
            }
        }
        // Descend.
        let mut r = self.root;
        loop {
            match r.kind() {
                Kind::Inner(i) => match step(i) {
                    Some(c) => r = c,
                    None => return Ok(()),
                },
                Kind::Free => {
                    if best.is_finite() && !near_edge {
                        return fail(format!("free class but the ray hits at depth {best}"));
                    }
                    return Ok(());
                }
                Kind::Hit(p) => {
                    let t = self.depth_of(p, xl, d);
                    if near_edge {
                        return Ok(());
                    }
                    return match t {
                        Some(t) if (t - best).abs() <= eps.max(1e-9 * best) => Ok(()),
                        // A settled cell (`set_settle_near`): the ray meets p within δ, so it
                        // counts fully whatever it meets first.
                        Some(_) if self.settles(p) => Ok(()),
                        _ => fail(format!("hit class {p} at depth {t:?}, first hit at {best}")),
                    };
                }
                Kind::Leaf(l) => {
                    let leaf = &self.leaves[l];
                    if near_edge || !best.is_finite() {
                        return Ok(());
                    }
                    let ok = leaf.list.iter().chain((leaf.hit != super::NO_HIT).then_some(&leaf.hit)).any(|&p| {
                        self.depth_of(p, xl, d).is_some_and(|t| (t - best).abs() <= eps.max(1e-9 * best))
                    });
                    return if ok { Ok(()) } else { fail(format!("undefined leaf {l} misses the first hit at {best}")) };
                }
            }
        }
    }

    /// Depth of the ray's hit on polytope `p`'s occluder polygon, if it hits it.
    fn depth_of(&self, p: u32, x: DVec3, d: DVec3) -> Option<f64> {
        ray_polygon(x, d, &Polygon::from_slice(&self.polytopes[p as usize].occ)).map(|(t, _)| t)
    }
}

/// Ray–convex polygon: the depth of the hit and the distance of the hit point to the polygon's
/// boundary.
fn ray_polygon(x: DVec3, d: DVec3, poly: &Polygon) -> Option<(f64, f64)> {
    let n = poly.area_vector().normalize_or_zero();
    let den = n.dot(d);
    if den.abs() < 1e-300 {
        return None;
    }
    let t = n.dot(poly.v[0] - x) / den;
    if !(t > 0.0) {
        return None;
    }
    let q = x + d * t;
    let k = poly.v.len();
    let mut margin = f64::INFINITY;
    for i in 0..k {
        let a = poly.v[i];
        let b = poly.v[(i + 1) % k];
        let e = b - a;
        let s = n.dot(e.cross(q - a)) / e.length().max(1e-300);
        if s < 0.0 {
            return None;
        }
        margin = margin.min(s);
    }
    Some((t, margin))
}
