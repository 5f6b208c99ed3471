//! Case-file parsing and validation: every error class names the file and the JSON path;
//! bundled cases parse; generators are deterministic; the time-step rule matches hand values.

use std::path::{Path, PathBuf};

use cdema::case::{self, timestep};
use cdema::dem::types::{DAMP_GAMMA, DAMP_RESTITUTION, MODEL_HERTZ, MODEL_LINEAR};
use cdema::scene::{Scene, WallShape};
use cdema::Error;
use serde_json::{json, Value};

const FILE: &str = "my_case.json";

/// A small valid SI case: two spheres in a box with a floor.
fn base() -> Value {
    json!({
        "name": "t",
        "domain": { "min": [0, 0, 0], "max": [1, 1, 1] },
        "time": { "dt": "auto", "steps": 100 },
        "materials": [
            { "name": "glass", "density": 2500, "youngs_modulus": 6e10, "poisson": 0.22 },
            { "name": "steel", "density": 7800, "rigid": true }
        ],
        "default_contact": { "k_n": 1e5, "restitution": 0.5, "friction": 0.4 },
        "spheres": [
            { "position": [0.5, 0.5, 0.5], "radius": 0.01, "material": "glass" },
            { "position": [0.6, 0.5, 0.5], "radius": 0.01, "material": "glass" }
        ],
        "walls": [
            { "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 2], "material": "steel" }
        ]
    })
}

fn parse(v: &Value) -> cdema::Result<Scene> {
    case::parse_str(&v.to_string(), Path::new(FILE))
}

fn ok(v: &Value) -> Scene {
    match parse(v) {
        Ok(s) => s,
        Err(e) => panic!("expected a valid case, got: {e}"),
    }
}

/// Parse, expect `Error::Case` at `path`, return the Display text.
fn err_at(v: &Value, path: &str) -> String {
    err_text_at(&v.to_string(), path)
}

fn err_text_at(text: &str, path: &str) -> String {
    match case::parse_str(text, Path::new(FILE)) {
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
            assert!(shown.contains(FILE), "{shown}");
            assert!(shown.contains(path), "{shown}");
            assert_eq!(e.exit_code(), 2);
            shown
        }
    }
}

/// Set the value at JSON pointer `ptr`, creating the last key of an object when absent.
fn set(v: &mut Value, ptr: &str, x: Value) {
    let (parent, key) = ptr.rsplit_once('/').unwrap_or(("", ptr));
    let target = if parent.is_empty() {
        Some(&mut *v)
    } else {
        v.pointer_mut(parent)
    };
    match target {
        Some(Value::Object(o)) => {
            o.insert(key.to_string(), x);
        }
        Some(other) => {
            *other
                .pointer_mut(&format!("/{key}"))
                .unwrap_or_else(|| panic!("no {ptr}")) = x
        }
        None => panic!("no {parent}"),
    }
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("case_errors_{name}"));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cases_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cases")
}

