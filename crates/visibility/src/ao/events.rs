//! Mesh events in the visibility tree (beyond the thesis; see
//! [`VisibilityTree::set_mesh_events`]).
//!
//! With settled cells (no falloff, the true sphere as depth limit), a ray counts as soon as it
//! meets anything within δ, so for the occluders that lie within δ of every point of the
//! source — the *near* ones — only whether a ray meets their union U matters, not which of them
//! it meets first. The indicator "meets U" changes only across the lines through U's boundary
//! edges: open mesh boundaries, edges to a face that is not near or not a whole scene triangle,
//! edges whose two faces the source does not see the same way (silhouettes, faces whose planes
//! touch or cross it), and every edge of a clipped, split or merged occluder. Those are the
//! *events*; an edge between two near whole faces that the source sees the same way is none (a
//! line through it passes from one face to the other).
//!
//! The near occluders then get a tree of their own, beside the thesis's tree over the others
//! (the *far* ones): a ray that meets U is occluded; one that misses U sees what the far tree
//! says, near occluders being nowhere on it. A query pushes each hemisphere face through the
//! near tree first; what reaches its free terminal goes on from the far tree's root.
//!
//! A near leaf keeps its near occluders and the events that may cross its cell (those with a
//! face of its list on either side). A fragment reaching it is, in order: wholly occluded if one
//! near occluder covers it; else, when the ray through its centroid meets a near occluder all of
//! whose edges are events (a lone triangle, a merged polygon), replaced by that occluder's
//! BSP(O) whose last right child is occluded (the thesis's chain, kept); else split with its
//! leaf by an event whose edge its rays cross; else (no event crosses it) wholly occluded when
//! the centroid's ray meets a near occluder — then all its rays do: it is convex and no boundary
//! of U passes through it — and on to the far tree when that ray misses them all. A centroid ray
//! within rounding of a near occluder's edge, or a point on an edge's line, takes that
//! occluder's BSP(O) too.

use super::{Inner, Leaf, Ref, Slot, VisibilityTree, NO_HIT};
use crate::polytope::{facing, fragment_meets_segment, locate_in_chain, Orientation, SidePlanes, ON_LINE_REL_EPS};
use linespace_geom::plane::Plane;
use linespace_geom::plucker::PluckerLine;
use linespace_geom::polygon::Polygon;
use linespace_geom::tolerance::SIDE_REL_EPS;
use linespace_geom::topology::MeshTopology;
use linespace_geom::DVec3;
use std::collections::HashMap;

/// A scene triangle among a tree's occluders, kept whole: its neighbour across each of its
/// edges as the tree has them (edge k from vertex k to k + 1 of the occluder as given).
#[derive(Clone, Copy, Debug)]
pub(super) struct MeshFace {
    /// `(neighbour's scene index, windings disagree in the scene)` per edge.
    nbr: [Option<(u32, bool)>; 3],
    /// Whether the occluder was given with the scene triangle's vertices in reverse order.
    reversed: bool,
}

impl MeshFace {
    /// The mesh face of occluder `id` given as `occ` (world), when it is scene triangle `tri`
    /// with its vertices rotated or reversed (bit for bit); `None` otherwise.
    pub(super) fn of(id: u32, occ: &[DVec3], tri: &[DVec3; 3], topo: &MeshTopology) -> Option<MeshFace> {
        if occ.len() != 3 || (id as usize) >= topo.triangle_count() {
            return None;
        }
        for reversed in [false, true] {
            for r in 0..3 {
                let at = |k: usize| if reversed { (r + 3 - k) % 3 } else { (r + k) % 3 };
                if (0..3).all(|k| occ[k] == tri[at(k)]) {
                    // The scene edge from vertex j to j + 1 under the occluder's edge k.
                    let edge = |k: usize| if reversed { (r + 5 - k) % 3 } else { (r + k) % 3 };
                    return Some(MeshFace { nbr: [0, 1, 2].map(|k| topo.neighbour(id, edge(k))), reversed });
                }
            }
        }
        None
    }
}

