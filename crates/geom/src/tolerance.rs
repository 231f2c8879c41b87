//! Named tolerances. Every comparison against something other than zero in the engine uses one
//! of these, scaled by the magnitude of the quantities involved (never a bare epsilon).
//!
//! Numeric strategy: all geometry of the exact engine is in `f64`. The decisions that fix the
//! topology are signs of affine functions (point against plane, Plücker side of a line against a
//! hyperplane). Where a sign is uncertain, the engine takes the conservative choice: an occluder
//! whose V-rep straddles a hyperplane goes to both subtrees (costs time, never correctness), a
//! polygon vertex within tolerance of a clipping plane is treated as lying on it.

/// Relative tolerance on a signed distance to a plane, relative to the scale of the scene
/// (the largest coordinate magnitude involved). Below it, a point is *on* the plane.
pub const PLANE_REL_EPS: f64 = 1e-10;

/// Relative tolerance of the Plücker side test, relative to the product of the magnitudes
/// of the two lines. A V-rep line within it of a hyperplane counts as straddling it.
pub const SIDE_REL_EPS: f64 = 1e-9;

/// Relative area under which a polygon fragment (relative to the squared scale) is dropped as
/// degenerate. Its contribution to irradiance is below double precision noise.
pub const AREA_REL_EPS: f64 = 1e-24;

/// Occluder geometry closer than this fraction of the configuration's size (light to receiver)
/// to the receiver's plane, or to the light's plane, is taken as lying in that plane (and so
/// cannot block). Meshes authored in single precision carry duplicate surfaces a few 1e-7 of
/// their size apart (z-fighting twins of the receiver); counting such a twin as an occluder
/// hovering over every point of the receiver would black it out. Ray tracers get the same
/// effect from their ray offsets; the independent reference uses the same tolerance.
pub const COPLANAR_REL_EPS: f64 = 1e-6;

/// Occluders whose plane is within this angle (radians, as `|n_o × n|` of unit normals) of the
/// receiver's or the light's plane are *nearly parallel* to it: their part within
/// [`COPLANAR_REL_EPS`] of that plane is part of it (a z-fighting twin, or a large triangle
/// lying over its neighbour). Steeper occluders are clipped by the plane itself, so that a wall
/// standing on the receiver leaves no slit under it for the points at its foot to see through.
pub const COPLANAR_ANGLE: f64 = 1e-3;

/// The clipping plane of an occluder with unit-length normal direction `occ_normal` against
/// `plane` (unit normal, positive side kept) with the coplanar band `band`: the plane lifted by
/// the band for nearly parallel occluders, the plane itself otherwise.
pub fn band_plane(plane: &crate::plane::Plane, occ_normal: glam::DVec3, band: f64) -> crate::plane::Plane {
    let c = plane.n.normalize_or_zero().cross(occ_normal.normalize_or_zero()).length();
    if c < COPLANAR_ANGLE {
        crate::plane::Plane { n: plane.n, d: plane.d - band * plane.n.length() }
    } else {
        *plane
    }
}