#[test]
fn base_case_is_valid() {
    let s = ok(&base());
    assert_eq!(s.spheres.len(), 2);
    assert_eq!(s.bodies.len(), 2);
    assert_eq!(s.materials.len(), 2);
    assert_eq!(s.pairs.len(), 4);
    assert_eq!(s.steps, 100);
    match s.walls[0].shape {
        WallShape::Plane { normal, .. } => assert_eq!(normal, [0.0, 0.0, 1.0]),
        _ => panic!("plane expected"),
    }
    let b = &s.bodies[0];
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-6;
    assert!((b.mass - m).abs() < 1e-12 * m);
    assert!((b.inertia[0] - 0.4 * m * 1e-4).abs() < 1e-12);
    assert_eq!(b.orientation, [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(s.output.frame_every, 2);
    assert_eq!(s.output.series_every, 1);
    assert!((s.neighbor.skin - 0.002).abs() < 1e-15);
    assert_eq!(s.neighbor.capacity, 24);
    assert_eq!(s.blowup.check_every, 100);
    assert_eq!(s.blowup.dissipation_drop, 0.02);
    let p = s.pair(0, 1);
    assert_eq!(p.model, MODEL_LINEAR);
    assert_eq!(p.damping, DAMP_RESTITUTION);
    assert_eq!(p.clip, 1);
    assert!((p.kt as f64 - 1e5 * 2.0 / 7.0).abs() < 0.1);
    assert!((p.damp as f64 - timestep::zeta_from_restitution(0.5)).abs() < 1e-6);
}

#[test]
fn blowup_limits_are_checked() {
    for (field, bad, says) in [
        ("max_overlap_ratio", json!(1.5), "expected 0 < ratio ≤ 1"),
        ("energy_growth", json!(0), "expected > 0"),
        ("dissipation_drop", json!(-0.1), "expected > 0"),
        ("check_every", json!(0), "expected ≥ 1"),
    ] {
        let mut v = base();
        set(&mut v, "/blowup", json!({ field: bad }));
        let msg = err_at(&v, &format!("blowup.{field}"));
        assert!(msg.contains(says), "{msg}");
    }
    let mut v = base();
    set(&mut v, "/blowup", json!({"dissipation_drop": 0.1}));
    assert_eq!(ok(&v).blowup.dissipation_drop, 0.1);
}

#[test]
fn invalid_json_reports_line_and_column() {
    let text = "{\n  \"name\": \"x\",\n  \"domain\": { \"min\": [0, 0, 0] \"max\": [1, 1, 1] }\n}";
    let m = err_text_at(text, "domain.min");
    assert!(m.contains("invalid JSON"), "{m}");
    assert!(m.contains("line 3"), "{m}");
    assert!(m.contains("column"), "{m}");
}

#[test]
fn unknown_fields_list_expected_ones() {
    let mut v = base();
    set(&mut v, "/spheres/1/colour", json!("red"));
    let m = err_at(&v, "spheres[1].colour");
    assert!(
        m.contains("unknown field `colour`") && m.contains("expected one of"),
        "{m}"
    );

    let mut v = base();
    set(&mut v, "/time/stepz", json!(3));
    err_at(&v, "time.stepz");

    let mut v = base();
    set(&mut v, "/extra", json!(1));
    err_at(&v, "extra");
}

#[test]
fn missing_required_fields() {
    let mut v = base();
    v.as_object_mut().unwrap().remove("domain");
    let m = err_at(&v, "domain");
    assert!(m.contains("missing field `domain`"), "{m}");

    let mut v = base();
    v["spheres"][0].as_object_mut().unwrap().remove("radius");
    err_at(&v, "spheres[0].radius");

    let mut v = base();
    v["walls"][0].as_object_mut().unwrap().remove("normal");
    err_at(&v, "walls[0].normal");

    let mut v = base();
    v["default_contact"].as_object_mut().unwrap().remove("k_n");
    err_at(&v, "default_contact.k_n");
}

#[test]
fn wrong_types_and_variants() {
    let mut v = base();
    set(&mut v, "/spheres/0/radius", json!("big"));
    err_at(&v, "spheres[0].radius");

    let mut v = base();
    set(&mut v, "/time/dt", json!("fast"));
    let m = err_at(&v, "time.dt");
    assert!(m.contains("auto"), "{m}");

    let mut v = base();
    set(&mut v, "/units", json!("imperial"));
    err_at(&v, "units");

    let mut v = base();
    set(&mut v, "/walls/0/kind", json!("cylinder"));
    let m = err_at(&v, "walls[0].kind");
    assert!(m.contains("cylinder") && m.contains("`rectangle`"), "{m}");

    let mut v = base();
    v["walls"][0].as_object_mut().unwrap().remove("kind");
    err_at(&v, "walls[0].kind");

    let mut v = base();
    v["walls"].as_array_mut().unwrap().push(
        json!({ "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1],
                                      "material": "steel", "colour": 1 }),
    );
    err_at(&v, "walls[1].colour");
}

#[test]
fn non_positive_radius_density_modulus() {
    for r in [0.0, -0.01] {
        let mut v = base();
        set(&mut v, "/spheres/1/radius", json!(r));
        err_at(&v, "spheres[1].radius");
    }
    let mut v = base();
    set(&mut v, "/materials/0/density", json!(0));
    err_at(&v, "materials[0].density");

    let mut v = base();
    set(&mut v, "/spheres/0/density", json!(-3));
    err_at(&v, "spheres[0].density");

    let mut v = base();
    set(&mut v, "/materials/0/youngs_modulus", json!(-1e9));
    err_at(&v, "materials[0].youngs_modulus");
}

#[test]
fn poisson_restitution_friction_ranges() {
    for nu in [0.5, -1.5, 0.7] {
        let mut v = base();
        set(&mut v, "/materials/0/poisson", json!(nu));
        let m = err_at(&v, "materials[0].poisson");
        assert!(m.contains("expected"), "{m}");
    }
    for e in [0.0, -0.2, 1.5] {
        let mut v = base();
        set(&mut v, "/default_contact/restitution", json!(e));
        err_at(&v, "default_contact.restitution");
    }
    let mut v = base();
    set(&mut v, "/default_contact/friction", json!(-0.1));
    err_at(&v, "default_contact.friction");

    let mut v = base();
    set(&mut v, "/default_contact/gamma_n", json!(10));
    err_at(&v, "default_contact");
}

#[test]
fn unknown_material_names() {
    let mut v = base();
    set(&mut v, "/spheres/0/material", json!("gold"));
    let m = err_at(&v, "spheres[0].material");
    assert!(m.contains("gold") && m.contains("glass"), "{m}");

    let mut v = base();
    set(&mut v, "/walls/0/material", json!("gold"));
    err_at(&v, "walls[0].material");

    let mut v = base();
    set(
        &mut v,
        "/contacts",
        json!([{ "materials": ["glass", "gold"], "k_n": 1e4 }]),
    );
    err_at(&v, "contacts[0].materials[1]");

    let mut v = base();
    set(&mut v, "/materials/1/name", json!("glass"));
    err_at(&v, "materials[1].name");
}

#[test]
fn too_many_materials_and_walls() {
    let mut v = base();
    let mats: Vec<Value> = (0..9)
        .map(|i| json!({ "name": format!("m{i}"), "density": 1000 }))
        .collect();
    set(&mut v, "/materials", Value::Array(mats));
    err_at(&v, "materials");

    let mut v = base();
    let walls: Vec<Value> = (0..17)
        .map(|i| {
            json!({ "kind": "plane", "point": [0, 0, -(i as f64)], "normal": [0, 0, 1], "material": "steel" })
        })
        .collect();
    set(&mut v, "/walls", Value::Array(walls));
    err_at(&v, "walls");
}

#[test]
fn min_not_below_max() {
    let mut v = base();
    set(&mut v, "/domain/max", json!([1, 0, 1]));
    err_at(&v, "domain.max");

    let mut v = base();
    set(
        &mut v,
        "/walls/0",
        json!({ "kind": "box", "min": [0.2, 0.2, 0.2], "max": [0.3, 0.1, 0.3], "material": "steel" }),
    );
    err_at(&v, "walls[0].max");

    let mut v = base();
    set(
        &mut v,
        "/generators",
        json!([{ "kind": "random_pack", "region": { "min": [0, 0, 0], "max": [0, 1, 1] },
                 "count": 3, "radius": 0.01, "material": "glass" }]),
    );
    err_at(&v, "generators[0].region.max");
}

#[test]
fn wall_geometry_checks() {
    let mut v = base();
    set(&mut v, "/walls/0/normal", json!([0, 0, 0]));
    err_at(&v, "walls[0].normal");

    let mut v = base();
    set(
        &mut v,
        "/walls/0",
        json!({ "kind": "rectangle", "center": [0.5, 0.5, 0.1], "half_u": [0.1, 0, 0],
                "half_v": [0.1, 0.1, 0], "material": "steel" }),
    );
    err_at(&v, "walls[0].half_v");
    set(&mut v, "/walls/0/half_v", json!([0, 0, 0]));
    err_at(&v, "walls[0].half_v");
}

#[test]
fn initial_overlaps() {
    // 1e-5 m overlap of 0.01 m spheres (0.1 %): allowed.
    let mut v = base();
    set(&mut v, "/spheres/1/position", json!([0.51999, 0.5, 0.5]));
    ok(&v);
    // 1e-3 m (10 %): error naming both spheres.
    set(&mut v, "/spheres/1/position", json!([0.519, 0.5, 0.5]));
    let m = err_at(&v, "spheres[1].position");
    assert!(m.contains("sphere 1") && m.contains("sphere 0"), "{m}");
    // Into the floor.
    let mut v = base();
    set(&mut v, "/spheres/0/position", json!([0.5, 0.5, 0.005]));
    let m = err_at(&v, "spheres[0].position");
    assert!(m.contains("wall 0"), "{m}");
}

#[test]
fn spheres_outside_domain() {
    let mut v = base();
    set(&mut v, "/spheres/1/position", json!([0.5, 1.5, 0.5]));
    let m = err_at(&v, "spheres[1].position");
    assert!(m.contains("outside the domain"), "{m}");
}

#[test]
fn time_step_errors() {
    for dt in [0.0, -1e-5] {
        let mut v = base();
        set(&mut v, "/time/dt", json!(dt));
        err_at(&v, "time.dt");
    }
    let mut v = base();
    set(&mut v, "/time/dt", json!(1e-3));
    let m = err_at(&v, "time.dt");
    assert!(
        m.contains("exceeds the stability limit") && m.contains("auto"),
        "{m}"
    );
    set(&mut v, "/time/allow_unstable", json!(true));
    let s = ok(&v);
    assert_eq!(s.time.dt, 1e-3);
    assert!(!s.time.auto);

    let mut v = base();
    set(&mut v, "/time/end", json!(1.0));
    err_at(&v, "time");

    let mut v = base();
    set(&mut v, "/time/steps", json!(0));
    err_at(&v, "time.steps");
}

#[test]
fn no_spheres() {
    let mut v = base();
    set(&mut v, "/spheres", json!([]));
    let m = err_at(&v, "spheres");
    assert!(m.contains("no spheres"), "{m}");
}

#[test]
fn csv_missing_and_malformed() {
    let dir = tmp_dir("csv");
    let case_path = dir.join(FILE);
    let mut v = base();
    v.as_object_mut().unwrap().remove("spheres");
    set(
        &mut v,
        "/sphere_files",
        json!([{ "path": "nope.csv", "material": "glass" }]),
    );
    let run = |v: &Value| case::parse_str(&v.to_string(), &case_path);
    let e = run(&v).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(
        e.contains(FILE) && e.contains("sphere_files[0].path") && e.contains("nope.csv"),
        "{e}"
    );

    std::fs::write(
        dir.join("bad.csv"),
        "# comment\nid,diameter,density,x,y,z\n1,0.02,2500,0.5,0.5,0.5\n2,0.02,2500,0.6,zz,0.5\n",
    )
    .unwrap();
    set(&mut v, "/sphere_files/0/path", json!("bad.csv"));
    let e = run(&v).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(
        e.contains(FILE)
            && e.contains("sphere_files[0]")
            && e.contains("bad.csv line 4, column 5 (`y`)"),
        "{e}"
    );

    std::fs::write(dir.join("bad.csv"), "id,diameter,x,y\n1,0.02,0.5,0.5\n").unwrap();
    let e = run(&v).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("sphere_files[0]") && e.contains("`z`"), "{e}");

    std::fs::write(dir.join("bad.csv"), "id,diameter,x,y,z\n1,0.02,0.5,0.5\n").unwrap();
    let e = run(&v).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("sphere_files[0]") && e.contains("line 2"), "{e}");

    std::fs::write(
        dir.join("good.csv"),
        "id,diameter,x,y,z,vx,vy,vz\n# c\n1,20,500,500,500,0,0,-1000\n2,20,600,500,500,0,0,0\n",
    )
    .unwrap();
    set(
        &mut v,
        "/sphere_files/0",
        json!({ "path": "good.csv", "material": "glass", "scale": 1e-3 }),
    );
    let s = run(&v).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.spheres.len(), 2);
    assert!((s.spheres[0].radius - 0.01).abs() < 1e-15);
    assert!((s.bodies[0].velocity[2] + 1.0).abs() < 1e-12);
    assert!((s.bodies[1].position[0] - 0.6).abs() < 1e-12);
}

