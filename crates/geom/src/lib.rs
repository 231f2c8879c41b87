//! Geometry for exact visibility: vectors (glam `DVec3`), planes, Plücker lines, small convex
//! polygons with plane clipping, Lambert's closed-form irradiance, a seeded RNG and the scene BVH.
//!
//! Conventions (stated once, used everywhere):
//! - A Plücker line through `p` then `q` is `(d, m)` with `d = q − p`, `m = p × q` (thesis 1.1.3).
//! - The side operator is `side(a, b) = m_a · d_b + d_a · m_b`; see [`plucker`].
//! - A plane is `n · x + d = 0`; a point is *above* it when `n · x + d > 0`.
//! - Polygons are lists of vertices in order; the normal of a polygon is
//!   `(v1 − v0) × (v2 − v0)` (for a light: the side it emits to).
//!
//! ```
//! use linespace_geom::{DVec3, polygon::Polygon, lambert::irradiance_factor};
//! // A unit square light one unit above a point, facing down: the classic form factor.
//! let light = Polygon::from_slice(&[
//!     DVec3::new(-0.5, 1.0, -0.5), DVec3::new(-0.5, 1.0, 0.5),
//!     DVec3::new(0.5, 1.0, 0.5), DVec3::new(0.5, 1.0, -0.5)]);
//! let e = irradiance_factor(&light, DVec3::ZERO, DVec3::Y);
//! // ∫ cos θ cos θ' / r² dA over the square, by quadrature: 0.752275
//! assert!((e - 0.752275).abs() < 1e-5);
//! ```

pub mod ball;
pub mod bvh;
pub mod lambert;
pub mod merge;
pub mod meshlet;
pub mod plane;
pub mod plucker;
pub mod polygon;
pub mod rng;
pub mod tolerance;
pub mod topology;

pub use glam::DVec3;
