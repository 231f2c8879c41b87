//! The binary on bad input: a clear error naming the file and the line, element or row, a
//! non-zero exit, no panic trace, and no output file left behind.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_linespace")
}

struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Dir {
        let d = std::env::temp_dir().join(format!("linespace-bad-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }
    fn file(&self, name: &str, text: &[u8]) -> PathBuf {
        let p = self.0.join(name);
        std::fs::File::create(&p).unwrap().write_all(text).unwrap();
        p
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const OBJ: &str = "v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nf 1 2 3 4\n";
const LIGHT: &str = "[[light]]\nvertices = [[-0.5, 2, -0.5], [0.5, 2, -0.5], [0.5, 2, 0.5], [-0.5, 2, 0.5]]\nradiance = 1.0\n";

/// Run `linespace args…`; assert failure with every `needles` in stderr, and no panic.
fn fails(args: &[&str], needles: &[&str]) {
    let out = Command::new(bin()).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "expected failure for {args:?}, stderr: {err}");
    assert!(!err.contains("panicked") && !err.contains("RUST_BACKTRACE"), "panic for {args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr for {args:?} lacks {n:?}: {err}");
    }
}

/// A query file written by the binary's own format expectations (numpy .npz layout).
fn npz(dir: &Dir, name: &str, tri: &[i64], pos: &[[f64; 3]], nrm: &[[f64; 3]], drop: Option<&str>) -> PathBuf {
    fn npy(descr: &str, shape: &str, raw: Vec<u8>) -> Vec<u8> {
        let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend((h.len() as u16).to_le_bytes());
        b.extend(h.as_bytes());
        b.extend(raw);
        b
    }
    let p = dir.path(name);
    let mut z = zip::ZipWriter::new(std::fs::File::create(&p).unwrap());
    let opts = zip::write::FileOptions::default();
    let n = tri.len();
    let arrays = [
        ("triangle", npy("<i8", &format!("({n},)"), tri.iter().flat_map(|v| v.to_le_bytes()).collect())),
        ("position", npy("<f8", &format!("({n}, 3)"), pos.iter().flatten().flat_map(|v| v.to_le_bytes()).collect())),
        ("normal", npy("<f8", &format!("({n}, 3)"), nrm.iter().flatten().flat_map(|v| v.to_le_bytes()).collect())),
    ];
    for (name, bytes) in arrays {
        if Some(name) == drop {
            continue;
        }
        z.start_file(format!("{name}.npy"), opts).unwrap();
        z.write_all(&bytes).unwrap();
    }
    z.finish().unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn missing_and_malformed_scene_files() {
    let d = Dir::new("scene");
    let out = d.path("o.npy");
    let q = npz(&d, "q.npz", &[0], &[[0.0, 0.0, 0.0]], &[[0.0, 1.0, 0.0]], None);
    fails(&["shade", s(&d.path("nope.toml")), "--queries", s(&q), "--out", s(&out)], &["nope.toml"]);
    let bad = d.file("bad.toml", b"mesh = \"m.obj\"\n[[light]]\nvertices = [[0, 1, 0], [1, 1\nradiance = 1\n");
    fails(&["shade", s(&bad), "--queries", s(&q), "--out", s(&out)], &["bad.toml:"]);
    let typo = d.file("typo.toml", format!("mesh = \"m.obj\"\n{LIGHT}radiantce = 2\n").as_bytes());
    d.file("m.obj", OBJ.as_bytes());
    fails(&["shade", s(&typo), "--queries", s(&q), "--out", s(&out)], &["typo.toml:", "radiantce"]);
    let nomesh = d.file("nomesh.toml", format!("mesh = \"absent.obj\"\n{LIGHT}").as_bytes());
    fails(&["shade", s(&nomesh), "--queries", s(&q), "--out", s(&out)], &["absent.obj"]);
    let ext = d.file("ext.toml", format!("mesh = \"m.stl\"\n{LIGHT}").as_bytes());
    d.file("m.stl", b"solid");
    fails(&["shade", s(&ext), "--queries", s(&q), "--out", s(&out)], &["m.stl", "unsupported"]);
    assert!(!out.exists());
}

#[test]
fn malformed_meshes_name_the_line_or_element() {
    let d = Dir::new("mesh");
    let out = d.path("o.npy");
    let q = npz(&d, "q.npz", &[0], &[[0.0, 0.0, 0.0]], &[[0.0, 1.0, 0.0]], None);
    for (name, text, needle) in [
        ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 9\n", "a.obj:4"),
        ("b.obj", "v 0 0 0\nv 1 x 0\n", "b.obj:2"),
        ("c.obj", "v 0 0 0\nv 1 nan 0\n", "non-finite"),
        ("d.obj", "# nothing\n", "no faces"),
        ("h.obj", "v 0 0 0\nv 1 0 0\nv 0 0 1\nv 1e300 0 0\nf 1 2 3\nf 1 2 4\n", "vertex 4 at (1e300"),
        ("e.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 0 1\n", "face 0"),
        ("f.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nend_header\n", "lacks x, y or z"),
    ] {
        d.file(name, text.as_bytes());
        let scene = d.file("s.toml", format!("mesh = \"{name}\"\n{LIGHT}").as_bytes());
        fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&out)], &[name, needle]);
    }
    let gz = d.file("g.obj.gz", b"not gzip at all");
    let _ = gz;
    let scene = d.file("s.toml", format!("mesh = \"g.obj.gz\"\n{LIGHT}").as_bytes());
    fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&out)], &["g.obj.gz"]);
    assert!(!out.exists());
}