#[test]
fn si_sanity_ranges() {
    let mut v = base();
    set(&mut v, "/domain/max", json!([1000, 1000, 1000]));
    set(&mut v, "/spheres/1/position", json!([500, 500, 500]));
    set(&mut v, "/spheres/1/radius", json!(200));
    let m = err_at(&v, "spheres[1].radius");
    assert!(m.contains("SI sanity range") && m.contains("100"), "{m}");
    set(&mut v, "/units", json!("consistent"));
    ok(&v);

    let mut v = base();
    set(&mut v, "/materials/0/density", json!(2e5));
    err_at(&v, "materials[0].density");
}

#[test]
fn generator_parameter_paths() {
    let mut v = base();
    set(
        &mut v,
        "/generators",
        json!([{ "kind": "random_pack", "region": { "min": [0, 0, 0.6], "max": [1, 1, 1] },
                 "count": 10, "radius": { "uniform": [0.003, 0.002] }, "material": "glass" }]),
    );
    err_at(&v, "generators[0].radius.uniform");
    set(
        &mut v,
        "/generators/0/radius",
        json!({ "normal": { "mean": -1, "std": 0.1 } }),
    );
    err_at(&v, "generators[0].radius.normal");
    set(
        &mut v,
        "/generators/0/radius",
        json!({ "discrete": [[0.01, 0], [0.02, 0]] }),
    );
    err_at(&v, "generators[0].radius.discrete");
    set(
        &mut v,
        "/generators/0/radius",
        json!({ "triangular": [1, 2] }),
    );
    err_at(&v, "generators[0].radius");
    set(&mut v, "/generators/0/radius", json!(0.01));
    set(&mut v, "/generators/0/count", json!(1_000_000));
    set(&mut v, "/generators/0/max_attempts", json!(20));
    let m = err_at(&v, "generators[0]");
    assert!(m.contains("placed only"), "{m}");
}

