//! Occluder selection by shaft culling (Haines, "Shaft culling for efficient ray-cast radiosity",
//! 1991; thesis 2.3.1): the shaft is the convex hull of the light and the receiving triangle,
//! given by its face planes, plus the light's plane (emitting side) and the receiver's plane
//! (upper side). Every triangle not entirely outside one plane is a candidate occluder; the
//! test is conservative, the tree's clipping removes what does not matter.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::plane::Plane;
use linespace_geom::DVec3;

/// The face planes (inside positive) of the convex hull of a few points, by brute force over
/// triples (the shaft has at most a dozen points). Flat sets give their two-sided plane.
pub fn hull_planes(points: &[DVec3], scale: f64) -> Vec<Plane> {
    let tol = 1e-12 * scale;
    let n = points.len();
    let mut planes: Vec<Plane> = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let nrm = (points[j] - points[i]).cross(points[k] - points[i]);
                let len = nrm.length();
                if !(len > 1e-12 * scale * scale) {
                    continue;
                }
                let p = Plane::from_point_normal(points[i], nrm / len);
                let (mut above, mut below) = (false, false);
                for q in points {
                    let e = p.eval(*q);
                    above |= e > tol;
                    below |= e < -tol;
                }
                let face = match (above, below) {
                    (true, false) => p,
                    (false, true) => p.flipped(),
                    (false, false) => {
                        // All points coplanar: the hull is flat; keep both sides.
                        planes.push(p.flipped());
                        p
                    }
                    (true, true) => continue,
                };
                if !planes.iter().any(|q| q.n.dot(face.n) > 1.0 - 1e-12 && (q.d - face.d).abs() <= tol) {
                    planes.push(face);
                }
            }
        }
    }
    planes
}

/// Candidate occluders between a light and a receiver (triangle vertices or a single point).
pub fn select_occluders(
    bvh: &SceneBvh,
    light: &[DVec3],
    light_plane: &Plane,
    receiver: &[DVec3],
    receiver_plane: &Plane,
    scale: f64,
    out: &mut Vec<u32>,
) {
    let mut pts: Vec<DVec3> = light.to_vec();
    pts.extend_from_slice(receiver);
    let mut planes = hull_planes(&pts, scale);
    planes.push(*light_plane);
    planes.push(*receiver_plane);
    bvh.query_convex(&planes, 1e-9 * scale, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_cube_corners_has_six_faces() {
        let mut pts = Vec::new();
        for i in 0..8 {
            pts.push(DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64));
        }
        let planes = hull_planes(&pts, 1.0);
        assert_eq!(planes.len(), 6);
        assert!(planes.iter().all(|p| p.eval(DVec3::splat(0.5)) > 0.0));
    }
}
