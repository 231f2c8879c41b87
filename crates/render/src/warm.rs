//! Warm trees: occlusion trees kept between runs (the frames of a camera path), so that a
//! frame pays only for its new points and its new trees.
//!
//! Trees belong to (light, receiving triangle, side) and do not depend on the camera. A run
//! that is given a [`Warm`] takes the tree of such a key from the cache when it has one, queries
//! it with the frame's points (growing it further), and puts it back. Only the trees of
//! receivers that are not tiled, not clustered and see the whole light are kept: theirs is the
//! one tree a key always gets (its occluders are the shaft from the light to the whole
//! triangle, its seed that of the cold tree), whatever the frame's points.
//!
//! Values: a warm tree answers with the same exact visible fragments, cut by the planes of a
//! tree grown by more points, so the irradiance agrees with a cold run to rounding (not bit for
//! bit: the fragments' cuts, and so the last bits of their Lambert sums, depend on the tree's
//! history). A sequence of warm runs is deterministic: a tree's history is the sequence of its
//! key's points over the frames, which depends neither on the thread count nor on how the
//! receivers are partitioned over workers, as long as every key stays with one cache (sticky
//! partitions) and no tree is dropped for the byte budget (counted in `evicted_budget`).
//!
//! Eviction: a tree unused for more than `keep_frames` frames is dropped (deterministic);
//! past `budget_bytes` the least recently used trees go first (then the results depend on
//! what else the cache holds).

use linespace_visibility::occlusion::OcclusionTree;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// A warm tree's key: (light, triangle, side of the triangle).
pub type WarmKey = (u32, u32, u8);

/// Counters of a tree cache (`--stats`: `warm`).
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq, Eq)]
pub struct WarmStats {
    /// The frame the cache is at.
    pub frame: u64,
    /// Trees taken from the cache and queried again (cumulative).
    pub reused: u64,
    /// Trees built for a key the cache did not hold (cumulative).
    pub built: u64,
    /// Trees dropped because they were unused for more than `keep_frames` frames.
    pub evicted_age: u64,
    /// Trees dropped because the cache passed its byte budget (least recently used first).
    pub evicted_budget: u64,
    /// Times the cache was emptied because the engine options changed.
    pub cleared: u64,
    /// Trees held now, and their bytes.
    pub trees: usize,
    pub bytes: usize,
    /// The limits.
    pub keep_frames: u64,
    pub budget_bytes: usize,
}

struct Entry {
    tree: OcclusionTree,
    last_frame: u64,
    bytes: usize,
}

struct State {
    frame: u64,
    config: Option<u64>,
    trees: HashMap<WarmKey, Entry>,
    bytes: usize,
    stats: WarmStats,
}

/// Trees kept across runs, shared by the threads of a run (see the module documentation).
pub struct TreeCache {
    state: Mutex<State>,
}

/// A run's use of a cache: the cache and the frame the run belongs to (runs of the same frame,
/// e.g. the parts of a frame sent to one worker, do not advance it).
#[derive(Clone)]
pub struct Warm {
    pub cache: Arc<TreeCache>,
    pub frame: u64,
}

impl std::fmt::Debug for Warm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Warm {{ frame: {} }}", self.frame)
    }
}

/// The default byte budget of a cache: a quarter of the machine's memory (1 GiB when unknown).
pub fn default_warm_budget() -> usize {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| m.lines().find(|l| l.starts_with("MemTotal:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<usize>().ok()))
        .map_or(1 << 30, |kb| kb * 1024 / 4)
}

/// Frames a tree may go unused before it is dropped, by default.
pub const DEFAULT_KEEP_FRAMES: u64 = 2;

impl TreeCache {
    pub fn new(keep_frames: u64, budget_bytes: usize) -> TreeCache {
        let stats = WarmStats { keep_frames, budget_bytes, ..Default::default() };
        TreeCache { state: Mutex::new(State { frame: 0, config: None, trees: HashMap::new(), bytes: 0, stats }) }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Start (or continue) frame `frame` for engine options with fingerprint `config`: a
    /// different fingerprint empties the cache; a later frame drops the trees unused for more
    /// than `keep_frames` frames.
    pub fn begin_frame(&self, frame: u64, config: u64) {
        let mut s = self.lock();
        if s.config != Some(config) {
            if s.config.is_some() && !s.trees.is_empty() {
                s.stats.cleared += 1;
            }
            s.trees.clear();
            s.bytes = 0;
            s.config = Some(config);
        }
        if frame > s.frame {
            s.frame = frame;
            let keep = s.stats.keep_frames;
            let old: Vec<WarmKey> = s.trees.iter().filter(|(_, e)| e.last_frame + keep < frame).map(|(k, _)| *k).collect();
            for k in old {
                if let Some(e) = s.trees.remove(&k) {
                    s.bytes -= e.bytes;
                    s.stats.evicted_age += 1;
                }
            }
        }
    }

    /// The tree of `key`, taken out of the cache (None: build one and count it as built).
    pub(crate) fn take(&self, key: WarmKey) -> Option<OcclusionTree> {
        let mut s = self.lock();
        match s.trees.remove(&key) {
            Some(e) => {
                s.bytes -= e.bytes;
                s.stats.reused += 1;
                Some(e.tree)
            }
            None => {
                s.stats.built += 1;
                None
            }
        }
    }

    /// Put a tree back, used in the current frame; past the budget the least recently used
    /// trees go (ties broken by key, so that the choice is deterministic).
    pub(crate) fn put(&self, key: WarmKey, tree: OcclusionTree) {
        let bytes = tree.bytes();
        let mut s = self.lock();
        let frame = s.frame;
        s.bytes += bytes;
        if let Some(old) = s.trees.insert(key, Entry { tree, last_frame: frame, bytes }) {
            s.bytes -= old.bytes;
        }
        let budget = s.stats.budget_bytes;
        if s.bytes > budget {
            let mut order: Vec<(u64, WarmKey)> = s.trees.iter().map(|(k, e)| (e.last_frame, *k)).collect();
            order.sort_unstable();
            for (_, k) in order {
                if s.bytes <= budget {
                    break;
                }
                if let Some(e) = s.trees.remove(&k) {
                    s.bytes -= e.bytes;
                    s.stats.evicted_budget += 1;
                }
            }
        }
    }

    /// Drop every tree.
    pub fn clear(&self) {
        let mut s = self.lock();
        s.trees.clear();
        s.bytes = 0;
    }

    pub fn stats(&self) -> WarmStats {
        let s = self.lock();
        WarmStats { frame: s.frame, trees: s.trees.len(), bytes: s.bytes, ..s.stats }
    }
}
