//! The per-light × per-triangle framework (thesis Section 2.4, Algorithm 6) for point queries:
//! queries are grouped by the triangle they lie on (and the side their normal picks), each
//! group gets one occlusion tree per light, built lazily by its own points in the order given
//! and freed when they are done; groups are shaded in parallel. Also the stochastic baseline
//! (shadow rays through the same BVH) and the statistics of a run; and ambient occlusion
//! ([`ao`]) in the same framework with the visibility tree of Chapter 3.

pub mod ao;
pub mod ao_direct;
pub mod bake;
pub mod boolean;
pub use linespace_visibility::ao::DepthLimit;
pub mod camera;
mod cluster;
pub mod direct;
#[cfg(linespace_embree)]
pub mod embree;
pub mod image;
pub mod limit;
pub mod plan;
pub mod shaft;
pub mod shade;
pub mod stats;
pub mod stochastic;
#[cfg(test)]
mod test_util;
pub mod warm;

pub use shade::{shade, visible_light, Method, Occluders, Progress, Query, ShadeOptions};
pub use stats::ShadeStats;

/// Whether the stochastic baselines trace rays with Embree 3 (found at build time) rather than
/// the BVH.
pub const EMBREE: bool = cfg!(linespace_embree);