/// An event edge of a near occluder: its line (oriented as in its polytope's H-rep), its two
/// ends (local frame), and the polytopes on either side (`u32::MAX`: none).
#[derive(Clone, Copy, Debug)]
pub(super) struct Event {
    line: PluckerLine,
    a: DVec3,
    b: DVec3,
    owner: [u32; 2],
}

/// What the near tree's step did with a fragment at an undefined leaf.
pub(super) enum Step {
    /// The leaf was grown: go on from this reference.
    Grown(Ref),
    /// Every ray of the fragment meets a near occluder: the polytope of one, and whether it is
    /// the same one for every ray (then the fragment counts as its visible part on it, as a
    /// settled chain's would, which is zero when it is seen edge on; else as the whole fragment).
    Full(u32, bool),
    /// Every ray of the fragment misses every near occluder: on to the far tree.
    Miss,
}

/// Where the rays from x through a fragment stand against one occluder.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Class {
    /// Every ray passes through it.
    Whole,
    /// The ray through the fragment's centroid does (clearly).
    Inside,
    /// The centroid's ray clearly misses it.
    Outside,
    /// Within rounding of an edge, or x on an edge's line.
    Unsure,
}

impl VisibilityTree {
    /// Whether events are in use: a tree with a mesh, settled cells and the switch on.
    #[inline]
    pub(super) fn event_mode(&self) -> bool {
        self.has_mesh && self.mesh_events && self.settled_for.is_some()
    }

    /// Whether polytope `o` is near every point of the source (event mode only).
    #[inline]
    pub(super) fn is_near(&self, o: u32) -> bool {
        self.near.get(o as usize).copied().unwrap_or(false)
    }

    /// The near polytopes and their events for the settled δ (nothing outside event mode).
    pub(super) fn build_events(&mut self) {
        self.near = Vec::new();
        self.lone = Vec::new();
        self.events = Vec::new();
        self.stats.edges = 0;
        self.stats.event_edges = 0;
        if !self.event_mode() {
            return;
        }
        let base = self.stats.polytopes;
        let near: Vec<bool> = (0..base as u32).map(|o| self.settles(o)).collect();
        let scale = self.scale;
        let map: HashMap<u32, u32> = (0..base).filter(|&i| near[i] && self.faces[i].is_some()).map(|i| (self.polytopes[i].source, i as u32)).collect();
        let facings: HashMap<u32, Option<bool>> = map.values().map(|&i| (i, facing(&self.polytopes[i as usize].occ, &self.source.v, scale))).collect();
        let mut events = Vec::new();
        let mut edges = 0;
        // Per polytope: how many of its edges are no events (lone: none).
        let mut skipped = vec![0u32; base];
        for i in (0..base).filter(|&i| near[i]) {
            let p = &self.polytopes[i];
            let k = p.occ.len();
            edges += k;
            for e in 0..k {
                let mut owner = [i as u32, u32::MAX];
                if let Some(f) = self.faces[i] {
                    if let Some(&j) = f.nbr[e].and_then(|(nb, _)| map.get(&nb)) {
                        let same = f.nbr[e].is_some_and(|(_, s)| s);
                        let fj = self.faces[j as usize].expect("mapped faces are mesh faces");
                        // Normals made consistent across the edge (the scene's windings and
                        // the order each occluder was given in).
                        let flip = same ^ f.reversed ^ fj.reversed;
                        match (facings[&(i as u32)], facings[&j].map(|b| b != flip)) {
                            (Some(a), Some(b)) if a == b => {
                                skipped[i] += 1;
                                continue;
                            }
                            // An event between two near faces: listed once, from the lower.
                            _ if j < i as u32 => continue,
                            _ => owner[1] = j,
                        }
                    }
                }
                events.push(Event { line: p.hrep[e], a: p.occ[e], b: p.occ[(e + 1) % k], owner });
            }
        }
        self.stats.edges = edges;
        self.stats.event_edges = events.len();
        self.lone = (0..base).map(|i| near[i] && skipped[i] == 0).collect();
        self.near = near;
        self.events = events;
    }