#[test]
fn bad_lights_and_cameras() {
    let d = Dir::new("light");
    d.file("m.obj", OBJ.as_bytes());
    let out = d.path("o.npy");
    let q = npz(&d, "q.npz", &[0], &[[0.0, 0.0, 0.0]], &[[0.0, 1.0, 0.0]], None);
    for (light, needle) in [
        ("[[0, 2, 0], [1, 2, 0], [1, 2.5, 1], [0, 2, 1]]", "not planar"),
        ("[[0, 2, 0], [2, 2, 0], [1, 2, 0.3], [1, 2, 2]]", "not convex"),
        ("[[0, 2, 0], [1, 2, 0], [2, 2, 0]]", "zero area"),
        ("[[0, 2, 0], [1, 2, 0]]", "expected 3 or more"),
        // Past the range rays are traced in (an area overflowing f64 said "zero area" before).
        ("[[0, 2, 0], [1e200, 2, 0], [1e200, 2, 1e200], [0, 2, 1e200]]", "vertex 1 at (1e200"),
        ("[[0, 2, 0], [1e13, 2, 0], [1e13, 2, 1e13], [0, 2, 1e13]]", "beyond"),
    ] {
        let scene = d.file("s.toml", format!("mesh = \"m.obj\"\n[[light]]\nvertices = {light}\nradiance = 1\n").as_bytes());
        fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&out)], &["s.toml", "light 0", needle]);
    }
    let cam = d.file(
        "c.toml",
        format!("mesh = \"m.obj\"\n{LIGHT}[camera]\neye = [0, 5, 0]\ntarget = [0, 0, 0]\nup = [0, 1, 0]\nfov_y = 40\nwidth = 8\nheight = 8\n").as_bytes(),
    );
    fails(&["render", s(&cam), "--out", s(&d.path("i.exr"))], &["c.toml", "up is parallel"]);
    for (eye, target, needle) in [("[0, 1, 1e200]", "[0, 0, 0]", "[camera] eye at (0e0, 1e0, 1e200)"), ("[0, 1, 3]", "[0, 0, -1e13]", "[camera] target")] {
        let cam = d.file(
            "c.toml",
            format!("mesh = \"m.obj\"\n{LIGHT}[camera]\neye = {eye}\ntarget = {target}\nup = [0, 1, 0]\nfov_y = 40\nwidth = 8\nheight = 8\n").as_bytes(),
        );
        fails(&["render", s(&cam), "--out", s(&d.path("i.exr"))], &["c.toml", needle, "beyond"]);
    }
    assert!(!d.path("i.exr").exists());
    let ao = d.file("a.toml", format!("mesh = \"m.obj\"\n{LIGHT}[ao]\ndelta = -1\n").as_bytes());
    fails(&["shade", s(&ao), "--queries", s(&q), "--out", s(&out)], &["a.toml", "delta"]);
}