#[test]
fn hertz_needs_youngs_modulus() {
    let mut v = base();
    v["materials"][0]
        .as_object_mut()
        .unwrap()
        .remove("youngs_modulus");
    set(
        &mut v,
        "/default_contact",
        json!({ "model": "hertz", "restitution": 0.9 }),
    );
    let m = err_at(&v, "materials[0].youngs_modulus");
    assert!(m.contains("hertz"), "{m}");

    let mut v = base();
    set(
        &mut v,
        "/default_contact",
        json!({ "model": "hertz", "k_n": 1e5 }),
    );
    err_at(&v, "default_contact.k_n");
}

#[test]
fn hertz_moduli() {
    let mut v = base();
    set(
        &mut v,
        "/default_contact",
        json!({ "model": "hertz", "restitution": 0.9 }),
    );
    let s = ok(&v);
    let (e, nu) = (6e10, 0.22);
    let gg = s.pair(0, 0);
    assert_eq!(gg.model, MODEL_HERTZ);
    let es = 1.0 / (2.0 * (1.0 - nu * nu) / e);
    let gs = 1.0 / (2.0 * 2.0 * (2.0 - nu) * (1.0 + nu) / e);
    assert!(((gg.kn as f64) - es).abs() < 1e-6 * es);
    assert!(((gg.kt as f64) - gs).abs() < 1e-6 * gs);
    // Against the rigid steel wall only the glass term counts.
    let gw = s.pair(0, 1);
    assert!(((gw.kn as f64) - e / (1.0 - nu * nu)).abs() < 1e-6 * e);
    assert_eq!(s.pair(1, 0), gw);
}

