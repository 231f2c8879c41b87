//! The occlusion query (Algorithm 5): which parts of the light are visible from a point.
//!
//! The light is pushed down the tree; at each inner node, the plane through the point and the
//! node's line (Fig. 2.11) splits the fragment when it crosses it. Fragments reaching an
//! undefined leaf grow the tree there first. An explicit stack replaces the recursion.

use super::{NodeRef, OcclusionTree, Slot};
use linespace_geom::polygon::{Polygon, Side};
use linespace_geom::tolerance::SIDE_REL_EPS;
use linespace_geom::DVec3;

use crate::polytope::ON_LINE_REL_EPS;

impl OcclusionTree {
    /// Visit each visible fragment of the light from `x` (local frame).
    pub(super) fn query_local(&mut self, x: DVec3, mut visit: impl FnMut(&Polygon)) {
        self.stats.queries += 1;
        if !self.reuse {
            self.reset();
        }
        // Nothing of the light reaches a point on or behind the light's plane.
        if self.light.len() < 3 || !(self.light_plane.eval(x) > 0.0) {
            return;
        }
        let reach = self.scale + x.abs().max_element();
        // Fragments live in reused buffers (`PolygonStack`, as in the AO query).
        let mut stack = std::mem::take(&mut self.stack);
        let mut frag = std::mem::take(&mut self.frag);
        let mut neg = std::mem::take(&mut self.neg);
        stack.clear();
        stack.push(Slot::Root, &self.light);
        // Whether a fragment was settled since the tree was last (re)started.
        let mut settled = false;
        'fragments: while let Some(mut slot) = stack.pop_into(&mut frag) {
            // Resolve the reference now: the subtree may have grown since the push.
            let mut r = self.get_slot(slot);
            loop {
                if r == NodeRef::FREE {
                    self.stats.fragments += 1;
                    visit(&frag);
                    settled = true;
                    break;
                }
                if r == NodeRef::OCCLUDED {
                    settled = true;
                    break;
                }
                if let Some(leaf) = r.leaf_index() {
                    if settled && self.bytes() > self.budget {
                        // Over budget within the query: restart the tree; what is not
                        // settled yet goes on from the new root.
                        self.reset();
                        self.stats.query_restarts += 1;
                        settled = false;
                        crate::restart_from_root(&mut stack, Slot::Root, &frag);
                        continue 'fragments;
                    }
                    // A silhouette tree may answer with a terminal (the fragment's class)
                    // instead of growing; the loop treats it as any terminal.
                    r = if self.events { self.expand_events(leaf, slot, x, &frag, reach) } else { self.expand(leaf, slot, x, &frag, reach) };
                    continue;
                }
                let i = r.inner_index().expect("inner node");
                let node = self.nodes[i];
                self.stats.plane_tests += 1;
                let (w, c) = node.line.side_plane_through(x);
                // x on the node's line: the occluder whose edge it is touches the point, and a
                // segment from the light to x meets it at x only (a wall standing on the floor,
                // x on its base): the segment is open at x, so the lines miss that occluder.
                let wl = w.length();
                let on_line = wl <= ON_LINE_REL_EPS * node.line.d.length() * reach;
                let tol = SIDE_REL_EPS * (c.abs() + wl * reach);
                // Classified first (splitting only when it straddles).
                let side = if on_line { Side::Negative } else { frag.side_affine(w, c, tol).unwrap_or(Side::Positive) };
                match side {
                    Side::Positive => {
                        slot = Slot::Child { node: i as u32, side: 1 };
                        r = node.child[1];
                    }
                    Side::Negative => {
                        slot = Slot::Child { node: i as u32, side: 0 };
                        r = node.child[0];
                    }
                    Side::Straddling => {
                        self.stats.splits += 1;
                        let pos = stack.push_empty(Slot::Child { node: i as u32, side: 1 });
                        let s = frag.split_affine_into(w, c, tol, pos, &mut neg);
                        assert_eq!(s, Side::Straddling, "split parts");
                        if pos.v.len() < 3 {
                            stack.pop_discard();
                        }
                        if neg.v.len() < 3 {
                            break;
                        }
                        slot = Slot::Child { node: i as u32, side: 0 };
                        r = node.child[0];
                        frag.assign(&neg);
                    }
                }
            }
        }
        self.stack = stack;
        self.frag = frag;
        self.neg = neg;
    }
}
