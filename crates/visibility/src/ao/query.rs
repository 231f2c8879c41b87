//! The visibility query (Algorithm 9): the rays from a point x through one face of the
//! polygonal hemisphere are pushed down the tree; at each inner node the plane through x and
//! the node's line splits the fragment when it crosses it. Fragments reaching an undefined leaf
//! grow the tree there first; fragments reaching a hit terminal are reported with their hit.
//! An explicit stack replaces the recursion.

use super::events::Step;
use super::{fragment, Kind, Slot, VisibilityTree};
use linespace_geom::plane::Plane;
use linespace_geom::polygon::{Polygon, PolygonStack, Side};
use linespace_geom::tolerance::SIDE_REL_EPS;
use linespace_geom::DVec3;

// x on a node's line (`ON_LINE_REL_EPS`): its side is decided by the lifted point (see the query).
use crate::polytope::ON_LINE_REL_EPS;

impl VisibilityTree {
    /// The plane a fragment whose rays all meet occluder `p` first is integrated on: its own,
    /// or, settling (no falloff) with the occluder wholly within δ of `x`, [`fragment::FULL`]:
    /// every ray then meets it within δ and the fragment counts whole, without its projection
    /// onto the occluder's plane and the ball (the same value to rounding: Lambert's formula
    /// depends only on the rays).
    #[inline]
    fn hit_plane(&self, p: u32, x: DVec3) -> Plane {
        let within = self.settled_for.is_some_and(|d| {
            let (c, r) = self.polytopes[p as usize].bounding_sphere();
            (c - x).length() + r <= d * (1.0 - 1e-9)
        });
        if within {
            fragment::FULL
        } else {
            self.planes[p as usize]
        }
    }

    /// Push `face` (local frame; its plane `plane`, positive on x's side) from `x` (local, on
    /// the source) down the tree, appending each fragment that reaches a hit class, with its
    /// hit occluder's plane and scene index, to `hits`.
    pub(super) fn query_face(&mut self, x: DVec3, face: &Polygon, plane: &Plane, hits: &mut PolygonStack<(Plane, u32)>) {
        let reach = 2.0 * self.scale + x.abs().max_element();
        // Fragments live in reused buffers (`PolygonStack`): one is split millions of times on
        // a large view, and moving ~200-byte polygons by value cost 5–10% of the query.
        let mut stack = std::mem::take(&mut self.stack);
        let mut frag = std::mem::take(&mut self.frag);
        let mut neg = std::mem::take(&mut self.neg);
        stack.clear();
        // With mesh events every face starts in the near occluders' tree (see `events`).
        let events = self.event_mode();
        stack.push(if events { (Slot::NearRoot, true) } else { (Slot::Root, false) }, face);
        // Whether a fragment was settled since the tree was last (re)started.
        let mut settled = false;
        'fragments: while let Some((mut slot, mut in_near)) = stack.pop_into(&mut frag) {
            let mut r = self.get_slot(slot);
            loop {
                let i = match r.kind() {
                    Kind::Free if in_near => {
                        // Misses every near occluder: what the far tree says.
                        (slot, r, in_near) = (Slot::Root, self.root, false);
                        continue;
                    }
                    Kind::Free => {
                        settled = true;
                        break;
                    }
                    Kind::Hit(p) => {
                        self.stats.fragments += 1;
                        hits.push((self.hit_plane(p, x), self.polytopes[p as usize].source), &frag);
                        settled = true;
                        break;
                    }
                    Kind::Leaf(leaf) => {
                        if settled && self.bytes() > self.budget {
                            // Over budget within the query: restart the tree (hits already
                            // found carry their plane, not a polytope index the reset drops);
                            // what is not settled yet goes on from the new roots (a fragment
                            // known to miss every near occluder from the far one).
                            self.reset();
                            self.stats.query_restarts += 1;
                            settled = false;
                            for e in stack.tags_mut() {
                                e.0 = if e.1 { Slot::NearRoot } else { Slot::Root };
                            }
                            stack.push((if in_near { Slot::NearRoot } else { Slot::Root }, in_near), &frag);
                            continue 'fragments;
                        }
                        if in_near {
                            match self.near_step(leaf, slot, x, &frag, plane, reach) {
                                Step::Grown(g) => r = g,
                                Step::Full(o, one) => {
                                    self.stats.fragments += 1;
                                    let plane = if one { self.hit_plane(o, x) } else { fragment::FULL };
                                    hits.push((plane, self.polytopes[o as usize].source), &frag);
                                    settled = true;
                                    break;
                                }
                                Step::Miss => (slot, r, in_near) = (Slot::Root, self.root, false),
                            }
                            continue;
                        }
                        // Distance culling (beyond the thesis): nothing left to sort is within
                        // reach of x, or (also beyond it) every ray of the fragment misses every
                        // listed occluder within reach: the inherited hit answers for x as it stands.
                        if let Some(far) = self.settled_as_is(leaf, x, &frag, reach) {
                            if far {
                                self.stats.far_cutoffs += 1;
                            } else {
                                self.stats.missed_all += 1;
                            }
                            let h = self.leaves[leaf].hit;
                            if h != super::NO_HIT {
                                self.stats.fragments += 1;
                                hits.push((self.hit_plane(h, x), self.polytopes[h as usize].source), &frag);
                            }
                            settled = true;
                            break;
                        }
                        r = self.expand(leaf, slot, x, &frag);
                        continue;
                    }
                    Kind::Inner(i) => i,
                };
                let node = self.nodes[i];
                self.stats.plane_tests += 1;
                let (w, c) = node.line.side_plane_through(x);
                let wl = w.length();
                let on_line = wl <= ON_LINE_REL_EPS * node.line.d.length() * reach;
                let tol = SIDE_REL_EPS * (c.abs() + wl * reach);
                // Side of x → p: p · w − c, the split function c' − p · w' with (w', c') = −(w, c).
                // Classified first (splitting only when it straddles).
                let mut cut = (-w, -c, tol);
                let side = if on_line { None } else { frag.side_affine(-w, -c, tol) };
                // x on the node's line, or every vertex within tolerance of its plane: decide as
                // for x lifted by an infinitesimal ε along the normal (the limit from the open
                // side): the side gains ε (p · (d × n) − m · n). An occluder standing on the
                // source then covers half the hemisphere of a point at its foot, as it does for
                // every point near it; seen exactly edge on (both terms zero), it is missed.
                let side = side.unwrap_or_else(|| {
                    let w2 = node.line.d.cross(self.up.n);
                    let c2 = node.line.m.dot(self.up.n);
                    let tol2 = SIDE_REL_EPS * (c2.abs() + w2.length() * reach);
                    cut = (-w2, -c2, tol2);
                    frag.side_affine(-w2, -c2, tol2).unwrap_or(Side::Negative)
                });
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
                        // The positive part straight into a new stack entry, the negative one
                        // into `neg`, then copied over the fragment (its vertices only).
                        let pos = stack.push_empty((Slot::Child { node: i as u32, side: 1 }, in_near));
                        let s = frag.split_affine_into(cut.0, cut.1, cut.2, pos, &mut neg);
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
