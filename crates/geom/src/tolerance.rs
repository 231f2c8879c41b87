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