#[test]
fn bad_query_rows_are_named() {
    let d = Dir::new("queries");
    d.file("m.obj", OBJ.as_bytes());
    let scene = d.file("s.toml", format!("mesh = \"m.obj\"\n{LIGHT}").as_bytes());
    let out = d.path("o.npy");
    let ok = [[0.0, 0.0, 0.0]; 3];
    let up = [[0.0, 1.0, 0.0]; 3];
    let q = npz(&d, "q1.npz", &[0, 1, 2], &ok, &up, None);
    fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&out)], &["q1.npz", "row 2", "out of range"]);
    let q = npz(&d, "q2.npz", &[0, 1, 0], &[[0.0; 3], [f64::NAN, 0.0, 0.0], [0.0; 3]], &up, None);
    fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&out)], &["q2.npz", "row 1", "position is not finite"]);
    let q = npz(&d, "q3.npz", &[0, 1, 0], &ok, &[[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0; 3]], None);
    fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&out)], &["q3.npz", "row 2", "normal is zero"]);
    let q = npz(&d, "q4.npz", &[0], &[[0.0; 3]], &[[0.0, 1.0, 0.0]], Some("normal"));
    fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&out)], &["q4.npz", "'normal'"]);
    let q = npz(&d, "q6.npz", &[0, 1, 0], &[[0.0; 3], [0.0; 3], [0.0, 1e300, 0.0]], &up, None);
    fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&out)], &["q6.npz", "row 2: position at", "beyond"]);
    let junk = d.file("q5.npz", b"PK not really");
    fails(&["shade", s(&scene), "--queries", s(&junk), "--out", s(&out)], &["q5.npz"]);
    fails(&["shade", s(&scene), "--queries", s(&d.path("none.npz")), "--out", s(&out)], &["none.npz"]);
    assert!(!out.exists());
    // And a good run writes the output, with no temporary left behind.
    let q = npz(&d, "q6.npz", &[0, 1], &ok[..2], &up[..2], None);
    let st = Command::new(bin()).args(["shade", s(&scene), "--queries", s(&q), "--out", s(&out)]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert!(out.exists());
    let leftovers: Vec<_> = std::fs::read_dir(&d.0).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().contains(".tmp")).collect();
    assert!(leftovers.is_empty());
}

#[test]
fn unwritable_output_is_an_error_not_a_panic() {
    let d = Dir::new("out");
    d.file("m.obj", OBJ.as_bytes());
    let scene = d.file("s.toml", format!("mesh = \"m.obj\"\n{LIGHT}").as_bytes());
    let q = npz(&d, "q.npz", &[0], &[[0.0; 3]], &[[0.0, 1.0, 0.0]], None);
    // The output's folder would have to be inside a file.
    fails(&["shade", s(&scene), "--queries", s(&q), "--out", s(&d.path("m.obj/o.npy"))], &["o.npy"]);
}