#[test]
fn bundled_cases_parse() {
    let mut n = 0;
    for entry in std::fs::read_dir(cases_dir()).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) == Some("json") {
            if let Err(e) = case::load(&p) {
                panic!("{}: {e}", p.display());
            }
            n += 1;
        }
    }
    assert!(n >= 3);
}

#[test]
fn bed10k_as_specified() {
    let s = case::load(&cases_dir().join("bed10k.json")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.spheres.len(), 10_000);
    assert_eq!(s.bodies.len(), 10_000);
    assert_eq!(s.time.dt, 1e-4);
    assert!(!s.time.auto);
    assert_eq!(s.steps, 5000);
    assert_eq!(s.walls.len(), 5);
    assert_eq!(s.gravity, [0.0, 0.0, -1.0]);
    let p = s.pair(0, 0);
    assert_eq!(p.model, MODEL_LINEAR);
    assert_eq!(p.damping, DAMP_GAMMA);
    assert_eq!(p.kn, 2e5);
    assert!((p.kt - 2e5 * 2.0 / 7.0).abs() < 0.1);
    assert_eq!(p.damp, 300.0);
    assert_eq!(p.tdamp, 0.5);
    assert_eq!(p.friction, 0.5);
    assert_eq!(s.pair(0, 1), p);
    for b in &s.bodies {
        assert!((b.mass - 1.0).abs() < 1e-5, "mass {}", b.mass);
    }
    assert!((s.spheres[0].radius - 0.5).abs() < 1e-12);
}

