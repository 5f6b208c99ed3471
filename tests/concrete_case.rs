//! Bonded concrete in case files (lattice, bonds, anchors, validation, time step) and the
//! abrasion-depth map (hand-built γ_f patterns, SVG, CSV), and the bundled concrete_rain case.

use std::f64::consts::PI;
use std::path::Path;

use cdema::backend::Snapshot;
use cdema::case::{self, concrete};
use cdema::dem::types::Sphere;
use cdema::output::abrasion::{self, DepthMap};
use cdema::scene::Scene;
use cdema::Error;
use serde_json::{json, Value};

const FILE: &str = "slab.json";
const R: f64 = 0.005;

/// A 5 × 4 × 3 lattice of r_c = 5 mm anchored on z−, no other spheres.
fn base() -> Value {
    json!({
        "domain": { "min": [0, 0, 0], "max": [0.2, 0.2, 0.2] },
        "time": { "dt": "auto", "steps": 10 },
        "materials": [
            { "name": "concrete", "density": 2300 },
            { "name": "gravel", "density": 2650 },
            { "name": "steel", "rigid": true }
        ],
        "default_contact": { "k_n": 1e4, "restitution": 0.5, "friction": 0.5 },
        "concrete": {
            "material": "concrete",
            "radius": R,
            "youngs_modulus": 3e7,
            "softening_note": "test slab",
            "regions": [ { "min": [0, 0, 0], "max": [0.05, 0.04, 0.03], "anchor_faces": ["z-"] } ]
        }
    })
}

fn parse(v: &Value) -> cdema::Result<Scene> {
    case::parse_str(&v.to_string(), Path::new(FILE))
}

fn ok(v: &Value) -> Scene {
    parse(v).unwrap_or_else(|e| panic!("expected a valid case, got: {e}"))
}

/// Expect `Error::Case` in FILE at `path`; return the message.
fn err_at(v: &Value, path: &str) -> String {
    match parse(v) {
        Ok(_) => panic!("expected an error at {path}, the case parsed"),
        Err(e) => {
            let shown = e.to_string();
            match &e {
                Error::Case { file, path: p, .. } => {
                    assert_eq!(file, Path::new(FILE), "{shown}");
                    assert_eq!(p, path, "wrong JSON path in: {shown}");
                }
                other => panic!("expected Error::Case, got {other:?}"),
            }
            assert!(shown.starts_with(FILE), "{shown}");
            shown
        }
    }
}

fn with(mut v: Value, ptr: &str, x: Value) -> Value {
    let (parent, key) = ptr.rsplit_once('/').unwrap();
    let t = if parent.is_empty() {
        &mut v
    } else {
        v.pointer_mut(parent).unwrap()
    };
    match t {
        Value::Object(o) => {
            o.insert(key.to_string(), x);
        }
        Value::Array(a) => {
            let i = key.parse::<usize>().unwrap();
            if i == a.len() {
                a.push(x)
            } else {
                a[i] = x
            }
        }
        _ => panic!("bad pointer {ptr}"),
    }
    v
}

fn sep(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
}

#[test]
fn lattice_and_bond_counts_of_one_region() {
    let s = ok(&base());
    let c = s.concrete.as_ref().expect("concrete");
    assert_eq!(s.spheres.len(), 60);
    assert_eq!(s.bodies.len(), 60);
    let sphere_bonds: Vec<_> = c.bonds.iter().filter(|b| b.b.is_some()).collect();
    let anchors: Vec<_> = c.bonds.iter().filter(|b| b.b.is_none()).collect();
    assert_eq!(sphere_bonds.len(), 4 * 4 * 3 + 5 * 3 * 3 + 5 * 4 * 2);
    assert_eq!(anchors.len(), 20);
    for b in &anchors {
        let z = s.bodies[s.spheres[b.a].body].position[2];
        assert!((z - R).abs() < 1e-12, "anchor of sphere {} at z = {z}", b.a);
    }
    let mut seen = std::collections::BTreeSet::new();
    for b in &sphere_bonds {
        let j = b.b.unwrap();
        assert!(b.a < j);
        assert!(seen.insert((b.a, j)), "duplicate bond {:?}", b);
        let d = sep(s.bodies[b.a].position, s.bodies[j].position);
        let mut axes = 0;
        for k in 0..3 {
            if (d[k].abs() - 2.0 * R).abs() < 1e-12 {
                axes += 1;
            } else {
                assert!(d[k].abs() < 1e-12, "bond {:?}: separation {d:?}", b);
            }
        }
        assert_eq!(axes, 1);
    }
    // Lattice positions, one-sphere bodies of the concrete material.
    for (k, sp) in s.spheres.iter().enumerate() {
        assert_eq!(sp.material, c.material);
        assert_eq!(sp.radius, R);
        assert_eq!(s.bodies[k].sphere_count, 1);
        assert_eq!(s.bodies[k].first_sphere, k);
        let p = s.bodies[k].position;
        let (i, j, l) = (k % 5, (k / 5) % 4, k / 20);
        let want = [
            R + 2.0 * R * i as f64,
            R + 2.0 * R * j as f64,
            R + 2.0 * R * l as f64,
        ];
        for a in 0..3 {
            assert!(
                (p[a] - want[a]).abs() < 1e-12,
                "sphere {k}: {p:?} vs {want:?}"
            );
        }
    }
    // Defaults.
    assert_eq!(c.radius, R);
    assert_eq!(c.youngs_modulus, 3e7);
    assert_eq!(c.shear_ratio, 0.2);
    assert_eq!(c.tensile_strength, 2.7e6);
    assert_eq!(c.shear_failure, None);
    assert_eq!(c.cw, 1.11e-7);
    assert!(!c.concrete_contacts_feed);
    assert_eq!(c.map_cell, 0.01);
    assert_eq!(c.bond_capacity, 7);
    assert!((c.map_min[0]).abs() < 1e-15 && (c.map_min[1]).abs() < 1e-15);
    assert!((c.map_max[0] - 0.05).abs() < 1e-12 && (c.map_max[1] - 0.04).abs() < 1e-12);
    assert_eq!(s.beta, 1.0);
}

