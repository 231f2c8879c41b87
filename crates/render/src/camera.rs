//! The pinhole camera and primary rays.
//!
//! Convention: forward = normalize(target − eye), right = normalize(forward × up),
//! true up = right × forward; `fov_y` is the vertical field of view. Pixel (i, j), j = 0 the top
//! row, looks along forward + x·tan(fov_y/2)·(width/height)·right + y·tan(fov_y/2)·true_up with
//! x = 2(i + 0.5)/width − 1 and y = 1 − 2(j + 0.5)/height.

use linespace_geom::bvh::SceneBvh;
use linespace_geom::plane::Plane;
use linespace_geom::DVec3;
use linespace_scene::{Camera, Scene};
use rayon::prelude::*;

#[derive(Clone, Copy, Debug)]
pub struct CameraFrame {
    pub eye: DVec3,
    pub forward: DVec3,
    pub right: DVec3,
    pub up: DVec3,
    pub tan_half: f64,
    pub width: u32,
    pub height: u32,
}

/// A primary hit: the triangle, the point (refined in double precision on the triangle's
/// plane) and the triangle's geometric normal turned towards the camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrimaryHit {
    pub triangle: u32,
    pub position: DVec3,
    pub normal: DVec3,
}

impl CameraFrame {
    pub fn new(c: &Camera, width: u32, height: u32) -> CameraFrame {
        let forward = (c.target - c.eye).normalize();
        let right = forward.cross(c.up).normalize();
        let up = right.cross(forward);
        CameraFrame { eye: c.eye, forward, right, up, tan_half: (c.fov_y.to_radians() * 0.5).tan(), width, height }
    }

    /// The (unnormalised) direction through the centre of pixel (i, j).
    #[inline]
    pub fn direction(&self, i: u32, j: u32) -> DVec3 {
        let x = 2.0 * (i as f64 + 0.5) / self.width as f64 - 1.0;
        let y = 1.0 - 2.0 * (j as f64 + 0.5) / self.height as f64;
        let aspect = self.width as f64 / self.height as f64;
        self.forward + self.right * (x * self.tan_half * aspect) + self.up * (y * self.tan_half)
    }
}

/// Primary hits of every pixel, row-major (j outer), `None` for the background.
pub fn primary_hits(scene: &Scene, bvh: &SceneBvh, frame: &CameraFrame) -> Vec<Option<PrimaryHit>> {
    let (w, h) = (frame.width, frame.height);
    (0..w as usize * h as usize)
        .into_par_iter()
        .with_min_len(256)
        .map(|k| {
            let (i, j) = ((k % w as usize) as u32, (k / w as usize) as u32);
            let d = frame.direction(i, j);
            let hit = bvh.closest_hit(frame.eye.as_vec3a(), d.as_vec3a(), 0.0, f32::INFINITY)?;
            let tri = scene.triangle(hit.triangle as usize);
            let ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
            let plane = Plane::from_point_normal(tri[0], ng.normalize_or_zero());
            let denom = plane.n.dot(d);
            // Refine the hit on the plane in double precision (keep the BVH's t when grazing).
            let t = if denom.abs() > 1e-12 { -plane.eval(frame.eye) / denom } else { hit.t as f64 };
            let t = if t.is_finite() && t > 0.0 { t } else { hit.t as f64 };
            let n = if plane.n == DVec3::ZERO { -d.normalize() } else if denom > 0.0 { -plane.n } else { plane.n };
            Some(PrimaryHit { triangle: hit.triangle, position: frame.eye + d * t, normal: n })
        })
        .collect()
}
