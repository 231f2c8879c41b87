//! An open failure, kept as an ignored test (`cargo test -- --ignored` runs it and it fails):
//! the visibility tree of a multi-point tile misclassifies rays at a point 1e-7 δ from a
//! wall standing on the receiver (where the boundary rule moves a contact point).
//!
//! The tile (tests/data/contact_tile.txt, written from the `coplanar` fuzz target: a plate of
//! merged coplanar polygons above the floor, a tessellated wall standing on it, a soup) spans
//! 5.6 units with δ = 38.3; its source is split by the wall's plane into a sliver 6e-6 wide
//! that holds the point. Rays from that point which meet the wall within 1e-5 are classed as
//! hitting the plate 16 units away (2 % of the hemisphere), so the tile's tree answers
//! 0.7065 where a one-point tree (and a 10⁶-sample Monte Carlo, 0.7270) give 0.7274. The
//! misclassified rays end in a leaf whose depth-culled list lost the wall's front piece; the
//! wall's polygons are here merged quads, and fan-triangulating them hides the failure for
//! this tile, but the triangle model shows the same tile-against-point disagreement (1e-5 to
//! 1e-4) on other fuzzed inputs. The `coplanar` fuzz target therefore compares moved
//! (boundary) queries for range only. See fuzz/open/README.md.

use linespace_geom::polygon::Polygon;
use linespace_geom::DVec3;
use linespace_visibility::ao::hemisphere::Hemisphere;
use linespace_visibility::ao::{AoParams, DepthLimit, VisibilityTree};

fn nums(s: &str) -> Vec<f64> {
    s.split_whitespace().filter_map(|t| t.parse().ok()).collect()
}

fn pts(v: &[f64]) -> Vec<DVec3> {
    v.chunks(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect()
}

#[test]
#[ignore = "open: multi-point AO tile misclassifies rays at a point moved off a touching wall"]
fn tile_tree_agrees_with_one_point_trees_at_a_contact_point() {
    let text = include_str!("data/contact_tile.txt");
    let (mut region, mut occ, mut xs, mut seed) = (Vec::new(), Vec::new(), Vec::new(), 0u64);
    for l in text.lines() {
        if let Some(r) = l.strip_prefix("region ") {
            region = pts(&nums(r));
        } else if let Some(r) = l.strip_prefix("occ ") {
            let v = nums(r);
            occ.push((v[0] as u32, pts(&v[1..])));
        } else if l.starts_with("tile ") {
            let w: Vec<&str> = l.split_whitespace().collect();
            seed = w[7].parse().unwrap();
            let i = w.iter().position(|t| *t == "x").unwrap();
            xs.push(DVec3::new(w[i + 1].parse().unwrap(), w[i + 2].parse().unwrap(), w[i + 3].parse().unwrap()));
        }
    }
    let delta = 38.28125;
    let params = AoParams { delta, falloff: true, depth: DepthLimit::Sphere, weighting: Default::default() };
    let hemi = Hemisphere::new(1);
    let mut tree = VisibilityTree::new(&Polygon::from_slice(&region), DVec3::Y, delta, occ.iter().map(|(i, v)| (*i, v)), seed);
    for x in xs {
        let got = tree.occlusion(x, &params, &hemi);
        let m = 1e-7 * delta;
        let own = Polygon::from_slice(&[x + DVec3::new(-m, 0.0, -m), x + DVec3::new(-m, 0.0, m), x + DVec3::new(m, 0.0, m), x + DVec3::new(m, 0.0, -m)]);
        let want = VisibilityTree::new(&own, DVec3::Y, delta, occ.iter().map(|(i, v)| (*i, v)), seed).occlusion(x, &params, &hemi);
        assert!((got - want).abs() < 1e-6, "at {x}: tile tree {got}, one-point tree {want}");
    }
}