#[test]
fn optional_fields_and_poisson_rule() {
    let mut v = base();
    let c = v["concrete"].as_object_mut().unwrap();
    c.insert("poisson".into(), json!(0.2));
    c.insert("tensile_strength".into(), json!(3e6));
    c.insert(
        "shear_failure".into(),
        json!({ "cohesion": 5e6, "friction": 0.6 }),
    );
    c.insert("cw".into(), json!(2e-7));
    c.insert("concrete_contacts_feed".into(), json!(true));
    c.insert("map_cell".into(), json!(0.005));
    c.insert("bond_capacity".into(), json!(9));
    v["beta"] = json!(4800);
    let s = ok(&v);
    let c = s.concrete.unwrap();
    assert!((c.shear_ratio - (1.0 - 0.8) / 1.2).abs() < 1e-15);
    assert!((c.shear_ratio - concrete::shear_ratio_from_poisson(0.2)).abs() == 0.0);
    assert_eq!(c.tensile_strength, 3e6);
    assert_eq!(c.shear_failure, Some((5e6, 0.6)));
    assert_eq!(c.cw, 2e-7);
    assert!(c.concrete_contacts_feed);
    assert_eq!(c.map_cell, 0.005);
    assert_eq!(c.bond_capacity, 9);
    assert_eq!(s.beta, 4800.0);
}

#[test]
fn bonds_across_touching_regions_only() {
    let mut v = base();
    v["concrete"]["regions"] = json!([
        { "min": [0, 0, 0], "max": [0.02, 0.02, 0.01] },
        { "min": [0.02, 0, 0], "max": [0.04, 0.02, 0.01], "anchor_faces": ["x+", "x+"] },
        { "min": [0.1, 0, 0], "max": [0.12, 0.02, 0.01] }
    ]);
    let s = ok(&v);
    let c = s.concrete.as_ref().unwrap();
    assert_eq!(s.spheres.len(), 12);
    let ss: Vec<(usize, usize)> = c
        .bonds
        .iter()
        .filter_map(|b| b.b.map(|j| (b.a, j)))
        .collect();
    // 4 inside each region, 2 across the touching pair, none to the far region.
    assert_eq!(ss.len(), 4 + 4 + 4 + 2);
    let cross: Vec<_> = ss
        .iter()
        .filter(|(a, b)| *a < 4 && (4..8).contains(b))
        .collect();
    assert_eq!(cross.len(), 2);
    for &&(a, b) in &cross {
        let d = sep(s.bodies[a].position, s.bodies[b].position);
        assert!(
            (d[0] - 2.0 * R).abs() < 1e-12 && d[1].abs() < 1e-12,
            "{d:?}"
        );
    }
    assert!(!ss.iter().any(|(a, b)| *a < 8 && *b >= 8));
    // x+ of the second region (listed twice): 2 anchors.
    let anchors: Vec<usize> = c
        .bonds
        .iter()
        .filter(|b| b.b.is_none())
        .map(|b| b.a)
        .collect();
    assert_eq!(anchors, vec![5, 7]);
    // Bond list sorted by (a, b), foundation last.
    let keys: Vec<(usize, usize)> = c
        .bonds
        .iter()
        .map(|b| (b.a, b.b.unwrap_or(usize::MAX)))
        .collect();
    let mut sorted = keys.clone();
    sorted.sort();
    assert_eq!(keys, sorted);
    assert!((c.map_max[0] - 0.12).abs() < 1e-12);
}