    /// The events of `events` that may cross a cell whose occluders are `list`: those with a
    /// polytope of `list` on either side (a line through an edge's interior is a limit of
    /// lines through its faces), without those of polytope `skip`.
    pub(super) fn events_of(&mut self, list: &[u32], events: &[u32], skip: u32) -> Vec<u32> {
        let ev = &self.events;
        // (`u32::MAX` is both "no polytope" and "skip none".)
        let drop = |[a, b]: [u32; 2]| skip != u32::MAX && (a == skip || b == skip);
        crate::polytope::events_in_cell(&mut self.mark, self.polytopes.len(), list, events, |e| ev[e as usize].owner, drop)
    }

    /// The rays from `x` through `frag` against occluder `o`, by the query's side tests
    /// (outward lines, its tolerance), `centre` the fragment's centroid.
    fn ray_class(&self, o: u32, x: DVec3, frag: &Polygon, centre: DVec3, reach: f64) -> Class {
        let mut whole = true;
        let mut unsure = false;
        for h in &self.polytopes[o as usize].hrep {
            let (w, c) = h.side_plane_through(x);
            let wl = w.length();
            if wl <= ON_LINE_REL_EPS * h.d.length() * reach {
                return Class::Unsure;
            }
            let tol = SIDE_REL_EPS * (c.abs() + wl * reach);
            let s = centre.dot(w) - c;
            if s < -tol {
                return Class::Outside;
            }
            unsure |= s <= tol;
            whole = whole && frag.v.iter().all(|y| y.dot(w) - c > tol);
        }
        if whole {
            Class::Whole
        } else if unsure {
            Class::Unsure
        } else {
            Class::Inside
        }
    }

    /// The near tree's step at undefined leaf `leaf` (at `slot`) for fragment `frag` from `x`
    /// (local frame; `plane` the hemisphere face's, positive on x's side; `reach` the query's
    /// scale), see the module's documentation.
    pub(super) fn near_step(&mut self, leaf: usize, slot: Slot, x: DVec3, frag: &Polygon, plane: &Plane, reach: f64) -> Step {
        let centre = frag.centroid();
        let (mut inside, mut unsure) = (None, None);
        for j in 0..self.leaves[leaf].list.len() {
            let o = self.leaves[leaf].list[j];
            self.stats.cover_tests += 1;
            match self.ray_class(o, x, frag, centre, reach) {
                Class::Whole => {
                    // Coherence: the next fragment of this leaf most likely meets it too.
                    self.leaves[leaf].list.swap(0, j);
                    return Step::Full(o, true);
                }
                Class::Inside if self.lone[o as usize] => return Step::Grown(self.near_chain(leaf, slot, o)),
                Class::Inside => inside = inside.or(Some(o)),
                Class::Unsure => unsure = unsure.or(Some(o)),
                Class::Outside => {}
            }
        }
        // An event of the leaf whose edge the fragment's rays cross, from a random start.
        let n = self.leaves[leaf].events.len();
        let start = self.rng.below(n.max(1));
        for j in 0..n {
            let e = self.leaves[leaf].events[(start + j) % n];
            let ev = self.events[e as usize];
            self.stats.event_tests += 1;
            if fragment_meets_segment(x, reach, frag, plane, &ev.line, ev.a, ev.b, true) {
                return Step::Grown(self.split_by_event(leaf, slot, e));
            }
        }
        if let Some(o) = inside {
            self.stats.probes += 1;
            return Step::Full(o, false);
        }
        if let Some(o) = unsure {
            return Step::Grown(self.near_chain(leaf, slot, o));
        }
        self.stats.probes += 1;
        Step::Miss
    }

