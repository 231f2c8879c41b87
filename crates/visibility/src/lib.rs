//! Exact from-polygon occlusion (thesis Chapter 2) and visibility (Chapter 3) in Plücker space.
//!
//! - [`polytope`]: poly(S→O), the minimal polytope of the lines stabbing a light part S and an
//!   occluder O: its V-rep (vertex-to-vertex lines) and partial H-rep (O's edge lines), with the
//!   orientation check of Algorithm 1, and the clipping and splitting that keep it valid
//!   (Figs. 2.13, 2.14 and the light-plane clip the thesis leaves out).
//! - [`occlusion`]: the lazy BSP tree over Plücker hyperplanes (Algorithms 2–5): undefined /
//!   occluded / unoccluded classes, conservative location of occluders from their V-rep, and the
//!   query that splits the light by the plane through the point and each node's line.
//! - [`ao`]: the lazy visibility BSP (Algorithms 7–9): free / hit / undefined classes, depth
//!   culling and inherited hits, and exact ambient occlusion over the polygonal hemisphere.
//!
//! Orientation: every line is oriented from the light towards the shaded point. The V-rep lines
//! go from S to O, query lines from y ∈ S to x, and each H-rep line is oriented so that the
//! lines that pass through S and then O are on its positive side. In the tree, the right child
//! (index 1) of a node holds the positive side.
//!
//! ```
//! use linespace_geom::{DVec3, plane::Plane, polygon::Polygon};
//! use linespace_visibility::occlusion::OcclusionTree;
//! // A unit square light at y = 2 facing down, a floor at y = 0, a small blocker in between.
//! let light = Polygon::from_slice(&[
//!     DVec3::new(-0.5, 2.0, -0.5), DVec3::new(0.5, 2.0, -0.5),
//!     DVec3::new(0.5, 2.0, 0.5), DVec3::new(-0.5, 2.0, 0.5)]);
//! let floor = Plane::from_point_normal(DVec3::ZERO, DVec3::Y);
//! let blocker = [DVec3::new(-0.1, 1.0, -0.1), DVec3::new(0.1, 1.0, -0.1), DVec3::new(0.0, 1.0, 0.2)];
//! let mut tree = OcclusionTree::new(&light, floor, 3.0, [(0u32, blocker)].into_iter(), 7);
//! let shadowed = tree.irradiance_factor(DVec3::ZERO, DVec3::Y);
//! let mut open = OcclusionTree::new(&light, floor, 3.0, std::iter::empty::<(u32, [DVec3; 3])>(), 7);
//! let lit = open.irradiance_factor(DVec3::ZERO, DVec3::Y);
//! assert!(shadowed < lit && shadowed > 0.0);
//! tree.validate().unwrap();
//! ```

pub mod ao;
pub mod occlusion;
pub mod polytope;

/// After a tree restarts within a query: every fragment still on the query's stack, and the one
/// in hand, goes on from the new root (`root`, the tree's root slot).
pub(crate) fn restart_from_root<S: Copy>(stack: &mut linespace_geom::polygon::PolygonStack<S>, root: S, frag: &linespace_geom::polygon::Polygon) {
    for t in stack.tags_mut() {
        *t = root;
    }
    stack.push(root, frag);
}