#[test]
fn concrete_after_other_spheres_and_before_feeds() {
    let mut v = base();
    v["spheres"] = json!([{ "position": [0.1, 0.1, 0.1], "radius": 0.006, "material": "gravel" }]);
    v["templates"] = json!([{ "name": "ball", "kind": "sphere" }]);
    v["feeds"] = json!([{
        "region": { "min": [0.0, 0.0, 0.15], "max": [0.2, 0.2, 0.2] },
        "rate": 1e-4, "end": 0.01, "templates": [["ball", 1]], "size": 0.01, "material": "gravel"
    }]);
    v["time"] = json!({ "dt": 1e-5, "end": 0.01 });
    let s = ok(&v);
    let c = s.concrete.as_ref().unwrap();
    assert_eq!(s.spheres[0].material, 1);
    let conc: Vec<usize> = (0..s.spheres.len())
        .filter(|&k| s.spheres[k].material == c.material)
        .collect();
    assert_eq!(conc, (1..61).collect::<Vec<_>>());
    assert!(s.bodies.len() > 61);
    for b in &s.bodies[..61] {
        assert_eq!(b.insert_step, 0);
    }
    for b in &s.bodies[61..] {
        assert!(b.insert_step > 0);
    }
    assert!(c
        .bonds
        .iter()
        .all(|b| (1..61).contains(&b.a) && b.b.is_none_or(|j| (1..61).contains(&j))));
    assert_eq!(c.bonds.iter().filter(|b| b.b.is_some()).count(), 133);
}

#[test]
fn bond_enters_time_step_and_neighbour_defaults() {
    let s = ok(&base());
    let m = 2300.0 * 4.0 / 3.0 * PI * R.powi(3);
    let kn = 3e7 * 4.0 * R * R / (2.0 * R);
    let w = (kn / (m / 2.0)).sqrt();
    // The bond (k_n = 3e5 N/m) is much stiffer than the contacts (1e4 N/m).
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    assert!(
        rel(s.time.dt_stable, 2.0 / (w * 12f64.sqrt())) < 1e-12,
        "{:?}",
        s.time
    );
    assert!(rel(s.time.dt, PI / w / 20.0) < 1e-12, "{:?}", s.time);
    assert!(rel(s.time.contact_time_min, PI / w) < 1e-12);
    let e = case::timestep::bond_estimate(3e7, R, m, 0.2);
    assert!(rel(e.omega_max, w) < 1e-12 && rel(e.contact_time, PI / w) < 1e-12);
    // Neighbours: default skin 0.2 r_c sees the 6 face neighbours; capacity 24.
    assert_eq!(concrete::lattice_neighbors(R, 0.2 * R), 6);
    assert_eq!(concrete::lattice_neighbors(R, 0.9 * R), 18);
    assert_eq!(concrete::lattice_neighbors(R, 1.5 * R), 26);
    assert!((s.neighbor.skin - 0.2 * R).abs() < 1e-15);
    assert_eq!(s.neighbor.capacity, 24);
    // A large skin raises the default capacity; too few explicit slots are an error.
    let v = with(base(), "/neighbor", json!({ "skin": 1.5 * R }));
    assert_eq!(ok(&v).neighbor.capacity, 26 + 18);
    let v = with(
        base(),
        "/neighbor",
        json!({ "skin": 1.5 * R, "capacity": 24 }),
    );
    let m = err_at(&v, "neighbor.capacity");
    assert!(
        m.contains("26 lattice neighbours") && m.contains("at least 27"),
        "{m}"
    );
    // A softer bond leaves the contact rule in charge.
    let v = with(base(), "/concrete/youngs_modulus", json!(1e3));
    let s2 = ok(&v);
    assert!(
        s2.time.dt > s.time.dt * 3.0,
        "{} vs {}",
        s2.time.dt,
        s.time.dt
    );
}

#[test]
fn validation_errors_name_file_and_path() {
    let c = |ptr: &str, x: Value| with(base(), &format!("/concrete/{ptr}"), x);
    let m = err_at(&c("radius", json!(0)), "concrete.radius");
    assert!(m.contains("expected > 0"), "{m}");
    err_at(&c("radius", json!(-0.01)), "concrete.radius");
    let m = err_at(
        &c("regions/0/max", json!([0.05, 0.04, 0.3])),
        "concrete.regions[0].max",
    );
    assert!(m.contains("outside the domain"), "{m}");
    let m = err_at(
        &c("regions/0/min", json!([-0.01, 0, 0])),
        "concrete.regions[0].min",
    );
    assert!(m.contains("outside the domain"), "{m}");
    let m = err_at(
        &c("regions/0/max", json!([0.05, 0.04, 0.008])),
        "concrete.regions[0].max",
    );
    assert!(m.contains("too thin for one layer"), "{m}");
    err_at(
        &c("regions/0/max", json!([0.05, 0.04, 0.0])),
        "concrete.regions[0].max",
    );
    let m = err_at(
        &c("regions/0/anchor_faces", json!(["z-", "z"])),
        "concrete.regions[0].anchor_faces[1]",
    );
    assert!(m.contains("unknown face `z`"), "{m}");
    let m = err_at(&c("bond_capacity", json!(5)), "concrete.bond_capacity");
    assert!(m.contains("expected at least 6"), "{m}");
    err_at(&c("bond_capacity", json!(0)), "concrete.bond_capacity");
    assert_eq!(
        ok(&c("bond_capacity", json!(6)))
            .concrete
            .unwrap()
            .bond_capacity,
        6
    );
    let m = err_at(
        &c("tensile_strength", json!(-1)),
        "concrete.tensile_strength",
    );
    assert!(m.contains("expected ≥ 0"), "{m}");
    err_at(
        &c("shear_failure", json!({ "cohesion": -1, "friction": 0.5 })),
        "concrete.shear_failure.cohesion",
    );
    err_at(
        &c(
            "shear_failure",
            json!({ "cohesion": 1e6, "friction": -0.5 }),
        ),
        "concrete.shear_failure.friction",
    );
    err_at(&c("cw", json!(-1e-7)), "concrete.cw");
    err_at(&c("map_cell", json!(0)), "concrete.map_cell");
    err_at(&c("youngs_modulus", json!(-1)), "concrete.youngs_modulus");
    err_at(&c("poisson", json!(0.3)), "concrete.poisson");
    err_at(&c("shear_ratio", json!(-0.1)), "concrete.shear_ratio");
    let v = with(
        c("poisson", json!(0.2)),
        "/concrete/shear_ratio",
        json!(0.3),
    );
    assert!(err_at(&v, "concrete").contains("both shear_ratio and poisson"));
    err_at(&c("regions", json!([])), "concrete.regions");
    let m = err_at(&c("material", json!("granite")), "concrete.material");
    assert!(m.contains("unknown material"), "{m}");
    // Softening needs a reason.
    let mut v = base();
    v["concrete"]
        .as_object_mut()
        .unwrap()
        .remove("softening_note");
    let m = err_at(&v, "concrete.youngs_modulus");
    assert!(m.contains("softening_note"), "{m}");
    v["concrete"]
        .as_object_mut()
        .unwrap()
        .remove("youngs_modulus");
    assert_eq!(ok(&v).concrete.unwrap().youngs_modulus, 30e9);
    // Unknown fields.
    let m = err_at(&c("colour", json!("grey")), "concrete.colour");
    assert!(m.contains("unknown field"), "{m}");
    let m = err_at(
        &c("regions/0/anchor", json!(["z-"])),
        "concrete.regions[0].anchor",
    );
    assert!(m.contains("unknown field"), "{m}");
}

