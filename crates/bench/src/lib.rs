//! Benchmark helpers (see `benches/engine.rs` and the `ray_throughput` binary).