#[test]
fn pour_and_chung_ooi_cases() {
    let s = case::load(&cases_dir().join("pour.json")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.spheres.len(), 2000);
    assert!(s
        .spheres
        .iter()
        .all(|x| x.radius >= 0.002 && x.radius <= 0.003));
    assert!(s.time.auto);
    assert!(s.bodies.iter().all(|b| b.position[2] >= 0.15));

    let s = case::load(&cases_dir().join("chung_ooi_test1_glass.json"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.spheres.len(), 2);
    assert_eq!(s.pair(0, 0).model, MODEL_HERTZ);
    assert_eq!(s.pair(0, 0).damp, 0.0);
    assert_eq!(s.time.impact_speed, 20.0);
}

fn pack_case(seed: u64) -> Value {
    let mut v = base();
    v.as_object_mut().unwrap().remove("spheres");
    set(
        &mut v,
        "/generators",
        json!([{ "kind": "random_pack", "region": { "min": [0, 0, 0.2], "max": [1, 1, 1] },
                 "count": 500, "radius": { "lognormal": { "median": 0.01, "sigma": 0.2 } },
                 "material": "glass", "seed": seed }]),
    );
    v
}

#[test]
fn random_pack_is_seeded() {
    let a = ok(&pack_case(7));
    let b = ok(&pack_case(7));
    let c = ok(&pack_case(8));
    assert_eq!(a.spheres.len(), 500);
    assert_eq!(a.spheres, b.spheres);
    assert_eq!(a.bodies, b.bodies);
    assert_ne!(a.bodies, c.bodies);
    // Inside the region, no overlaps.
    for (i, x) in a.bodies.iter().enumerate() {
        let r = a.spheres[i].radius;
        assert!(x.position[2] - r >= 0.2 - 1e-12 && x.position[0] + r <= 1.0 + 1e-12);
        for (j, y) in a.bodies.iter().enumerate().skip(i + 1) {
            let d: f64 = (0..3)
                .map(|k| (x.position[k] - y.position[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(d >= r + a.spheres[j].radius - 1e-12);
        }
    }
}

#[test]
fn random_pack_volume_fraction_and_speed() {
    let mut v = base();
    v.as_object_mut().unwrap().remove("spheres");
    set(&mut v, "/domain/max", json!([1, 1, 1]));
    set(
        &mut v,
        "/generators",
        json!([{ "kind": "random_pack", "region": { "min": [0, 0, 0.1], "max": [1, 1, 1] },
                 "count": 100000, "radius": { "uniform": [0.004, 0.006] }, "material": "glass" }]),
    );
    let t = std::time::Instant::now();
    let s = ok(&v);
    let el = t.elapsed().as_secs_f64();
    eprintln!("random_pack of 1e5 spheres + validation: {el:.3} s");
    assert_eq!(s.spheres.len(), 100_000);
    assert!(el < 5.0, "{el} s");

    let mut v = pack_case(1);
    v["generators"][0].as_object_mut().unwrap().remove("count");
    set(&mut v, "/generators/0/volume_fraction", json!(0.05));
    let s = ok(&v);
    let vol: f64 = s
        .spheres
        .iter()
        .map(|x| 4.0 / 3.0 * std::f64::consts::PI * x.radius.powi(3))
        .sum();
    assert!((0.05 * 0.8..0.05 * 0.8 * 1.01).contains(&vol), "{vol}");
}

#[test]
fn lattice_counts_are_exact() {
    let mut v = base();
    v.as_object_mut().unwrap().remove("spheres");
    set(
        &mut v,
        "/generators",
        json!([{ "kind": "lattice", "min": [0.1, 0.1, 0.1], "max": [0.9, 0.5, 0.3],
                 "spacing": 0.1, "radius": 0.02, "material": "glass", "velocity": [0, 0, -1] }]),
    );
    let s = ok(&v);
    assert_eq!(s.spheres.len(), 9 * 5 * 3);
    assert_eq!(s.bodies[0].position, [0.1, 0.1, 0.1]);
    assert_eq!(s.bodies[1].velocity, [0.0, 0.0, -1.0]);
    let last = s.bodies.last().unwrap().position;
    assert!((last[0] - 0.9).abs() < 1e-12 && (last[1] - 0.5).abs() < 1e-12);

    set(&mut v, "/generators/0/jitter", json!(0.005));
    set(
        &mut v,
        "/generators/0/radius",
        json!({ "discrete": [[0.01, 1], [0.02, 3]] }),
    );
    let s2 = ok(&v);
    assert_eq!(s2.spheres.len(), 135);
    assert!(s2
        .spheres
        .iter()
        .all(|x| x.radius == 0.01 || x.radius == 0.02));
    assert!(s2.spheres.iter().any(|x| x.radius == 0.01));
    assert!(s2.spheres.iter().any(|x| x.radius == 0.02));
}

#[test]
fn auto_dt_linear_by_hand() {
    // One material, restitution 0.5, k_n 1e5, no walls: the sphere–sphere pair sets t_c.
    let mut v = base();
    set(&mut v, "/walls", json!([]));
    set(&mut v, "/time/steps_per_contact", json!(25));
    let s = ok(&v);
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.01f64.powi(3);
    let m_eff = m / 2.0;
    let ln = 0.5f64.ln();
    let zeta = -ln / (std::f64::consts::PI.powi(2) + ln * ln).sqrt();
    let w = (1e5 / m_eff).sqrt();
    let tc = std::f64::consts::PI / (w * (1.0 - zeta * zeta).sqrt());
    assert!((s.time.contact_time_min - tc).abs() < 1e-12 * tc);
    assert!((s.time.dt - tc / 25.0).abs() < 1e-12 * tc);
    assert!(s.time.auto);
    assert!((s.time.dt_stable - 2.0 / (w * 12f64.sqrt())).abs() < 1e-12);
    assert!((s.time.steps_per_contact - 25.0).abs() < 1e-9);

    // With the floor the sphere–wall pair (m* = m) is slower: t_c unchanged.
    let s2 = ok(&base());
    assert!((s2.time.contact_time_min - tc).abs() < 1e-12 * tc);
    assert!((s2.time.dt - tc / 20.0).abs() < 1e-12 * tc);
}

#[test]
fn chung_ooi_test1_hertz_contact_time() {
    // Glass: R = 0.01 m, E = 48 GPa, ν = 0.2, ρ = 2800, ±10 m/s (20 m/s relative).
    let mut v = base();
    set(
        &mut v,
        "/materials",
        json!([{ "name": "glass", "density": 2800, "youngs_modulus": 4.8e10, "poisson": 0.2 }]),
    );
    set(
        &mut v,
        "/default_contact",
        json!({ "model": "hertz", "restitution": 1.0 }),
    );
    set(&mut v, "/walls", json!([]));
    set(&mut v, "/gravity", json!([0, 0, 0]));
    set(&mut v, "/time/impact_speed", json!(20.0));
    v["spheres"][0]["radius"] = json!(0.01);
    let s = ok(&v);
    let tc = s.time.contact_time_min;
    assert!((tc - 40.4e-6).abs() < 0.02 * 40.4e-6, "t_c = {tc:e} s");

    // The published δ_max (274 µm) from the same formulas.
    let m = 2800.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-6;
    let es = 4.8e10 / (2.0 * (1.0 - 0.04));
    let d = timestep::hertz_max_overlap(es, 0.005, m / 2.0, 20.0);
    assert!((d - 274e-6).abs() < 0.02 * 274e-6, "δ_max = {d:e} m");

    // The bundled case gives the same t_c.
    let c = case::load(&cases_dir().join("chung_ooi_test1_glass.json"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert!((c.time.contact_time_min - tc).abs() < 1e-9 * tc);
}

#[test]
fn default_impact_speed() {
    // 2·max|v0| + √(2 g H): H = 1 m along −z.
    let mut v = base();
    set(&mut v, "/spheres/0/velocity", json!([3, 0, 4]));
    let s = ok(&v);
    let expect = 2.0 * 5.0 + (2.0f64 * 9.81).sqrt();
    assert!((s.time.impact_speed - expect).abs() < 1e-12);
}

#[test]
fn missing_contact_law() {
    let mut v = base();
    v.as_object_mut().unwrap().remove("default_contact");
    let m = err_at(&v, "contacts");
    assert!(m.contains("glass") && m.contains("no contact law"), "{m}");
    set(
        &mut v,
        "/contacts",
        json!([{ "materials": ["glass", "glass"], "k_n": 1e5 },
               { "materials": ["steel", "glass"], "k_n": 2e5, "gamma_n": 10 }]),
    );
    let s = ok(&v);
    assert_eq!(s.pair(0, 1).kn, 2e5);
    assert_eq!(s.pair(1, 0).damping, DAMP_GAMMA);
    assert_eq!(s.pair(1, 1).kn, 0.0); // wall–wall never meets
    set(&mut v, "/contacts/1/materials", json!(["glass", "glass"]));
    err_at(&v, "contacts[1].materials");
}

#[test]
fn case_over_the_adapter_limits_is_a_clear_error() {
    // 216,000 spheres with 256 neighbour slots each: the neighbour list alone needs
    // 216e3 × 257 × 4 B ≈ 222 MiB (the histories 2.6 GB), over WebGPU's default 128 MiB per
    // storage binding.
    let mut v = base();
    set(&mut v, "/generators", serde_json::json!([{
        "kind": "lattice", "min": [0.01, 0.01, 0.01], "max": [0.61, 0.61, 0.61], "spacing": 0.01,
        "radius": 0.004, "material": "glass"
    }]));
    set(&mut v, "/spheres", serde_json::json!([]));
    set(&mut v, "/neighbor", serde_json::json!({"capacity": 256}));
    let scene = ok(&v);
    assert!(scene.spheres.len() >= 200_000);
    let err = cdema::dem::gpu::check_limits(&scene, &wgpu::Limits::default()).expect_err("over the limits");
    let msg = err.to_string();
    assert_eq!(err.exit_code(), 2, "{msg}");
    assert!(matches!(err, cdema::Error::Limits { .. }), "{msg}");
    assert!(msg.contains("GPU buffer `nbr`") && msg.contains("bytes"), "names the buffer: {msg}");
    assert!(msg.contains("neighbor.capacity") || msg.contains("fewer"), "says the fix: {msg}");
    // The histories (2.6 GB) are over the limit too: one check names every buffer to shrink.
    assert!(msg.contains("also over the limit") && msg.contains("`hist`"), "names the others: {msg}");
}
