//! Occluder selection by shaft culling (Haines, "Shaft culling for efficient ray-cast radiosity",
//! 1991; thesis 2.3.1): the shaft is the convex hull of the light and the receiving triangle,
//! given by its face planes, plus the light's plane (emitting side) and the receiver's plane
//! (upper side). Every triangle not entirely outside one plane is a candidate occluder; the
//! test is conservative, the tree's clipping removes what does not matter.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::meshlet::Meshlets;
use linespace_geom::plane::{hull_planes, Plane};
use linespace_geom::DVec3;

/// Candidate occluders between a light and a receiver (triangle vertices or a single point),
/// those for which `keep(id, triangle)` holds (tested where the BVH's leaf reads the triangle);
/// with `meshlets`, each meshlet the query reaches is first offered to `take`
/// ([`SceneBvh::query_convex_meshlets`]).
#[allow(clippy::too_many_arguments)]
pub fn select_occluders(
    bvh: &SceneBvh,
    light: &[DVec3],
    light_plane: &Plane,
    receiver: &[DVec3],
    receiver_plane: &Plane,
    scale: f64,
    out: &mut Vec<u32>,
    keep: impl FnMut(u32, &[DVec3; 3]) -> bool,
    meshlets: Option<&Meshlets>,
    take: impl FnMut(u32, bool, usize) -> bool,
) {
    let mut pts: Vec<DVec3> = light.to_vec();
    pts.extend_from_slice(receiver);
    let mut planes = hull_planes(&pts, scale);
    planes.push(*light_plane);
    planes.push(*receiver_plane);
    bvh.query_convex_meshlets(&planes, 1e-9 * scale, None, out, keep, meshlets, take);
}
