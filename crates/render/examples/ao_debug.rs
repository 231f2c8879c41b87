use linespace_geom::DVec3;
use linespace_geom::polygon::Polygon;
use linespace_scene::Scene;
use linespace_visibility::ao::hemisphere::Hemisphere;
use linespace_visibility::ao::{AoParams, DepthLimit, VisibilityTree};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scene = Scene::load(std::path::Path::new(&a[1])).unwrap();
    let tri: usize = a[2].parse().unwrap();
    let f = |i: usize| a[i].parse::<f64>().unwrap();
    let x = DVec3::new(f(3), f(4), f(5));
    let n = DVec3::new(f(6), f(7), f(8));
    let rings: u32 = a[9].parse().unwrap();
    let delta = f(10);
    let src = scene.triangle(tri);
    let occ: Vec<(u32, [DVec3; 3])> = (0..scene.triangle_count() as u32).filter(|&i| i as usize != tri).map(|i| (i, scene.triangle(i as usize))).collect();
    let mut t = VisibilityTree::new(&Polygon::from_slice(&src), n, delta, occ.into_iter(), 1);

    let p = AoParams { delta, falloff: false, depth: DepthLimit::Sphere };
    let h = Hemisphere::new(rings);
    println!("ao {}", t.occlusion(x, &p, &h));

    println!("{:?}", t.stats());
}
