//! Shadow rays through Embree 3 (Intel's ray-tracing kernels, Debian's `libembree-dev`), built
//! when `build.rs` finds the library (or the `embree` feature demands it): the stochastic
//! baseline then traces with the reference CPU ray tracer itself, so that a slow baseline cannot
//! flatter the exact method. Only the entry points the baseline needs are declared (Embree 3.13
//! ABI); the library is linked by `build.rs`.

use glam::DVec3;
use std::ffi::c_void;

#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct RtcRay {
    org: [f32; 3],
    tnear: f32,
    dir: [f32; 3],
    time: f32,
    tfar: f32,
    mask: u32,
    id: u32,
    flags: u32,
}

#[repr(C, align(16))]
struct RtcHit {
    ng: [f32; 3],
    u: f32,
    v: f32,
    prim_id: u32,
    geom_id: u32,
    inst_id: [u32; 1],
}

/// Embree 3's `RTCRayHit` (80 bytes, 16-byte aligned).
#[repr(C, align(16))]
struct RtcRayHit {
    ray: RtcRay,
    hit: RtcHit,
}

#[repr(C)]
struct RtcIntersectContext {
    flags: u32,
    filter: *const c_void,
    inst_id: [u32; 1],
}

extern "C" {
    fn rtcNewDevice(config: *const std::ffi::c_char) -> *mut c_void;
    fn rtcReleaseDevice(device: *mut c_void);
    fn rtcNewScene(device: *mut c_void) -> *mut c_void;
    fn rtcReleaseScene(scene: *mut c_void);
    fn rtcSetSceneBuildQuality(scene: *mut c_void, quality: u32);
    fn rtcNewGeometry(device: *mut c_void, kind: u32) -> *mut c_void;
    fn rtcSetNewGeometryBuffer(geom: *mut c_void, kind: u32, slot: u32, format: u32, stride: usize, count: usize) -> *mut c_void;
    fn rtcCommitGeometry(geom: *mut c_void);
    fn rtcAttachGeometry(scene: *mut c_void, geom: *mut c_void) -> u32;
    fn rtcReleaseGeometry(geom: *mut c_void);
    fn rtcCommitScene(scene: *mut c_void);
    fn rtcOccluded1(scene: *mut c_void, ctx: *mut RtcIntersectContext, ray: *mut RtcRay);
    fn rtcIntersect1(scene: *mut c_void, ctx: *mut RtcIntersectContext, rayhit: *mut RtcRayHit);
}

const RTC_GEOMETRY_TYPE_TRIANGLE: u32 = 0;
const RTC_BUFFER_TYPE_INDEX: u32 = 0;
const RTC_BUFFER_TYPE_VERTEX: u32 = 1;
const RTC_FORMAT_UINT3: u32 = 0x5003;
const RTC_FORMAT_FLOAT3: u32 = 0x9003;
const RTC_BUILD_QUALITY_HIGH: u32 = 2;
const RTC_INVALID_GEOMETRY_ID: u32 = u32::MAX;

/// A committed Embree scene of the triangles (one geometry, triangle `i` = primitive `i`).
pub struct EmbreeScene {
    device: *mut c_void,
    scene: *mut c_void,
}

// Embree's committed scenes are safe to query from several threads at once.
unsafe impl Send for EmbreeScene {}
unsafe impl Sync for EmbreeScene {}