    /// BSP(O) for near occluder `pick` in the near tree (at `slot`, replacing undefined leaf
    /// `leaf`): a chain over O's edges whose last right child is occluded (O's hit terminal),
    /// the leaf's other near occluders located along it with their events (O's own leave: a
    /// line through the interior of one of O's edges lies on that edge's hyperplane and on the
    /// positive side of the others, in none of the open left cells).
    fn near_chain(&mut self, leaf: usize, slot: Slot, pick: u32) -> Ref {
        let Leaf { list, events, .. } = std::mem::take(&mut self.leaves[leaf]);
        self.leaf_bytes -= (list.capacity() + events.capacity()) * 4;
        let first = self.nodes.len();
        let chain: smallvec::SmallVec<[PluckerLine; 4]> = self.polytopes[pick as usize].hrep.clone();
        let k = chain.len();
        for (i, &line) in chain.iter().enumerate() {
            let next = if i + 1 == k { Ref::hit(pick) } else { Ref((first + i + 1) as u32) };
            self.nodes.push(Inner { line, child: [Ref::FREE, next] });
        }
        let (left, _, tests) = locate_in_chain(&self.polytopes, &chain, &self.source.v, self.scale, &list, pick);
        self.stats.locate_tests += tests;
        self.stats.settled_near += 1;
        for (i, l) in left.into_iter().enumerate() {
            if !l.is_empty() {
                let ev = self.events_of(&l, &events, pick);
                self.leaf_bytes += (l.capacity() + ev.capacity()) * 4;
                self.nodes[first + i].child[0] = Ref::leaf(self.leaves.len());
                self.leaves.push(Leaf { hit: NO_HIT, culled: true, list: l, events: ev });
            }
        }
        let r = Ref(first as u32);
        self.set_slot(slot, r);
        self.finish_near_expansion();
        r
    }

    fn finish_near_expansion(&mut self) {
        self.stats.expansions += 1;
        self.note_memory();
        if self.validate_each_expansion {
            if let Err(err) = self.validate() {
                panic!("after expansion {}: {err}", self.stats.expansions);
            }
        }
    }

    /// Split undefined leaf `leaf` (at `slot`) by the hyperplane of event `e`: its occluders
    /// located on either side from their V-reps, its events handed to the sides that may
    /// hold them (`e` itself to neither). Both sides keep the leaf's hit.
    fn split_by_event(&mut self, leaf: usize, slot: Slot, e: u32) -> Ref {
        let Leaf { hit, culled, list, events } = std::mem::take(&mut self.leaves[leaf]);
        self.leaf_bytes -= (list.capacity() + events.capacity()) * 4;
        let line = self.events[e as usize].line;
        let planes = SidePlanes::new(&line, &self.source.v, self.scale);
        let (mut neg, mut pos) = (Vec::new(), Vec::new());
        for &o in &list {
            self.stats.locate_tests += 1;
            match self.polytopes[o as usize].orientation(&line, &planes, self.scale) {
                Orientation::Positive => pos.push(o),
                Orientation::Negative => neg.push(o),
                Orientation::Both => {
                    pos.push(o);
                    neg.push(o);
                }
            }
        }
        let keep: Vec<u32> = events.into_iter().filter(|&k| k != e).collect();
        let mut child = [Ref::terminal(hit); 2];
        let mut reused = false;
        for (side, l) in [(0usize, neg), (1, pos)] {
            if l.is_empty() {
                continue;
            }
            let ev = self.events_of(&l, &keep, u32::MAX);
            self.leaf_bytes += (l.capacity() + ev.capacity()) * 4;
            let idx = if reused {
                self.leaves.push(Leaf { hit, culled, list: l, events: ev });
                self.leaves.len() - 1
            } else {
                reused = true;
                self.leaves[leaf] = Leaf { hit, culled, list: l, events: ev };
                leaf
            };
            child[side] = Ref::leaf(idx);
        }
        let r = Ref(self.nodes.len() as u32);
        self.nodes.push(Inner { line, child });
        self.set_slot(slot, r);
        self.finish_near_expansion();
        r
    }
}