#[test]
fn bad_ambient_occlusion_settings() {
    let d = Dir::new("ao");
    d.file("m.obj", OBJ.as_bytes());
    let out = d.path("o.npy");
    let q = npz(&d, "q.npz", &[0], &[[0.0, 0.0, 0.0]], &[[0.0, 1.0, 0.0]], None);
    let plain = d.file("s.toml", format!("mesh = \"m.obj\"\n{LIGHT}").as_bytes());
    // --mode ao with neither an [ao] table nor --delta.
    fails(&["shade", s(&plain), "--mode", "ao", "--queries", s(&q), "--out", s(&out)], &["s.toml", "--delta"]);
    fails(&["shade", s(&plain), "--mode", "ao", "--delta", "0", "--queries", s(&q), "--out", s(&out)], &["--delta", "positive"]);
    fails(&["shade", s(&plain), "--mode", "ao", "--delta", "1", "--hemisphere", "0", "--queries", s(&q), "--out", s(&out)], &["--hemisphere"]);
    fails(&["shade", s(&plain), "--method", "aov", "--queries", s(&q), "--out", s(&out)], &["aov", "--mode ao"]);
    for (table, needle) in [("delta = 1\nhemisphere = 0\n", "hemisphere"), ("delta = 1\ndepth_limit = \"cube\"\n", "depth_limit"), ("delta = inf\n", "delta"), ("delta = 1\nfalof = true\n", "falof")] {
        let scene = d.file("a.toml", format!("mesh = \"m.obj\"\n{LIGHT}[ao]\n{table}").as_bytes());
        fails(&["shade", s(&scene), "--mode", "ao", "--queries", s(&q), "--out", s(&out)], &["a.toml", needle]);
    }
    assert!(!out.exists());
    // A good run: one value per query, in [0, 1].
    let st = Command::new(bin()).args(["shade", s(&plain), "--mode", "ao", "--delta", "1", "--queries", s(&q), "--out", s(&out)]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let bytes = std::fs::read(&out).unwrap();
    assert!(String::from_utf8_lossy(&bytes[..64]).contains("'shape': (1,)"));
}

#[test]
fn bad_scene_formats() {
    let d = Dir::new("formats");
    let out = d.path("o.exr");
    let o = out.to_str().unwrap();
    // Mitsuba XML: malformed, unknown transform, missing mesh, non-planar emitter mesh.
    let x = d.file("a.xml", b"<scene>\n  <shape type=\"obj\">\n</scene>\n");
    fails(&["render", x.to_str().unwrap(), "--out", o], &["a.xml:3", "XML"]);
    let x = d.file("b.xml", b"<scene>\n<shape type=\"rectangle\">\n<transform name=\"to_world\"><shear value=\"1\"/></transform>\n</shape>\n</scene>\n");
    fails(&["render", x.to_str().unwrap(), "--out", o], &["b.xml:3", "shear"]);
    let x = d.file("c.xml", b"<scene>\n<shape type=\"ply\"><string name=\"filename\" value=\"none.ply\"/></shape>\n</scene>\n");
    fails(&["render", x.to_str().unwrap(), "--out", o], &["none.ply"]);
    d.file("bent.obj", b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0.5\nf 1 2 3\nf 1 3 4\n");
    let x = d.file("e.xml", b"<scene>\n<shape type=\"obj\"><string name=\"filename\" value=\"bent.obj\"/>\n<emitter type=\"area\"><float name=\"radiance\" value=\"1\"/></emitter>\n</shape>\n</scene>\n");
    fails(&["render", x.to_str().unwrap(), "--out", o], &["e.xml:3", "not planar"]);
    let x = d.file("f.xml", b"<scene>\n<sensor type=\"perspective\"><float name=\"fov\" value=\"200\"/></sensor>\n</scene>\n");
    fails(&["render", x.to_str().unwrap(), "--out", o], &["f.xml:2", "fov"]);
    // glTF: not JSON, truncated GLB.
    let g = d.file("g.gltf", b"{\"asset\": ");
    fails(&["render", g.to_str().unwrap(), "--mode", "ao", "--delta", "1", "--out", o], &["g.gltf", "not a valid glTF"]);
    let g = d.file("h.glb", b"glTF\x02\x00\x00\x00\xff\x00\x00\x00");
    fails(&["render", h_str(&g), "--mode", "ao", "--delta", "1", "--out", o], &["h.glb"]);
    // TOML: a light naming a material no mesh has; a light with both vertices and material;
    // soft shadows without any light.
    d.file("m.obj", OBJ.as_bytes());
    let t = d.file("t.toml", b"mesh = \"m.obj\"\n[[light]]\nmaterial = \"Lamp\"\nradiance = 1\n");
    fails(&["render", t.to_str().unwrap(), "--out", o], &["t.toml", "light 0", "Lamp"]);
    let t = d.file("u.toml", b"mesh = \"m.obj\"\n[[light]]\nmaterial = \"Lamp\"\nvertices = [[0, 1, 0], [1, 1, 0], [1, 1, 1]]\n");
    fails(&["render", t.to_str().unwrap(), "--out", o], &["u.toml", "not both"]);
    let t = d.file("v.toml", b"mesh = \"m.obj\"\n[camera]\neye = [0, 1, 3]\ntarget = [0, 0, 0]\nup = [0, 1, 0]\nfov_y = 40\nwidth = 8\nheight = 8\n");
    fails(&["render", t.to_str().unwrap(), "--out", o], &["v.toml", "no light"]);
    assert!(!out.exists());
}

fn h_str(p: &Path) -> &str {
    p.to_str().unwrap()
}