impl EmbreeScene {
    pub fn new(tris: &[[DVec3; 3]]) -> Option<EmbreeScene> {
        // SAFETY: the buffers are allocated by Embree with the sizes given and filled in full
        // before the geometry is committed; handles are released in Drop.
        unsafe {
            let device = rtcNewDevice(std::ptr::null());
            if device.is_null() {
                return None;
            }
            let scene = rtcNewScene(device);
            rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
            if !tris.is_empty() {
                let geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
                let n = tris.len();
                let vb = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, 3 * n) as *mut f32;
                let ib = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, n) as *mut u32;
                if vb.is_null() || ib.is_null() {
                    rtcReleaseGeometry(geom);
                    rtcReleaseScene(scene);
                    rtcReleaseDevice(device);
                    return None;
                }
                let vb = std::slice::from_raw_parts_mut(vb, 9 * n);
                let ib = std::slice::from_raw_parts_mut(ib, 3 * n);
                for (i, t) in tris.iter().enumerate() {
                    for (k, v) in t.iter().enumerate() {
                        vb[9 * i + 3 * k..9 * i + 3 * k + 3].copy_from_slice(&v.as_vec3().to_array());
                        ib[3 * i + k] = (3 * i + k) as u32;
                    }
                }
                rtcCommitGeometry(geom);
                rtcAttachGeometry(scene, geom);
                rtcReleaseGeometry(geom);
            }
            rtcCommitScene(scene);
            Some(EmbreeScene { device, scene })
        }
    }

    /// Whether the segment `origin + t·dir`, `t ∈ (tmin, tmax)`, meets any triangle.
    #[inline]
    pub fn occluded(&self, origin: [f32; 3], dir: [f32; 3], tmin: f32, tmax: f32) -> bool {
        let mut ray = RtcRay { org: origin, tnear: tmin, dir, time: 0.0, tfar: tmax, mask: u32::MAX, id: 0, flags: 0 };
        let mut ctx = RtcIntersectContext { flags: 0, filter: std::ptr::null(), inst_id: [RTC_INVALID_GEOMETRY_ID] };
        // SAFETY: valid scene handle; ray and context live for the call.
        unsafe { rtcOccluded1(self.scene, &mut ctx, &mut ray) };
        ray.tfar < 0.0
    }
}

impl EmbreeScene {
    /// The nearest hit `t` of the segment `origin + t·dir`, `t ∈ (tmin, tmax)`.
    #[inline]
    pub fn closest(&self, origin: [f32; 3], dir: [f32; 3], tmin: f32, tmax: f32) -> Option<f32> {
        let ray = RtcRay { org: origin, tnear: tmin, dir, time: 0.0, tfar: tmax, mask: u32::MAX, id: 0, flags: 0 };
        let hit = RtcHit { ng: [0.0; 3], u: 0.0, v: 0.0, prim_id: RTC_INVALID_GEOMETRY_ID, geom_id: RTC_INVALID_GEOMETRY_ID, inst_id: [RTC_INVALID_GEOMETRY_ID] };
        let mut rh = RtcRayHit { ray, hit };
        let mut ctx = RtcIntersectContext { flags: 0, filter: std::ptr::null(), inst_id: [RTC_INVALID_GEOMETRY_ID] };
        // SAFETY: valid scene handle; the aligned ray-hit and the context live for the call.
        unsafe { rtcIntersect1(self.scene, &mut ctx, &mut rh) };
        (rh.hit.geom_id != RTC_INVALID_GEOMETRY_ID).then_some(rh.ray.tfar)
    }
}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: handles created in `new`, released once.
        unsafe {
            rtcReleaseScene(self.scene);
            rtcReleaseDevice(self.device);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use linespace_geom::bvh::SceneBvh;
    use linespace_geom::rng::SplitMix64;

    #[test]
    fn embree_and_bvh_agree_on_random_segments() {
        let mut rng = SplitMix64::new(3);
        let tris: Vec<[DVec3; 3]> = (0..300)
            .map(|_| {
                let c = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 4.0;
                let mut v = || c + DVec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5);
                [v(), v(), v()]
            })
            .collect();
        let e = EmbreeScene::new(&tris).expect("embree device");
        let b = SceneBvh::build(&tris);
        let (mut same, mut n) = (0, 0);
        for _ in 0..20000 {
            let o = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 4.0;
            let d = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 4.0 - o;
            let (of, df) = (o.as_vec3(), d.as_vec3());
            let a = e.occluded(of.to_array(), df.to_array(), 1e-5, 1.0 - 1e-5);
            let c = b.occluded(of.into(), df.into(), 1e-5, 1.0 - 1e-5, u32::MAX);
            let t_e = e.closest(of.to_array(), df.to_array(), 1e-5, 1.0 - 1e-5);
            let t_b = b.closest_hit(of.into(), df.into(), 1e-5, 1.0 - 1e-5).map(|h| h.t);
            let close = match (t_e, t_b) {
                (Some(p), Some(q)) => (p - q).abs() < 1e-4,
                (None, None) => true,
                _ => false,
            };
            same += (a == c && close && a == t_e.is_some()) as usize;
            n += 1;
        }
        // Both are single precision; segments grazing an edge may differ.
        assert!(same as f64 >= 0.999 * n as f64, "{same} of {n} agree");
    }
}
