//! Self-checks of the tree (STYLE habit 5), called by the tests after every expansion.
//!
//! - [`OcclusionTree::validate`]: the structure is a tree (every inner node reached exactly
//!   once from the root), every reference is in range, undefined leaves hold distinct valid
//!   occluders and are referenced once.
//! - [`OcclusionTree::check_line`]: the classes are conservative for a given line from the
//!   light to a receiving point: a line in an unoccluded leaf stabs no occluder, and a line in
//!   an undefined leaf stabs only occluders listed in that leaf.

use super::{NodeRef, OcclusionTree};
use linespace_geom::plucker::PluckerLine;
use linespace_geom::DVec3;
use std::collections::HashSet;

#[derive(Debug, Clone, PartialEq)]
pub struct ValidationError(pub String);

impl std::fmt::Display for ValidationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "occlusion tree invalid: {}", self.0)
    }
}

impl std::error::Error for ValidationError {}

fn fail<T>(msg: String) -> Result<T, ValidationError> {
    Err(ValidationError(msg))
}

impl OcclusionTree {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let mut seen_nodes = vec![false; self.nodes.len()];
        let mut seen_leaves = HashSet::new();
        let mut stack = vec![self.root];
        while let Some(r) = stack.pop() {
            if r.is_terminal() {
                continue;
            }
            if let Some(l) = r.leaf_index() {
                if l >= self.leaves.len() {
                    return fail(format!("leaf {l} out of range ({})", self.leaves.len()));
                }
                if !seen_leaves.insert(l) {
                    return fail(format!("leaf {l} referenced twice"));
                }
                let list = self.leaf_list(l);
                if list.is_empty() {
                    return fail(format!("undefined leaf {l} has no occluder"));
                }
                let mut ids = HashSet::new();
                for &o in list {
                    if o as usize >= self.polytopes.len() {
                        return fail(format!("leaf {l} lists occluder {o} out of range"));
                    }
                    if !ids.insert(o) {
                        return fail(format!("leaf {l} lists occluder {o} twice"));
                    }
                }
                continue;
            }
            let i = r.0 as usize;
            if i >= self.nodes.len() {
                return fail(format!("node {i} out of range ({})", self.nodes.len()));
            }
            if seen_nodes[i] {
                return fail(format!("node {i} reached twice"));
            }
            seen_nodes[i] = true;
            let line = self.nodes[i].line;
            if !(line.d.is_finite() && line.m.is_finite()) || line.d == DVec3::ZERO {
                return fail(format!("node {i} has a degenerate line"));
            }
            stack.extend(self.nodes[i].child);
        }
        if let Some(i) = seen_nodes.iter().position(|s| !s) {
            return fail(format!("node {i} is unreachable"));
        }
        Ok(())
    }

    /// The occluders of undefined leaf `l`: its list, or while its chain is pending the
    /// replaced leaf's (a superset of what location will give it).
    fn leaf_list(&self, l: usize) -> &[u32] {
        match self.leaf_chain.get(l) {
            Some(&c) if c != u32::MAX => &self.pending[c as usize].list,
            _ => &self.leaves[l],
        }
    }

    /// Check the classes along the line from `y` (a point of the clipped light) to `x` (a point
    /// of the receiver), both in world coordinates.
    pub fn check_line(&self, y: DVec3, x: DVec3) -> Result<(), ValidationError> {
        let l = PluckerLine::through(y - self.origin, x - self.origin);
        let mut r = self.root;
        while let Some(i) = r.inner_index().filter(|_| !r.is_terminal()) {
            let s = self.nodes[i].line.side(&l);
            r = self.nodes[i].child[(s > 0.0) as usize];
        }
        if r == NodeRef::OCCLUDED {
            return Ok(());
        }
        let listed: &[u32] = match r.leaf_index() {
            Some(leaf) => self.leaf_list(leaf),
            None => &[],
        };
        for (k, p) in self.polytopes.iter().enumerate() {
            let margin = 1e-7 * l.magnitude().sqrt();
            let stabs = p.hrep.iter().all(|h| h.side(&l) > margin * h.magnitude().sqrt());
            if stabs && !listed.contains(&(k as u32)) {
                return fail(format!(
                    "line {y:?} -> {x:?} stabs occluder {k} (triangle {}) but its leaf {r:?} does not list it",
                    p.source
                ));
            }
        }
        Ok(())
    }
}
