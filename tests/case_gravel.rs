//! Gravel in case files: templates, grading curves, `clump_pack`, feeds, outflow and passage
//! planes, β. Validation errors name the file and the JSON path; the generators follow the
//! grading curve, do not overlap, stay in their regions and are deterministic; the feed schedule
//! delivers rate × duration. CPU only, fast.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use cdema::case::{self, timestep};
use cdema::dem::clump::{unit_template, TemplateKind};
use cdema::dem::grading::{diameter_at_percent_by_volume, GradingCurve};
use cdema::scene::Scene;
use cdema::Error;
use glam::{DQuat, DVec3};
use serde_json::{json, Value};

const FILE: &str = "gravel_case.json";
const RHO: f64 = 2650.0;

fn grading_points() -> Vec<[f64; 2]> {
    vec![[0.005, 0.0], [0.008, 15.0], [0.0112, 40.0], [0.016, 75.0], [0.02, 100.0]]
}

/// A small valid case: a box with a floor, six templates, one grading, a clump_pack.
fn base() -> Value {
    json!({
        "domain": { "min": [0, 0, 0], "max": [0.2, 0.2, 0.4] },
        "time": { "dt": "auto", "steps": 10 },
        "materials": [
            { "name": "gravel", "density": RHO },
            { "name": "steel", "density": 7800, "rigid": true }
        ],
        "default_contact": { "k_n": 1e4, "restitution": 0.5, "friction": 0.5 },
        "templates": [
            { "name": "ball", "kind": "sphere" },
            { "name": "pair", "kind": "two" },
            { "name": "tri", "kind": "three" },
            { "name": "tetra", "kind": "four" },
            { "name": "rod", "kind": "elongated", "aspect": 2.5 },
            { "name": "disc", "kind": "flat", "aspect": 2.0 },
            { "name": "lump", "spheres": [[0, 0, 0, 2], [2, 0, 0, 1.5], [0, 1.5, 0.5, 1]] }
        ],
        "gradings": [ { "name": "g520", "points": grading_points() } ],
        "generators": [
            {
                "kind": "clump_pack",
                "region": { "min": [0, 0, 0], "max": [0.2, 0.2, 0.2] },
                "count": 300,
                "templates": [["ball", 1], ["pair", 1], ["tri", 1], ["tetra", 1], ["rod", 1], ["disc", 1], ["lump", 1]],
                "grading": "g520",
                "material": "gravel",
                "seed": 3
            }
        ],
        "walls": [
            { "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "steel" }
        ]
    })
}

fn feed_spec() -> Value {
    json!({
        "name": "hopper",
        "region": { "min": [0.02, 0.02, 0.3], "max": [0.18, 0.18, 0.38] },
        "rate": 2e-4,
        "start": 0.01,
        "end": 0.21,
        "velocity": [0, 0, -1],
        "templates": [["pair", 1], ["tetra", 1], ["disc", 1]],
        "grading": "g520",
        "material": "gravel",
        "seed": 5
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

/// Parse, expect `Error::Case` in FILE at `path`, return the message.
fn err_at(v: &Value, path: &str) -> String {
    match parse(v) {
        Ok(_) => panic!("expected an error at {path}, the case parsed"),
        Err(e) => {
            let shown = e.to_string();
            match &e {
                Error::Case { file, path: p, msg } => {
                    assert_eq!(file, Path::new(FILE), "{shown}");
                    assert_eq!(p, path, "wrong JSON path in: {shown}");
                    assert!(shown.starts_with(&format!("{FILE}: {path}: ")), "{shown}");
                    msg.clone()
                }
                other => panic!("expected Error::Case, got {other:?}"),
            }
        }
    }
}

/// World centres and radii of a body's members.
fn members(s: &Scene, b: usize) -> Vec<(DVec3, f64)> {
    let body = &s.bodies[b];
    let o = body.orientation;
    let q = DQuat::from_xyzw(o[0], o[1], o[2], o[3]);
    let x = DVec3::from(body.position);
    (body.first_sphere..body.first_sphere + body.sphere_count)
        .map(|i| (x + q * DVec3::from(s.spheres[i].offset), s.spheres[i].radius))
        .collect()
}

fn d_eq(volume: f64) -> f64 {
    (6.0 * volume / PI).cbrt()
}

// --------------------------------------------------------------------------------------------
// Validation.

#[test]
fn template_errors() {
    let mut v = base();
    v["templates"][6]["spheres"] = json!([]);
    let m = err_at(&v, "templates[6].spheres");
    assert!(m.contains("no spheres"), "{m}");

    let mut v = base();
    v["templates"][6]["spheres"][1][3] = json!(-1.0);
    let m = err_at(&v, "templates[6].spheres[1]");
    assert!(m.contains("radius -1"), "{m}");

    let mut v = base();
    v["templates"][4].as_object_mut().unwrap().remove("aspect");
    let m = err_at(&v, "templates[4].aspect");
    assert!(m.contains("aspect"), "{m}");

    let mut v = base();
    v["templates"][0]["aspect"] = json!(2.0);
    err_at(&v, "templates[0].aspect");

    let mut v = base();
    v["templates"][5]["aspect"] = json!(0.5);
    let m = err_at(&v, "templates[5].aspect");
    assert!(m.contains("[1, 20]"), "{m}");

    let mut v = base();
    v["templates"][1]["spheres"] = json!([[0, 0, 0, 1]]);
    let m = err_at(&v, "templates[1]");
    assert!(m.contains("both kind and spheres"), "{m}");

    let mut v = base();
    v["templates"][2]["name"] = json!("pair");
    let m = err_at(&v, "templates[2].name");
    assert!(m.contains("twice"), "{m}");

    let mut v = base();
    v["templates"][0]["kind"] = json!("cube");
    let m = err_at(&v, "templates[0].kind");
    assert!(m.contains("unknown variant `cube`"), "{m}");

    let mut v = base();
    v["templates"][0]["radius"] = json!(1.0);
    let m = err_at(&v, "templates[0].radius");
    assert!(m.contains("unknown field `radius`"), "{m}");
}

#[test]
fn grading_and_name_errors() {
    let mut v = base();
    v["generators"][0]["templates"][2][0] = json!("triangle");
    let m = err_at(&v, "generators[0].templates[2]");
    assert!(m.contains("unknown template `triangle`"), "{m}");

    let mut v = base();
    v["generators"][0]["grading"] = json!("fine");
    let m = err_at(&v, "generators[0].grading");
    assert!(m.contains("unknown grading `fine`"), "{m}");

    let mut v = base();
    v["gradings"][0]["points"][2][1] = json!(10.0);
    let m = err_at(&v, "gradings[0].points");
    assert!(m.contains("must not decrease"), "{m}");

    let mut v = base();
    v["gradings"][0]["points"][2][0] = json!(0.007);
    let m = err_at(&v, "gradings[0].points");
    assert!(m.contains("increase strictly"), "{m}");

    let mut v = base();
    v["gradings"][0]["points"][4][1] = json!(95.0);
    let m = err_at(&v, "gradings[0].points");
    assert!(m.contains("end at 100"), "{m}");

    let mut v = base();
    v["generators"][0]["size"] = json!(0.01);
    let m = err_at(&v, "generators[0]");
    assert!(m.contains("both grading and size"), "{m}");

    let mut v = base();
    v["generators"][0]["templates"] = json!([["ball", 0]]);
    err_at(&v, "generators[0].templates");

    let mut v = base();
    v["generators"][0]["templates"][0][1] = json!(-1);
    err_at(&v, "generators[0].templates[0]");

    // Cannot place: a tiny region.
    let mut v = base();
    v["generators"][0]["region"] = json!({ "min": [0, 0, 0], "max": [0.05, 0.05, 0.05] });
    let m = err_at(&v, "generators[0]");
    assert!(m.contains("placed only"), "{m}");
}

#[test]
fn feed_errors() {
    let with_feed = |f: Value| {
        let mut v = base();
        v["feeds"] = json!([f]);
        v
    };
    let mut f = feed_spec();
    f["region"]["max"][2] = json!(0.45);
    let m = err_at(&with_feed(f), "feeds[0].region");
    assert!(m.contains("not inside the domain"), "{m}");

    for rate in [0.0, -1e-4] {
        let mut f = feed_spec();
        f["rate"] = json!(rate);
        let m = err_at(&with_feed(f), "feeds[0].rate");
        assert!(m.contains("expected > 0"), "{m}");
    }

    let mut f = feed_spec();
    f["end"] = json!(0.01);
    err_at(&with_feed(f), "feeds[0].end");

    let mut f = feed_spec();
    f["material"] = json!("sand");
    err_at(&with_feed(f), "feeds[0].material");

    // Too small for the rate: a thin slab fed slowly.
    let mut f = feed_spec();
    f["region"] = json!({ "min": [0.05, 0.05, 0.3], "max": [0.09, 0.09, 0.33] });
    f["velocity"] = json!([0, 0, -0.1]);
    f["rate"] = json!(1e-3);
    let m = err_at(&with_feed(f), "feeds[0]");
    assert!(m.contains("too small for the rate"), "{m}");

    // Less than one body over the whole feed.
    let mut f = feed_spec();
    f["rate"] = json!(1e-9);
    let m = err_at(&with_feed(f), "feeds[0].rate");
    assert!(m.contains("no body"), "{m}");
}

#[test]
fn plane_and_beta_errors() {
    let plane = json!({ "point": [0.1, 0, 0], "normal": [1, 0, 0] });
    let mut v = base();
    v["outflows"] = json!([plane, plane, plane, plane, plane]);
    let m = err_at(&v, "outflows");
    assert!(m.contains("at most 4"), "{m}");

    let mut v = base();
    v["passages"] = json!([plane, plane, plane, plane, plane]);
    let m = err_at(&v, "passages");
    assert!(m.contains("at most 4"), "{m}");

    let mut v = base();
    v["outflows"] = json!([{ "point": [0.1, 0, 0], "normal": [0, 0, 0] }]);
    let m = err_at(&v, "outflows[0].normal");
    assert!(m.contains("zero normal"), "{m}");

    let mut v = base();
    v["passages"] = json!([plane, { "point": [0.1, 0, 0], "normal": [0, 0, 0] }]);
    err_at(&v, "passages[1].normal");

    for beta in [0.0, -2.0] {
        let mut v = base();
        v["beta"] = json!(beta);
        let m = err_at(&v, "beta");
        assert!(m.contains("expected > 0"), "{m}");
    }

    // Valid planes are normalised and named.
    let mut v = base();
    v["outflows"] = json!([{ "name": "end", "point": [0.2, 0, 0], "normal": [2, 0, 0] }]);
    v["passages"] = json!([plane, { "point": [0.15, 0, 0], "normal": [0, 0, -3] }]);
    v["beta"] = json!(4800);
    let s = ok(&v);
    assert_eq!(s.outflows.len(), 1);
    assert_eq!(s.outflows[0].name, "end");
    assert_eq!(s.outflows[0].normal, [1.0, 0.0, 0.0]);
    assert_eq!(s.passages[0].name, "passage0");
    assert_eq!(s.passages[1].normal, [0.0, 0.0, -1.0]);
    assert_eq!(s.beta, 4800.0);
    assert_eq!(ok(&base()).beta, 1.0);
}

// --------------------------------------------------------------------------------------------
// Grading.

/// 10⁴ clumps drawn from the curve match its d10, d50, d90 by volume within 2 %, for each of
/// the seeds 1–8 (measured worst |error| 1.16 %, seed 9–12 reach 1.9 %: random sampling has
/// about 1 % rms at 10⁴), and their mean over the eight seeds within 0.5 % (measured ≤ 0.15 %).
#[test]
fn clump_pack_follows_the_grading_curve() {
    let pts = grading_points();
    let curve = GradingCurve::new(pts.iter().map(|p| (p[0], p[1])).collect()).unwrap();
    let mut mean = [0.0; 3];
    let seeds = 1..=8u64;
    for seed in seeds.clone() {
        let v = json!({
            "domain": { "min": [0, 0, 0], "max": [1, 1, 1] },
            "gravity": [0, 0, 0],
            "time": { "steps": 1 },
            "materials": [ { "name": "g", "density": RHO } ],
            "default_contact": { "k_n": 1e4 },
            "templates": [ { "name": "p", "kind": "two" } ],
            "gradings": [ { "name": "c", "points": pts } ],
            "generators": [ {
                "kind": "clump_pack", "region": { "min": [0, 0, 0], "max": [1, 1, 1] },
                "count": 10000, "templates": [["p", 1]], "grading": "c", "material": "g",
                "seed": seed
            } ]
        });
        let s = ok(&v);
        assert_eq!(s.bodies.len(), 10_000);
        let d: Vec<f64> = s.bodies.iter().map(|b| d_eq(b.volume)).collect();
        for (k, p) in [10.0, 50.0, 90.0].into_iter().enumerate() {
            let want = curve.diameter_at_percent(p);
            let got = diameter_at_percent_by_volume(&d, p);
            let e = got / want - 1.0;
            assert!(e.abs() <= 0.02, "seed {seed}: d{p} = {got} m, curve {want} m ({e:+.4})");
            mean[k] += e / seeds.clone().count() as f64;
        }
        for b in &s.bodies {
            let dd = d_eq(b.volume);
            assert!((0.005 * (1.0 - 1e-9)..=0.02 * (1.0 + 1e-9)).contains(&dd), "size {dd}");
        }
    }
    for (k, e) in mean.iter().enumerate() {
        assert!(e.abs() <= 0.005, "mean error of d{} over seeds: {e:+.4}", [10, 50, 90][k]);
    }
}

// --------------------------------------------------------------------------------------------
// Packing.

#[test]
fn clump_pack_no_overlaps_in_region_deterministic() {
    let s = ok(&base());
    assert_eq!(s.bodies.len(), 300);
    let region = ([0.0; 3], [0.2, 0.2, 0.2]);
    let mut all: Vec<(usize, DVec3, f64)> = Vec::new();
    let mut next_sphere = 0;
    let mut counts = std::collections::BTreeMap::new();
    // Candidate library templates by member count, built once.
    let lib: Vec<(usize, TemplateKind, cdema::dem::clump::Template)> = [
        (1, TemplateKind::Sphere),
        (2, TemplateKind::Two),
        (4, TemplateKind::Four),
        (4, TemplateKind::Elongated { aspect: 2.5 }),
        (9, TemplateKind::Flat { aspect: 2.0 }),
    ]
    .into_iter()
    .map(|(n, k)| {
        let t = unit_template(&k);
        (n, k, t)
    })
    .collect();
    for (b, body) in s.bodies.iter().enumerate() {
        // Layout: members contiguous, bodies in order.
        assert_eq!(body.first_sphere, next_sphere);
        next_sphere += body.sphere_count;
        for i in body.first_sphere..body.first_sphere + body.sphere_count {
            assert_eq!(s.spheres[i].body, b);
        }
        assert_eq!(body.insert_step, 0);
        let q = body.orientation;
        let n = (q.iter().map(|x| x * x).sum::<f64>()).sqrt();
        assert!((n - 1.0).abs() < 1e-12, "orientation norm {n}");
        *counts.entry(body.sphere_count).or_insert(0) += 1;
        // Mass properties: the library template at this size (mass ∝ d³, inertia ∝ d⁵).
        let d = d_eq(body.volume);
        assert!((body.mass / (RHO * body.volume) - 1.0).abs() < 1e-12);
        let kinds: Vec<_> = lib.iter().filter(|c| c.0 == body.sphere_count).collect();
        if !kinds.is_empty() {
            let fits = kinds.iter().any(|(_, _, t)| {
                let want = t.with_size(d).principal_inertia(RHO);
                (0..3).all(|k| (body.inertia[k] / want[k] - 1.0).abs() < 1e-9)
            });
            let names: Vec<_> = kinds.iter().map(|c| &c.1).collect();
            assert!(fits, "body {b}: inertia {:?} is not that of {names:?} at size {d}", body.inertia);
        }
        for (c, r) in members(&s, b) {
            for k in 0..3 {
                assert!(c[k] - r >= region.0[k] - 1e-12 && c[k] + r <= region.1[k] + 1e-12, "body {b} sticks out");
            }
            all.push((b, c, r));
        }
    }
    assert_eq!(next_sphere, s.spheres.len());
    // Member counts: 1 (ball), 2 (pair), 3 (tri, lump), 4 (tetra, rod aspect 2.5), 9 (disc).
    assert!(counts.len() >= 5, "member counts {counts:?}");
    // No overlap between members of different bodies (brute force).
    let mut worst: f64 = 0.0;
    for i in 0..all.len() {
        for j in i + 1..all.len() {
            if all[i].0 == all[j].0 {
                continue;
            }
            let ov = all[i].2 + all[j].2 - (all[i].1 - all[j].1).length();
            worst = worst.max(ov);
        }
    }
    assert!(worst <= 1e-12, "members of different bodies overlap by {worst:e} m");

    // Same seed → same bodies; another seed → different.
    let again = ok(&base());
    assert_eq!(again.bodies, s.bodies);
    assert_eq!(again.spheres, s.spheres);
    let mut other = base();
    other["generators"][0]["seed"] = json!(4);
    let o = ok(&other);
    assert_ne!(o.bodies, s.bodies);
}

#[test]
fn clump_pack_volume_fraction_fixed_size_and_orientation() {
    let mut v = base();
    let g = &mut v["generators"][0];
    g.as_object_mut().unwrap().remove("count");
    g.as_object_mut().unwrap().remove("grading");
    g["volume_fraction"] = json!(0.1);
    g["size"] = json!(0.012);
    g["templates"] = json!([["rod", 1]]);
    g["random_orientation"] = json!(false);
    g["velocity"] = json!([0.1, 0, 0]);
    let s = ok(&v);
    let one = PI / 6.0 * 0.012f64.powi(3);
    let total: f64 = s.bodies.iter().map(|b| b.volume).sum();
    let target = 0.1 * 0.2 * 0.2 * 0.2;
    assert!(total >= target && total < target + one * (1.0 + 1e-9), "{total} vs {target}");
    // Construction frame: the rod's long axis (body x, smallest moment) along world x.
    for b in &s.bodies {
        assert!((d_eq(b.volume) / 0.012 - 1.0).abs() < 1e-12);
        let o = b.orientation;
        let axis = DQuat::from_xyzw(o[0], o[1], o[2], o[3]) * DVec3::X;
        assert!(axis.x.abs() > 1.0 - 1e-9, "long axis {axis:?}");
        assert_eq!(b.velocity, [0.1, 0.0, 0.0]);
    }
}

/// The time step uses the BODY mass of the clumps (m* = m/2 between bodies, m against a wall),
/// and the default skin 0.2 × the smallest member radius.
#[test]
fn time_step_and_skin_use_body_mass_and_member_radius() {
    let mut v = base();
    v["generators"][0]["templates"] = json!([["pair", 1]]);
    v["generators"][0].as_object_mut().unwrap().remove("grading");
    v["generators"][0]["size"] = json!(0.01);
    v["generators"][0]["count"] = json!(20);
    let s = ok(&v);
    let m = s.bodies[0].mass;
    assert!((m / (RHO * PI / 6.0 * 1e-6) - 1.0).abs() < 1e-9);
    let zeta = timestep::zeta_from_restitution(0.5);
    let want = timestep::linear_contact_time(1e4, m / 2.0, zeta);
    assert!((s.time.contact_time_min / want - 1.0).abs() < 1e-12, "{} vs {want}", s.time.contact_time_min);
    let r = s.spheres[0].radius;
    assert!(s.spheres.iter().all(|x| x.radius == r));
    assert!((s.neighbor.skin / (0.2 * r) - 1.0).abs() < 1e-12);
}

// --------------------------------------------------------------------------------------------
// Feed.

#[test]
fn feed_schedule() {
    let mut v = base();
    v["feeds"] = json!([feed_spec()]);
    v["time"] = json!({ "dt": "auto", "end": 0.3 });
    let s = ok(&v);
    let dt = s.time.dt;
    let n0 = s.bodies.iter().filter(|b| b.insert_step == 0).count();
    assert_eq!(n0, 300);
    // Feed bodies after the initial ones.
    assert!(s.bodies[..n0].iter().all(|b| b.insert_step == 0));
    let fed = &s.bodies[n0..];
    assert!(fed.len() > 50, "{} feed bodies", fed.len());
    let (rate, start, end) = (2e-4, 0.01, 0.21);
    let total: f64 = fed.iter().map(|b| b.volume).sum();
    let vmax = fed.iter().map(|b| b.volume).fold(0.0, f64::max);
    let want = rate * (end - start);
    assert!(total <= want && total > want - vmax, "fed {total:e} m³, rate × duration {want:e} m³");
    assert_eq!(s.feeds.len(), 1);
    assert_eq!(s.feeds[0].name, "hopper");
    assert_eq!(s.feeds[0].bodies, fed.len());
    assert!((s.feeds[0].volume - total).abs() <= 1e-15);
    assert_eq!(s.feeds[0].rate, rate);
    // Steps: ceil(t_k / dt), t_k = start + C_k / rate; non-decreasing, ≥ 1.
    let mut cum = 0.0;
    let mut prev = 1;
    for b in fed {
        cum += b.volume;
        let t = start + cum / rate;
        assert!(b.insert_step >= prev.max(1));
        let want = (t / dt).ceil() as u64;
        assert!(b.insert_step.abs_diff(want) <= 1, "step {} vs {want}", b.insert_step);
        prev = b.insert_step;
        assert_eq!(b.velocity, [0.0, 0.0, -1.0]);
    }
    // Inside the region.
    let (lo, hi) = ([0.02, 0.02, 0.3], [0.18, 0.18, 0.38]);
    for b in n0..s.bodies.len() {
        for (c, r) in members(&s, b) {
            for k in 0..3 {
                assert!(c[k] - r >= lo[k] - 1e-12 && c[k] + r <= hi[k] + 1e-12, "feed body {b} outside");
            }
        }
    }
    // At entry a body overlaps no earlier feed body at that body's free-flight position.
    let g = DVec3::from(s.gravity);
    let vel = DVec3::new(0.0, 0.0, -1.0);
    for k in n0..s.bodies.len() {
        let tk = s.bodies[k].insert_step as f64 * dt;
        let mk = members(&s, k);
        for j in n0..k {
            let tau = tk - s.bodies[j].insert_step as f64 * dt;
            let shift = vel * tau + 0.5 * g * tau * tau;
            if shift.length() > 0.2 {
                continue;
            }
            for (cj, rj) in members(&s, j) {
                for (ck, rk) in &mk {
                    let ov = rj + rk - (cj + shift - *ck).length();
                    // Steps round the entry times up by less than dt: allow what a body
                    // moves in dt.
                    let tol = (vel + g * tau).length() * dt + 0.5 * g.length() * dt * dt;
                    assert!(ov <= tol * 1.0001, "feed body {k} overlaps body {j} by {ov:e} m at entry (tolerance {tol:e} m)");
                }
            }
        }
    }
    // Deterministic.
    assert_eq!(ok(&v).bodies, s.bodies);
}

#[test]
fn feed_only_case_and_fixed_size() {
    let mut v = base();
    v.as_object_mut().unwrap().remove("generators");
    let mut f = feed_spec();
    f.as_object_mut().unwrap().remove("grading");
    f["size"] = json!(0.01);
    f["templates"] = json!([["ball", 1]]);
    f["velocity"] = json!([0, 0, 0]);
    v["feeds"] = json!([f]);
    v["gravity"] = json!([0, 0, 0]);
    let s = ok(&v);
    let one = PI / 6.0 * 1e-6;
    let n = (2e-4 * 0.2 / one * (1.0 + 1e-12)).floor() as usize;
    assert_eq!(s.bodies.len(), n);
    assert!(s.bodies.iter().all(|b| b.insert_step >= 1 && b.sphere_count == 1));
    // Velocity 0 and no gravity: no two bodies of the feed overlap at all.
    for a in 0..n {
        for b in a + 1..n {
            let d = (DVec3::from(s.bodies[a].position) - DVec3::from(s.bodies[b].position)).length();
            assert!(d >= 0.01 - 1e-12);
        }
    }
}

// --------------------------------------------------------------------------------------------
// Bundled cases.

fn cases_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cases")
}

#[test]
fn bundled_gravel_cases_parse() {
    let s = case::load(&cases_dir().join("gravel_box.json")).unwrap_or_else(|e| panic!("{e}"));
    assert!((1000..=2000).contains(&s.bodies.len()), "{} bodies", s.bodies.len());
    assert!(s.bodies.iter().any(|b| b.sphere_count > 1));
    assert_eq!(s.feeds.len(), 1);
    assert!(s.feeds[0].bodies > 0);
    assert!(s.time.auto);
    let p = cases_dir().join("gravel_channel.json");
    if p.exists() {
        let c = case::load(&p).unwrap_or_else(|e| panic!("{e}"));
        assert!(!c.outflows.is_empty() && !c.passages.is_empty() && !c.feeds.is_empty());
        assert!(c.beta > 1.0);
    }
}

/// End to end on the CPU path: the channel's feed bodies enter at their steps, cross the
/// passage plane and leave through the outflow (planes moved upstream to keep it short).
#[test]
fn channel_feed_passes_and_leaves_on_cpu() {
    use cdema::backend::Backend;
    use cdema::dem::types::{BODY_PENDING, BODY_REMOVED};
    let mut s = case::load(&cases_dir().join("gravel_channel.json")).unwrap();
    s.passages[0].point = [0.25, 0.0, 0.0];
    s.outflows[0].point = [0.4, 0.0, 0.0];
    let steps = (0.5 / s.time.dt) as u64;
    let mut b = cdema::dem::cpu::CpuBackend::new(&s, 2).unwrap();
    b.advance(steps).unwrap();
    let snap = b.snapshot().unwrap();
    let (mut removed, mut forward) = (0, 0);
    for (i, (body, init)) in snap.bodies.iter().zip(&s.bodies).enumerate() {
        let state = body.members[2];
        assert_eq!(state == BODY_PENDING, init.insert_step > snap.step, "body {i}");
        let fw = snap.passage[2 * i];
        forward += fw;
        if state == BODY_REMOVED {
            removed += 1;
            assert!(body.pos_mass[0] + body.pos_lo[0] > 0.4, "removed body {i} before the outflow");
            assert!(fw >= 1, "removed body {i} never crossed the passage plane");
        }
    }
    assert!(forward > 10 && removed > 0, "forward {forward}, removed {removed}");
}

/// `carried`: the schedule's overlap check follows the earlier bodies at the feed velocity
/// alone (a stream carrying them, no gravity): at entry a body overlaps no earlier feed body at
/// that body's carried position (entry + v τ), within what a body moves in the rounding of its
/// entry to a step (|v| dt); the poses differ from the free-flight schedule's (same seed).
#[test]
fn feed_carried_schedule() {
    let mut v = base();
    let mut f = feed_spec();
    f["velocity"] = json!([0.5, 0, 0]);
    f["carried"] = json!(true);
    v["feeds"] = json!([f]);
    v["time"] = json!({ "dt": "auto", "end": 0.3 });
    let s = ok(&v);
    let dt = s.time.dt;
    let n0 = s.bodies.iter().filter(|b| b.insert_step == 0).count();
    assert!(s.bodies.len() - n0 > 50, "{} feed bodies", s.bodies.len() - n0);
    let vel = DVec3::new(0.5, 0.0, 0.0);
    for k in n0..s.bodies.len() {
        let tk = s.bodies[k].insert_step as f64 * dt;
        let mk = members(&s, k);
        for j in n0..k {
            let shift = vel * (tk - s.bodies[j].insert_step as f64 * dt);
            for (cj, rj) in members(&s, j) {
                for (ck, rk) in &mk {
                    let ov = rj + rk - (cj + shift - *ck).length();
                    let tol = vel.length() * dt;
                    assert!(ov <= tol * 1.0001, "feed body {k} overlaps body {j} by {ov:e} m (tolerance {tol:e} m)");
                }
            }
        }
    }
    let mut free = v.clone();
    free["feeds"][0]["carried"] = json!(false);
    let sf = ok(&free);
    let moved = s.bodies[n0..].iter().zip(&sf.bodies[n0..]).any(|(a, b)| a.position != b.position);
    assert!(moved, "carried and free flight gave the same schedule: the option does nothing");
}