#[test]
fn overlaps_with_spheres_walls_regions_and_feeds() {
    // A gravel sphere inside the slab.
    let v = with(
        base(),
        "/spheres",
        json!([{ "position": [0.025, 0.02, 0.015], "radius": 0.005, "material": "gravel" }]),
    );
    let m = err_at(&v, "concrete.regions[0]");
    assert!(m.contains("overlaps sphere 0 (spheres[0])"), "{m}");
    // Resting on top is fine.
    let v = with(
        base(),
        "/spheres",
        json!([{ "position": [0.025, 0.02, 0.035], "radius": 0.005, "material": "gravel" }]),
    );
    ok(&v);
    // A wall cutting the slab; a floor under it is fine.
    let v = with(
        base(),
        "/walls",
        json!([{ "kind": "plane", "point": [0, 0, 0.01], "normal": [0, 0, 1], "material": "steel" }]),
    );
    let m = err_at(&v, "concrete.regions[0]");
    assert!(m.contains("overlaps wall 0"), "{m}");
    let v = with(
        base(),
        "/walls",
        json!([{ "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "steel" }]),
    );
    ok(&v);
    // Two regions overlapping each other.
    let v = with(
        base(),
        "/concrete/regions/1",
        json!({ "min": [0.01, 0, 0], "max": [0.06, 0.04, 0.03] }),
    );
    let m = err_at(&v, "concrete.regions[1]");
    assert!(m.contains("overlaps that of concrete.regions[0]"), "{m}");
    // The concrete material may not be used by other spheres or feeds.
    let v = with(
        base(),
        "/spheres",
        json!([{ "position": [0.1, 0.1, 0.1], "radius": 0.005, "material": "concrete" }]),
    );
    let m = err_at(&v, "concrete.material");
    assert!(m.contains("also used by spheres[0]"), "{m}");
    let mut v = base();
    v["templates"] = json!([{ "name": "ball", "kind": "sphere" }]);
    v["feeds"] = json!([{
        "region": { "min": [0.0, 0.0, 0.02], "max": [0.2, 0.2, 0.2] },
        "rate": 1e-4, "end": 0.01, "templates": [["ball", 1]], "size": 0.01, "material": "gravel"
    }]);
    v["time"] = json!({ "dt": 1e-5, "end": 0.01 });
    let m = err_at(&v, "feeds[0].region");
    assert!(m.contains("overlaps the concrete"), "{m}");
}

#[test]
fn bond_capacity_seven_needed_across_an_anchored_face() {
    // The top face of a 3×3×3 block is anchored and a 3×3×1 layer sits on it: the top centre
    // sphere has 6 face bonds and a foundation bond.
    let mut v = base();
    v["concrete"]["regions"] = json!([
        { "min": [0, 0, 0], "max": [0.03, 0.03, 0.03], "anchor_faces": ["z+"] },
        { "min": [0, 0, 0.03], "max": [0.03, 0.03, 0.04] }
    ]);
    let s = ok(&v);
    let c = s.concrete.as_ref().unwrap();
    assert_eq!(s.spheres.len(), 36);
    // 3×3×4 lattice: 2·3·4 + 3·2·4 + 3·3·3 = 75 bonds, 9 anchors.
    assert_eq!(c.bonds.iter().filter(|b| b.b.is_some()).count(), 75);
    assert_eq!(c.bonds.iter().filter(|b| b.b.is_none()).count(), 9);
    let v = with(v, "/concrete/bond_capacity", json!(6));
    let m = err_at(&v, "concrete.bond_capacity");
    assert!(
        m.contains("has 7 bonds") && m.contains("expected at least 7"),
        "{m}"
    );
}

// ---- depth map ----

fn sphere_at(p: [f64; 3], r: f64, body: u32, material: u32) -> Sphere {
    let hi = p.map(|x| x as f32);
    let lo = [0, 1, 2].map(|k| (p[k] - hi[k] as f64) as f32);
    Sphere {
        pos_r: [hi[0], hi[1], hi[2], r as f32],
        pos_lo: [lo[0], lo[1], lo[2], 0.0],
        ids: [body, material, 1, 0],
        ..Default::default()
    }
}

fn snapshot(s: &Scene) -> Snapshot {
    Snapshot {
        spheres: s
            .spheres
            .iter()
            .map(|sp| {
                sphere_at(
                    s.bodies[sp.body].position,
                    sp.radius,
                    sp.body as u32,
                    sp.material as u32,
                )
            })
            .collect(),
        ..Default::default()
    }
}

/// One 10 × 10 layer of r_c = 5 mm on the floor, map cell `cell`.
fn layer(cell: f64) -> Scene {
    let mut v = base();
    v["concrete"]["regions"] =
        json!([{ "min": [0, 0, 0], "max": [0.1, 0.1, 0.01], "anchor_faces": ["z-"] }]);
    v["concrete"]["map_cell"] = json!(cell);
    let s = ok(&v);
    assert_eq!(s.spheres.len(), 100);
    s
}

/// Volume of a concrete sphere of radius r, m³.
fn vol(r: f64) -> f64 {
    4.0 / 3.0 * PI * r.powi(3)
}

#[test]
fn depth_of_one_worn_and_one_plucked_sphere() {
    let s = layer(0.01);
    let snap = snapshot(&s);
    let n = s.spheres.len();
    let mut gamma = vec![0.0; n];
    let mut plucked = vec![false; n];
    let worn = 4 * 10 + 3; // cell (3, 4)
    let gone = 2 * 10 + 6; // cell (6, 2)
    gamma[worn] = 0.5;
    let m = abrasion::depth_map(&s, &snap, &snap, &gamma, &plucked);
    assert_eq!((m.nx, m.ny), (10, 10));
    assert_eq!(m.cell, 0.01);
    assert_eq!((m.x0, m.y0), (0.0, 0.0));
    // MODEL.md §2: Σ γ_f V over the column's face (2 r_c)² = (π/3) γ_f r_c; cells = columns.
    let worn_depth = PI / 3.0 * 0.5 * R;
    for j in 0..10 {
        for i in 0..10 {
            let want = if (i, j) == (3, 4) { worn_depth } else { 0.0 };
            let q = j * 10 + i;
            assert!((m.depth[q] - want).abs() < 1e-12, "cell ({i}, {j}): {} vs {want}", m.depth[q]);
            assert!((m.area[q] - 1e-4).abs() < 1e-16, "cell ({i}, {j}) covered {}", m.area[q]);
            let want_r = if (i, j) == (3, 4) { 0.5 * R } else { 0.0 };
            assert!((m.radius_depth[q] - want_r).abs() < 1e-9, "radius measure ({i}, {j})");
        }
    }
    assert!((m.max - worn_depth).abs() < 1e-12);
    assert!((m.mean - worn_depth / 100.0).abs() < 1e-14);

    plucked[gone] = true;
    let m = abrasion::depth_map(&s, &snap, &snap, &gamma, &plucked);
    // A plucked sphere counts its whole volume: V / (2 r_c)² = (π/3) r_c.
    assert!((m.at(6, 2) - PI / 3.0 * R).abs() < 1e-12, "{}", m.at(6, 2));
    assert!((m.at(3, 4) - worn_depth).abs() < 1e-12);
    assert!((m.max - PI / 3.0 * R).abs() < 1e-12);
    assert!((m.mean - 1.5 * PI / 3.0 * R / 100.0).abs() < 1e-14);
    // Radius measure of a plucked sphere of a single layer: down to its initial bottom.
    assert!((m.radius_depth[2 * 10 + 6] - 2.0 * R).abs() < 1e-9);
    let others: f64 = (0..100).filter(|&q| q != worn && q != gone).map(|q| m.depth[q].abs()).sum();
    assert!(others < 1e-15);

    let v = vol(R);
    let av = abrasion::abraded_volume(&s, &gamma, &plucked);
    assert!((av - 1.5 * v).abs() < 1e-18, "{av}");
    assert!((m.integral() - av).abs() < 1e-12 * av, "∫ depth dA {} vs {av}", m.integral());
    gamma[gone] = 0.3; // a plucked sphere counts once, whole
    assert!((abrasion::abraded_volume(&s, &gamma, &plucked) - 1.5 * v).abs() < 1e-18);
}

#[test]
fn depth_of_one_sphere_on_a_fine_grid_fills_its_column() {
    let s = layer(0.0025);
    let snap = snapshot(&s);
    let n = s.spheres.len();
    let mut gamma = vec![0.0; n];
    let plucked = vec![false; n];
    let k = 4 * 10 + 3;
    gamma[k] = 0.5;
    let c = s.bodies[k].position;
    let m = abrasion::depth_map(&s, &snap, &snap, &gamma, &plucked);
    assert_eq!((m.nx, m.ny), (40, 40));
    for j in 0..40 {
        for i in 0..40 {
            let (x, y) = m.center(i, j);
            // The column's face is the 2 r_c square about its axis: 4 × 4 cells of 2.5 mm.
            let inside = (x - c[0]).abs() < R && (y - c[1]).abs() < R;
            let want = if inside { PI / 3.0 * 0.5 * R } else { 0.0 };
            assert!((m.at(i, j) - want).abs() < 1e-12, "cell ({i}, {j}): {} vs {want}", m.at(i, j));
        }
    }
    assert!((m.mean - PI / 3.0 * 0.5 * R / 100.0).abs() < 1e-14);
}

/// A two-layer slab 0.1 × 0.08 m of radius r (anchored on z−), map cell `cell`.
fn slab(r: f64, cell: f64) -> Scene {
    let mut v = base();
    v["concrete"]["radius"] = json!(r);
    v["concrete"]["regions"] = json!([{ "min": [0, 0, 0], "max": [0.1, 0.08, 4.0 * r], "anchor_faces": ["z-"] }]);
    v["concrete"]["map_cell"] = json!(cell);
    ok(&v)
}

/// Issue 12 §5: uniform γ_f on the top layer reads (π/3) γ_f r_c in every fully covered cell
/// (and the radius measure γ_f r_c) for r_c ∈ {2.5, 5, 10} mm, map cells of 5–20 mm and grids
/// shifted by fractions of a cell; and ∫ depth dA is the abraded volume, also for a random
/// pattern with plucked spheres.
#[test]
fn uniform_top_layer_wear_reads_pi_over_3_gamma_r_on_any_grid() {
    let g = 0.5;
    let mut seed = 7u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for r in [0.0025, 0.005, 0.01] {
        for cell in [0.005, 0.0075, 0.01, 0.015, 0.02] {
            for off in [0.0, 0.37, 0.5] {
                let mut s = slab(r, cell);
                let c = s.concrete.as_mut().unwrap();
                c.map_min = [c.map_min[0] - off * cell, c.map_min[1] - 0.61 * off * cell];
                let snap = snapshot(&s);
                let n = s.spheres.len();
                let top: Vec<bool> = s.bodies.iter().map(|b| b.position[2] > 2.0 * r).collect();
                let gamma: Vec<f64> = top.iter().map(|&t| if t { g } else { 0.0 }).collect();
                let plucked = vec![false; n];
                let m = abrasion::depth_map(&s, &snap, &snap, &gamma, &plucked);
                let want = PI / 3.0 * g * r;
                let full: Vec<usize> = (0..m.depth.len()).filter(|&q| m.area[q] >= cell * cell * (1.0 - 1e-9)).collect();
                assert!(!full.is_empty());
                let worst = full.iter().map(|&q| (m.depth[q] / want - 1.0).abs()).fold(0.0, f64::max);
                let worst_r = full.iter().map(|&q| (m.radius_depth[q] / (g * r) - 1.0).abs()).fold(0.0, f64::max);
                let av = abrasion::abraded_volume(&s, &gamma, &plucked);
                let ierr = (m.integral() / av - 1.0).abs();
                // Random γ_f everywhere and a few plucked spheres: the same identity.
                let gamma2: Vec<f64> = (0..n).map(|_| rnd()).collect();
                let plucked2: Vec<bool> = (0..n).map(|_| rnd() < 0.05).collect();
                let m2 = abrasion::depth_map(&s, &snap, &snap, &gamma2, &plucked2);
                let av2 = abrasion::abraded_volume(&s, &gamma2, &plucked2);
                let ierr2 = (m2.integral() / av2 - 1.0).abs();
                eprintln!(
                    "r_c {:4.1} mm, cell {:4.1} mm, offset {off:.2} cell: {} full cells, depth/((π/3) γ r_c) − 1 ≤ {worst:.1e}, \
                     radius/(γ r_c) − 1 ≤ {worst_r:.1e}, ∫depth dA / V − 1 = {ierr:.1e} (uniform), {ierr2:.1e} (random)",
                    r * 1e3,
                    cell * 1e3,
                    full.len()
                );
                // The issue asks 1 %; the measure is exact up to rounding (measured ≤ 1e-14).
                assert!(worst < 1e-2 && worst_r < 1e-2, "r {r} cell {cell} offset {off}: {worst:e}, {worst_r:e}");
                assert!(ierr < 1e-6 && ierr2 < 1e-6, "∫ depth dA off by {ierr:e} / {ierr2:e}");
                assert!((m.mean - av / (0.1 * 0.08)).abs() < 1e-9 * m.mean, "mean = V / covered area");
            }
        }
    }
}

/// Issue 12 §5: the depth is continuous as γ_f passes 1, where (MODEL.md §2) the sphere loses
/// its bonds and counts as plucked; the paper's radius measure jumps there by r_c (a second
/// layer shows up).
#[test]
fn depth_is_continuous_as_gamma_passes_one() {
    let s = slab(R, 0.01);
    let snap = snapshot(&s);
    let n = s.spheres.len();
    let k = s.bodies.iter().position(|b| b.position[2] > 2.0 * R).unwrap() + 3 * 10 + 4;
    let (cx, cy) = (s.bodies[k].position[0], s.bodies[k].position[1]);
    let cell_of = |m: &DepthMap| ((cy / m.cell) as usize) * m.nx + (cx / m.cell) as usize;
    let at = |g: f64, pl: bool| {
        let mut gamma = vec![0.0; n];
        let mut plucked = vec![false; n];
        gamma[k] = g;
        plucked[k] = pl;
        let m = abrasion::depth_map(&s, &snap, &snap, &gamma, &plucked);
        let q = cell_of(&m);
        (m.depth[q], m.radius_depth[q])
    };
    let eps = 1e-9;
    let (below, below_r) = at(1.0 - eps, false);
    let (gone, gone_r) = at(1.0, true);
    eprintln!("γ_f = 1 − 1e-9: depth {below:e} m, radius {below_r:e} m; plucked: depth {gone:e} m, radius {gone_r:e} m");
    assert!((gone - PI / 3.0 * R).abs() < 1e-15);
    assert!((gone - below).abs() <= 1.01 * eps * PI / 3.0 * R, "jump {:e}", gone - below);
    assert!((at(1.0, false).0 - gone).abs() < 1e-15, "γ_f = 1 before and after the bonds broke");
    // The paper's radius measure: r_c just below 1, 2 r_c (the lower sphere's top) once plucked.
    assert!((below_r - R).abs() < 1e-8 && (gone_r - 2.0 * R).abs() < 1e-8);
}

#[test]
fn stacked_regions_share_columns_or_are_refused() {
    let mut v = base();
    // Upper region shifted by a whole lattice step: one set of columns.
    v["concrete"]["regions"] = json!([
        { "min": [0, 0, 0], "max": [0.05, 0.04, 0.01], "anchor_faces": ["z-"] },
        { "min": [0.01, 0, 0.01], "max": [0.04, 0.04, 0.02] }
    ]);
    let s = ok(&v);
    let n = s.spheres.len();
    let snap = snapshot(&s);
    let gamma = vec![0.25; n];
    let m = abrasion::depth_map(&s, &snap, &snap, &gamma, &vec![false; n]);
    // Cell (2, 1) has two spheres in its column, cell (0, 1) one.
    assert!((m.at(2, 1) - 2.0 * PI / 3.0 * 0.25 * R).abs() < 1e-12, "{}", m.at(2, 1));
    assert!((m.at(0, 1) - PI / 3.0 * 0.25 * R).abs() < 1e-12);
    let av = abrasion::abraded_volume(&s, &gamma, &vec![false; n]);
    assert!((m.integral() / av - 1.0).abs() < 1e-12);
    // Shifted by half a step: the columns would overlap.
    let v = with(v, "/concrete/regions/1/min", json!([0.015, 0, 0.01]));
    let msg = err_at(&v, "concrete.regions[1].min");
    assert!(msg.contains("not a multiple of 2 r_c") && msg.contains("concrete.regions[0]"), "{msg}");
}

/// Minimal XML well-formedness: declaration, balanced tags, quoted attributes, no bare `<`/`&`.
fn assert_well_formed(x: &str) {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = x.trim_start();
    assert!(rest.starts_with("<?xml"), "no XML declaration");
    let end = rest.find("?>").unwrap();
    rest = &rest[end + 2..];
    let mut roots = 0;
    while let Some(lt) = rest.find('<') {
        let text = &rest[..lt];
        assert!(!text.contains('>'), "stray > in text {text:?}");
        for (i, _) in text.match_indices('&') {
            let t = &text[i..];
            assert!(
                ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
                    .iter()
                    .any(|e| t.starts_with(e)),
                "bare & in {text:?}"
            );
        }
        if !text.trim().is_empty() {
            assert!(!stack.is_empty(), "text outside the root: {text:?}");
        }
        let gt = rest[lt..].find('>').expect("unclosed tag") + lt;
        let tag = &rest[lt + 1..gt];
        assert!(!tag.contains('<'), "< inside tag {tag:?}");
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else {
            let self_closing = tag.ends_with('/');
            let body = tag.trim_end_matches('/');
            let name = body.split_whitespace().next().expect("empty tag");
            // Attributes: name="value" pairs.
            let mut attrs = body[name.len()..].trim();
            while !attrs.is_empty() {
                let eq = attrs
                    .find('=')
                    .unwrap_or_else(|| panic!("attribute without value in {tag:?}"));
                assert!(
                    attrs[eq + 1..].starts_with('"'),
                    "unquoted attribute in {tag:?}"
                );
                let close = attrs[eq + 2..].find('"').expect("unterminated attribute") + eq + 2;
                attrs = attrs[close + 1..].trim_start();
            }
            if stack.is_empty() {
                roots += 1;
            }
            if !self_closing {
                stack.push(name.to_string());
            }
        }
        rest = &rest[gt + 1..];
    }
    assert!(rest.trim().is_empty());
    assert!(stack.is_empty(), "unclosed {stack:?}");
    assert_eq!(roots, 1);
}

fn worn_map() -> (Scene, DepthMap) {
    let s = layer(0.01);
    let snap = snapshot(&s);
    let n = s.spheres.len();
    // A wear pattern: a groove along y = 0.05 growing with x, and one plucked sphere.
    let gamma: Vec<f64> = (0..n)
        .map(|k| {
            let (i, j) = (k % 10, k / 10);
            if j == 4 || j == 5 {
                0.1 * i as f64
            } else {
                0.02 * ((i + j) % 3) as f64
            }
        })
        .collect();
    let mut plucked = vec![false; n];
    plucked[55] = true;
    let m = abrasion::depth_map(&s, &snap, &snap, &gamma, &plucked);
    (s, m)
}

#[test]
fn svg_is_well_formed_with_every_cell_and_isolines() {
    let (_, m) = worn_map();
    let dir = std::env::temp_dir().join(format!("cdema-concrete-svg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("depth.svg");
    m.write_svg(&p).unwrap();
    let svg = std::fs::read_to_string(&p).unwrap();
    assert_well_formed(&svg);
    assert_eq!(svg.matches("class=\"cell\"").count(), m.nx * m.ny);
    let iso = svg.matches("class=\"iso\"").count();
    assert!((4..=8).contains(&iso), "{iso} iso-line levels");
    assert!(svg.contains("x (m)") && svg.contains("y (m)") && svg.contains("depth (mm)"));
    assert!(
        svg.contains(">0.05<") || svg.contains(">0.04<"),
        "x tick labels in metres"
    );
    assert!(svg.matches("class=\"bar\"").count() >= 16);
    std::fs::remove_dir_all(&dir).ok();
    // Iso-lines: every segment end lies on the level (linear interpolation between centres).
    let level = m.max / 3.0;
    let segs = m.isoline(level);
    assert!(!segs.is_empty());
    for ((x1, y1), (x2, y2)) in segs {
        for (x, y) in [(x1, y1), (x2, y2)] {
            let fi = (x - m.x0) / m.cell - 0.5;
            let fj = (y - m.y0) / m.cell - 0.5;
            let (i, j) = (fi.floor() as usize, fj.floor() as usize);
            let (ti, tj) = (fi - i as f64, fj - j as f64);
            let v = if ti.abs() < 1e-9 {
                m.at(i, j) + tj * (m.at(i, (j + 1).min(m.ny - 1)) - m.at(i, j))
            } else {
                m.at(i, j) + ti * (m.at((i + 1).min(m.nx - 1), j) - m.at(i, j))
            };
            assert!(
                (v - level).abs() < 1e-9 * m.max.max(1e-3),
                "({x}, {y}): {v} vs {level}"
            );
        }
    }
}

#[test]
fn csv_round_trips() {
    let (_, m) = worn_map();
    let dir = std::env::temp_dir().join(format!("cdema-concrete-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("depth.csv");
    m.write_csv(&p).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x_m,y_m,depth_m,radius_depth_m,area_m2"));
    let rows: Vec<[f64; 5]> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 5, "{l}");
            [v[0], v[1], v[2], v[3], v[4]]
        })
        .collect();
    assert_eq!(rows.len(), m.nx * m.ny);
    for j in 0..m.ny {
        for i in 0..m.nx {
            let r = rows[j * m.nx + i];
            assert_eq!((r[0], r[1]), m.center(i, j));
            assert_eq!(r[2], m.at(i, j));
            assert_eq!((r[3], r[4]), (m.radius_depth[j * m.nx + i], m.area[j * m.nx + i]));
        }
    }
    assert_eq!(rows.iter().map(|r| r[2]).fold(0.0, f64::max), m.max);
}

#[test]
fn bundled_concrete_rain_parses() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/concrete_rain.json");
    let s = case::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let c = s.concrete.as_ref().expect("concrete");
    let nc = s
        .spheres
        .iter()
        .filter(|sp| sp.material == c.material)
        .count();
    assert!((2000..=4000).contains(&nc), "{nc} concrete spheres");
    assert_eq!(c.radius, 0.005);
    assert!(c.youngs_modulus < 30e9, "the case softens E");
    assert!((s.beta - 4800.0).abs() < 1.0);
    assert!((c.map_max[0] - c.map_min[0] - 0.3).abs() < 1e-9);
    assert!((c.map_max[1] - c.map_min[1] - 0.2).abs() < 1e-9);
    // Concrete bodies contiguous, feed bodies (if any) last.
    let first = s
        .spheres
        .iter()
        .position(|sp| sp.material == c.material)
        .unwrap();
    assert!(s.spheres[first..first + nc]
        .iter()
        .all(|sp| sp.material == c.material));
    let mut fed = false;
    for b in &s.bodies {
        if b.insert_step > 0 {
            fed = true;
        } else {
            assert!(!fed, "an initial body after a feed body");
        }
    }
    assert!(s.time.dt > 1e-6, "dt {} s", s.time.dt);
}
