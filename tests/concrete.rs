//! Bonded concrete and abrasion (issue "Concrete and abrasion"), CPU path: bond strength
//! f_b = A (σ_a + σ_b)/2 with σ = (1 − γ_f) σ⁽⁰⁾ (MODEL.md §2), a bonded block holding under
//! gravity, a gravel sphere hitting a block (the concrete books half of what the contacts
//! dissipated; the energy balance closes with the bonds), and the γ_f identity. On every
//! backend (issue 12 §6): a bond broken because γ_f grew during the run, a sphere at γ_f = 1
//! losing its bonds and falling out, and `concrete_contacts_feed`.

mod common;

use cdema::backend::{Backend, Snapshot};
use cdema::dem::cpu::{fracture_ratio, CpuBackend};
use cdema::dem::energy::totals;
use cdema::dem::types::*;
use cdema::scene::{BondInit, Concrete, Material, Scene};

fn law(kn: f64, e: f64, mu: f64) -> PairParams {
    let l = e.ln();
    PairParams {
        model: MODEL_LINEAR,
        damping: DAMP_RESTITUTION,
        clip: 1,
        kn: kn as f32,
        kt: (kn * 2.0 / 7.0) as f32,
        damp: (-l / (std::f64::consts::PI.powi(2) + l * l).sqrt()) as f32,
        friction: mu as f32,
        ..Default::default()
    }
}

fn concrete(material: usize, r: f64, e_mod: f64, bonds: Vec<BondInit>) -> Concrete {
    Concrete {
        material,
        radius: r,
        youngs_modulus: e_mod,
        shear_ratio: 0.2,
        tensile_strength: 2.7e6,
        shear_failure: None,
        cw: 1.11e-7,
        concrete_contacts_feed: false,
        bonds,
        map_cell: 0.01,
        map_min: [0.0; 2],
        map_max: [0.1; 2],
        bond_capacity: 7,
    }
}

/// Two bonded spheres flying apart at ±v: the bond breaks when its tension reaches f_b.
/// Returns (tension at the break, f_b expected, broke?).
fn pull(v: f64, gamma_a: f64) -> (f64, f64, bool) {
    let r = 0.005;
    let mut sc = Scene::empty("pull", [-0.1; 3], [0.1; 3]);
    let m = sc.add_material(
        Material { name: "concrete".into(), density: 2400.0, youngs_modulus: 1e9, poisson: 0.2 },
        law(1e5, 0.5, 0.5),
    );
    sc.add_sphere([-r, 0.0, 0.0], r, m, [-v, 0.0, 0.0], [0.0; 3]);
    sc.add_sphere([r, 0.0, 0.0], r, m, [v, 0.0, 0.0], [0.0; 3]);
    sc.concrete = Some(concrete(m, r, 1e9, vec![BondInit { a: 0, b: Some(1) }]));
    let kn = 1e9 * 4.0 * r * r / (2.0 * r);
    let mass = 2400.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    sc.time.dt = std::f64::consts::PI * (0.5 * mass / kn).sqrt() / 400.0;
    sc.neighbor.skin = 0.1 * r;
    let mut b = CpuBackend::new(&sc, 1).unwrap();
    let cp = b.concrete_params();
    if gamma_a > 0.0 {
        let acc = (gamma_a / cp.gamma_factor as f64) as f32;
        b.set_wear(0, Wear { abrasion: [acc, 0.0], bond: [0.0; 2] });
        let got = fracture_ratio(&cp, &Wear { abrasion: [acc, 0.0], bond: [0.0; 2] }) as f64;
        assert!((got - gamma_a).abs() < 1e-6, "γ_f {got} vs {gamma_a}");
    }
    let fb = 4.0 * r * r * 2.7e6 * ((1.0 - gamma_a) + 1.0) / 2.0;
    for _ in 0..2000 {
        b.advance(1).unwrap();
        let s = b.snapshot().unwrap();
        let bond = &s.bonds[0];
        if bond.ids[2] != BOND_INTACT {
            assert_eq!(bond.ids[3], BREAK_TENSION);
            return (cp.kn as f64 * bond.xi[3] as f64, fb, true);
        }
    }
    (0.0, fb, false)
}

#[test]
fn uniaxial_pull_breaks_at_the_bond_strength() {
    let r = 0.005f64;
    let kn = 1e9 * 4.0 * r * r / (2.0 * r);
    let mass = 2400.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let fb = 4.0 * r * r * 2.7e6;
    // Peak tension of the undamped pair: 2 v √(k m*) with m* = m/2.
    let v_break = fb / (2.0 * (kn * 0.5 * mass).sqrt());
    let (f, fb_exp, broke) = pull(1.5 * v_break, 0.0);
    eprintln!("tension at break {f:e} N vs f_b {fb_exp:e} N");
    assert!(broke, "must break at 1.5× the critical speed");
    assert!((f - fb_exp).abs() / fb_exp < 5e-3, "broke at {f:e}, f_b = {fb_exp:e}");
    let (_, _, broke) = pull(0.9 * v_break, 0.0);
    assert!(!broke, "must hold below the critical speed");
    // γ_f = 0.5 on one sphere: f_b = A (0.5 σ⁽⁰⁾ + σ⁽⁰⁾)/2.
    let (f, fb_exp, broke) = pull(1.5 * v_break, 0.5);
    eprintln!("γ_f = 0.5: tension at break {f:e} N vs f_b {fb_exp:e} N");
    assert!(broke);
    assert!((fb_exp / fb - 0.75).abs() < 1e-12);
    assert!((f - fb_exp).abs() / fb_exp < 5e-3, "broke at {f:e}, f_b = {fb_exp:e}");
    let (_, _, broke) = pull(0.7 * v_break, 0.5);
    assert!(!broke, "the weakened bond holds below its own critical speed (0.75 v_break)");
}

/// nx × ny × nz simple-cubic block of radius r on the floor, bottom layer anchored.
fn block(nx: usize, ny: usize, nz: usize, r: f64, e_mod: f64) -> (Scene, usize) {
    let mut sc = Scene::empty("block", [-0.05, -0.05, -0.01], [0.15, 0.15, 0.2]);
    sc.gravity = [0.0, 0.0, -9.81];
    let m = sc.add_material(
        Material { name: "concrete".into(), density: 2400.0, youngs_modulus: e_mod, poisson: 0.2 },
        law(1e5, 0.5, 0.5),
    );
    let idx = |i: usize, j: usize, k: usize| (k * ny + j) * nx + i;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let p = [r + 2.0 * r * i as f64, r + 2.0 * r * j as f64, r + 2.0 * r * k as f64];
                sc.add_sphere(p, r, m, [0.0; 3], [0.0; 3]);
            }
        }
    }
    let mut bonds = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let a = idx(i, j, k);
                if i + 1 < nx {
                    bonds.push(BondInit { a, b: Some(idx(i + 1, j, k)) });
                }
                if j + 1 < ny {
                    bonds.push(BondInit { a, b: Some(idx(i, j + 1, k)) });
                }
                if k + 1 < nz {
                    bonds.push(BondInit { a, b: Some(idx(i, j, k + 1)) });
                }
                if k == 0 {
                    bonds.push(BondInit { a, b: None });
                }
            }
        }
    }
    sc.concrete = Some(concrete(m, r, e_mod, bonds));
    (sc, m)
}

#[test]
fn bonded_block_under_gravity_holds_without_drift() {
    let r = 0.005;
    let (mut sc, _) = block(4, 4, 3, r, 30e9);
    let kn = 30e9 * 2.0 * r;
    let mass = 2400.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    sc.time.dt = std::f64::consts::PI * (0.5 * mass / kn).sqrt() / 20.0;
    sc.neighbor.skin = 0.1 * r;
    let mut b = CpuBackend::new(&sc, 2).unwrap();
    let x0: Vec<[f64; 3]> = b.snapshot().unwrap().spheres.iter().map(|s| s.position()).collect();
    b.advance(5000).unwrap();
    let s = b.snapshot().unwrap();
    let drift = s
        .spheres
        .iter()
        .zip(&x0)
        .map(|(sp, x)| {
            let p = sp.position();
            (0..3).map(|k| (p[k] - x[k]).powi(2)).sum::<f64>().sqrt()
        })
        .fold(0.0f64, f64::max);
    let broken = s.bonds.iter().filter(|b| b.ids[2] != BOND_INTACT).count();
    // Elastic sag of three layers: 3 m g / k_n ≈ 1.2e-10 m.
    eprintln!("max displacement {drift:e} m, broken bonds {broken}");
    assert_eq!(broken, 0);
    assert!(drift < 1e-8, "the block drifted {drift:e} m");
}

/// A bonded `nx × ny × nz` block of softened concrete (r = 5 mm, E = 1e8 Pa, so k_n = 1e6 N/m
/// and the step stays practical) with 4 mm gravel spheres at `grains` (position, velocity),
/// β = 4800, dt 1/20 of the bond's half-period, skin r/10. Returns the scene, the gravel
/// material and the grains' body indices.
fn gravel_on_block(nx: usize, ny: usize, nz: usize, grains: &[([f64; 3], [f64; 3])]) -> (Scene, usize, Vec<usize>) {
    let r = 0.005;
    let e_mod = 1e8;
    let (mut sc, mc) = block(nx, ny, nz, r, e_mod);
    let mg = sc.add_material(
        Material { name: "gravel".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        law(1e5, 0.5, 0.5),
    );
    sc.set_pair(mg, mc, law(1e5, 0.3, 0.5));
    let ids = grains.iter().map(|&(x, v)| sc.add_sphere(x, 0.004, mg, v, [0.0; 3])).collect();
    sc.beta = 4800.0;
    let kn = e_mod * 2.0 * r;
    let mass = 2400.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    sc.time.dt = std::f64::consts::PI * (0.5 * mass / kn).sqrt() / 20.0;
    sc.neighbor.skin = 0.1 * r;
    (sc, mg, ids)
}

/// A bonded block of 576 spheres under three gravel grains, 3000 steps on 1, 2 and 3 threads:
/// the same bytes in the bodies, the energy and the wear accounts (the bond, pair and gather
/// passes split a scene this size among the threads; each piece does the serial arithmetic).
#[test]
fn bonded_block_under_impacts_gives_the_same_bits_for_any_thread_count() {
    let grains: Vec<_> = [0.03, 0.06, 0.09]
        .into_iter()
        .enumerate()
        .map(|(k, x)| ([x, 0.02 + 0.03 * k as f64, 0.05], [0.5, -0.2, -2.0]))
        .collect();
    let (sc, _, _) = gravel_on_block(12, 12, 4, &grains);
    assert!(sc.spheres.len() >= 512, "large enough for the passes to split ({})", sc.spheres.len());
    let bytes = |threads: usize| {
        let mut b = CpuBackend::new(&sc, threads).unwrap();
        b.advance(3000).unwrap();
        let s = b.snapshot().unwrap();
        let abraded: f64 = s.wear.iter().map(|w| kahan_value(w.abrasion)).sum();
        let mut v = bytemuck::cast_slice::<Body, u8>(&s.bodies).to_vec();
        v.extend_from_slice(bytemuck::cast_slice::<SphereEnergy, u8>(&s.energy));
        v.extend_from_slice(bytemuck::cast_slice::<Wear, u8>(&s.wear));
        (v, abraded)
    };
    let (one, abraded) = bytes(1);
    assert!(abraded > 0.0, "the grains must hit the block (abrasion energy {abraded:e} J)");
    for threads in [2, 3] {
        assert!(bytes(threads).0 == one, "{threads} threads differ from 1");
    }
}

#[test]
fn gravel_hitting_a_block_gives_the_concrete_half_the_dissipated_energy() {
    let (sc, _, grains) = gravel_on_block(5, 5, 2, &[([0.025, 0.025, 0.03], [0.3, 0.1, -2.0])]);
    let gravel = grains[0];
    let mut b = CpuBackend::new(&sc, 2).unwrap();
    let s0 = b.snapshot().unwrap();
    let e0 = totals(&sc, &s0);
    b.advance(20_000).unwrap();
    let s = b.snapshot().unwrap();
    let e1 = totals(&sc, &s);
    let g = sc.bodies[gravel].first_sphere;
    let conc: f64 = s.wear.iter().map(|w| kahan_value(w.abrasion)).sum();
    let gravel_acc = kahan_value(s.energy[g].acc);
    let touching = (s.energy[g].contacts & 0xffff) + (s.energy[g].contacts >> 16);
    eprintln!("concrete ΣΔE_nm {conc:e} J, gravel account {gravel_acc:e} J, gravel contacts now {touching}");
    assert!(gravel_acc > 1e-4, "the impact must dissipate");
    assert_eq!(touching, 0, "the gravel must have bounced off");
    // Every contact of the gravel sphere is with concrete; each side books ½.
    assert!((conc - gravel_acc).abs() <= 1e-4 * gravel_acc, "{conc:e} vs {gravel_acc:e}");
    let lost = e0.mechanical() - e1.mechanical();
    // The block's bonds still vibrate at the end: kinetic energy sampled at whole steps is off
    // the conserved leapfrog energy by Σ m Δt² a²/8 (~1e-7 J here), which stays below 1e-3.
    let err = (lost - e1.dissipated).abs() / e1.dissipated;
    eprintln!("energy lost {lost:e} J, dissipated {:e} J (bonds {:e}), rel err {err:e}", e1.dissipated, e1.bonds);
    assert!(err < 1e-3, "energy balance off by {err:e}");
    // γ_f identity: Σ γ_f V = β C_w Σ ΔE_nm before clamping (nothing clamps here).
    let cp = b.concrete_params();
    let r: f64 = 0.005; // the block's spheres (gravel_on_block)
    let v = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let gsum: f64 = s.wear.iter().map(|w| fracture_ratio(&cp, w) as f64 * v).sum();
    let want = 4800.0 * 1.11e-7 * conc;
    assert!(gsum < 0.999 * s.wear.len() as f64 * v, "no sphere may be at γ_f = 1 here");
    assert!((gsum - want).abs() <= 1e-5 * want, "Σ γ V {gsum:e} vs β C_w ΣΔE {want:e}");
}

/// The impact of `gravel_hitting_a_block…` on every backend: GPU and CPU agree (per-sphere
/// state, the concrete's abrasion accounts, broken bonds), and GPU runs are bit-identical.
#[test]
fn impact_on_concrete_gpu_matches_cpu_and_is_deterministic() {
    let (sc, _, _) = gravel_on_block(5, 5, 2, &[([0.025, 0.025, 0.03], [0.3, 0.1, -2.0])]);
    let steps = 6000;
    let mut cpu = CpuBackend::new(&sc, 2).unwrap();
    cpu.advance(steps).unwrap();
    let a = cpu.snapshot().unwrap();
    let mut cpu1 = CpuBackend::new(&sc, 1).unwrap();
    cpu1.advance(steps).unwrap();
    let a1 = cpu1.snapshot().unwrap();
    let cpu_bytes = |s: &Snapshot| {
        [bytemuck::cast_slice::<_, u8>(&s.bodies).to_vec(), bytemuck::cast_slice::<_, u8>(&s.wear).to_vec(), bytemuck::cast_slice::<_, u8>(&s.bonds).to_vec()].concat()
    };
    assert!(cpu_bytes(&a) == cpu_bytes(&a1), "CPU: 1 vs 2 threads differ");
    let Some(mut g1) = common::gpu_backend(&sc) else { return };
    let mut g2 = common::gpu_backend(&sc).unwrap();
    g1.advance(steps).unwrap();
    g2.advance(steps).unwrap();
    let (b, b2) = (g1.snapshot().unwrap(), g2.snapshot().unwrap());
    let bytes = |s: &Snapshot| {
        [bytemuck::cast_slice::<_, u8>(&s.bodies).to_vec(), bytemuck::cast_slice::<_, u8>(&s.wear).to_vec(), bytemuck::cast_slice::<_, u8>(&s.bonds).to_vec()].concat()
    };
    assert!(bytes(&b) == bytes(&b2), "two GPU runs differ");
    let report = cdema::sim::compare_snapshots(&sc, &a, &b);
    eprintln!("{report}");
    assert!(report.pass(), "GPU vs CPU:\n{report}");
    let abr = |s: &Snapshot| s.wear.iter().map(|w| kahan_value(w.abrasion)).sum::<f64>();
    let (ca, cb) = (abr(&a), abr(&b));
    eprintln!("concrete ΣΔE_nm cpu {ca:e} gpu {cb:e}");
    assert!(ca > 0.0 && (ca - cb).abs() <= 1e-3 * ca, "abrasion accounts {ca:e} vs {cb:e}");
    let broken = |s: &Snapshot| s.bonds.iter().filter(|x| x.ids[2] != BOND_INTACT).count();
    assert_eq!(broken(&a), broken(&b), "broken bonds");
    let (ea, eb) = (totals(&sc, &a), totals(&sc, &b));
    assert!((ea.bonds - eb.bonds).abs() <= 1e-3 * ea.bonds.abs().max(1e-12), "bond work {:e} vs {:e}", ea.bonds, eb.bonds);
}

/// Ishibashi's relation ΔV = C_w ΔE_nm (×β): a stream of gravel spheres hitting a slab at a
/// known speed and angle. The abraded volume Σ γ_f V equals β C_w × the energy the impacts
/// dissipated on the concrete side (measured independently on the gravel side: every contact
/// of a gravel sphere is with concrete, and each side books half), and the abrasion-depth map
/// integrates to that volume.
#[test]
fn ishibashi_abraded_volume_matches_dissipated_power() {
    let r = 0.005;
    let e_mod = 1e8;
    let (mut sc, mc) = block(10, 10, 2, r, e_mod);
    sc.gravity = [0.0; 3];
    let mg = sc.add_material(
        Material { name: "gravel".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        law(1e5, 0.5, 0.5),
    );
    sc.set_pair(mg, mc, law(1e5, 0.3, 0.4));
    // Independent impacts: the stream's spheres pass through each other (no gravel–gravel
    // stiffness, overlap check off), so every joule in a gravel account comes from the slab.
    sc.set_pair(mg, mg, PairParams { model: MODEL_LINEAR, ..Default::default() });
    sc.blowup.max_overlap_ratio = 10.0;
    // 16 spheres at 2 m/s, 30° from the normal, each aimed at its own spot, arriving in turn.
    let (speed, angle) = (2.0f64, 30f64.to_radians());
    let v = [speed * angle.sin(), 0.0, -speed * angle.cos()];
    let mut gravel = Vec::new();
    for k in 0..16 {
        let (i, j) = (k % 4, k / 4);
        let target = [0.015 + 0.022 * i as f64, 0.015 + 0.022 * j as f64, 0.02 + 0.004];
        let lead = 0.002 + 0.004 * k as f64; // distance before the impact, m
        let p = [target[0] - lead * angle.sin(), target[1], target[2] + lead * angle.cos()];
        gravel.push(sc.add_sphere(p, 0.004, mg, v, [0.0; 3]));
    }
    sc.beta = 100.0;
    let kn = e_mod * 2.0 * r;
    let mass = 2400.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    sc.time.dt = std::f64::consts::PI * (0.5 * mass / kn).sqrt() / 20.0;
    sc.neighbor.skin = 0.1 * r;
    let s0 = CpuBackend::new(&sc, 2).unwrap().snapshot().unwrap();
    let mut b = CpuBackend::new(&sc, 2).unwrap();
    let t_end = 0.1;
    b.advance((t_end / sc.time.dt) as u64).unwrap();
    let s = b.snapshot().unwrap();
    // Dissipated by the impacts, gravel side (its half).
    let d_gravel: f64 = gravel.iter().map(|&g| kahan_value(s.energy[sc.bodies[g].first_sphere].acc)).sum();
    for &g in &gravel {
        let e = s.energy[sc.bodies[g].first_sphere];
        assert_eq!(e.contacts, 0, "every gravel sphere must have bounced off");
    }
    let w = cdema::dem::wear::state(&sc, &s).unwrap();
    assert_eq!(w.spheres_plucked, 0);
    assert!(w.gamma.iter().all(|&g| g < 1.0), "no sphere may saturate here");
    let want = sc.beta * 1.11e-7 * d_gravel;
    eprintln!(
        "dissipated (gravel half) {d_gravel:e} J, abraded {:e} m³, β C_w × that {want:e} m³",
        w.abraded_volume_m3
    );
    assert!(d_gravel > 0.0);
    assert!((w.abraded_volume_m3 - want).abs() <= 1e-4 * want, "{:e} vs {want:e}", w.abraded_volume_m3);
    // Per unit time, both sides over the same interval: the rate relation is the same identity.
    let map = cdema::output::abrasion::depth_map(&sc, &s0, &s, &w.gamma, &w.plucked);
    let integral = map.integral();
    eprintln!("depth map ∫ depth dA = {integral:e} m³ ({:.3e} of the abraded volume)", integral / w.abraded_volume_m3);
    assert!(
        // MODEL.md §2: the depth is the abraded volume per column area, so ∫ depth dA is that
        // volume up to rounding (1e-6, the bound).
        (integral / w.abraded_volume_m3 - 1.0).abs() < 1e-6,
        "depth map integral {integral:e} vs abraded volume {:e}",
        w.abraded_volume_m3
    );
}

/// Strength of bond `b` in the snapshot, N: f_b = A ((1 − γ_a) + (1 − γ_b)) σ⁽⁰⁾ / 2 with the
/// backend's own f32 γ_f (`fracture_ratio`), a foundation bond taking γ_b = γ_a.
fn bond_strength(cp: &ConcreteParams, s: &Snapshot, b: &Bond) -> f64 {
    let ga = fracture_ratio(cp, &s.wear[b.ids[0] as usize]) as f64;
    let gb = if b.ids[1] == NO_PARTNER { ga } else { fracture_ratio(cp, &s.wear[b.ids[1] as usize]) as f64 };
    cp.area as f64 * 0.5 * ((1.0 - ga) + (1.0 - gb)) * cp.sigma0 as f64
}

/// A heavy sphere B hanging from an anchored sphere A (bond A–B vertical, A's foundation bond
/// above), σ⁽⁰⁾ lowered so that the intact bond holds 3 m_B g; four gravel spheres hit B
/// sideways, one every 4 ms, each raising γ_f,B by ≈ 0.25 (β = 7500). Bonds have no damping,
/// so the load on A–B swings between 0 and ≈ 2 m_B g (B was released from the unstretched
/// bond): the bond must break in tension once f_b = A σ⁽⁰⁾ (2 − γ_B)/2 drops below the load.
/// `abrasion` false sets C_w = 0 (the control). Returns (scene, index of A–B in the bond list,
/// B's sphere, steps to run).
fn hanging_pair(abrasion: bool) -> (Scene, usize, usize, u64) {
    let r = 0.005;
    let e_mod = 1e8;
    let mut sc = Scene::empty("hanging", [-0.1, -0.05, 0.0], [0.05, 0.05, 0.15]);
    sc.gravity = [0.0, 0.0, -9.81];
    let mc = sc.add_material(
        Material { name: "concrete".into(), density: 2400.0, youngs_modulus: e_mod, poisson: 0.2 },
        law(1e5, 0.5, 0.5),
    );
    let mg = sc.add_material(
        Material { name: "gravel".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        law(1e5, 0.5, 0.5),
    );
    sc.set_pair(mg, mc, law(1e5, 0.3, 0.0));
    // The stream's spheres pass through each other (bounced ones meet incoming ones).
    sc.set_pair(mg, mg, PairParams { model: MODEL_LINEAR, ..Default::default() });
    sc.blowup.max_overlap_ratio = 10.0;
    let z_a = 0.1;
    let z_b = z_a - 2.0 * r;
    sc.add_sphere([0.0, 0.0, z_a], r, mc, [0.0; 3], [0.0; 3]);
    let b = sc.add_sphere([0.0, 0.0, z_b], r, mc, [0.0; 3], [0.0; 3]);
    sc.bodies[b].mass *= 100.0;
    sc.bodies[b].inertia = sc.bodies[b].inertia.map(|i| 100.0 * i);
    let m_b = sc.bodies[b].mass;
    let mut c = concrete(mc, r, e_mod, vec![BondInit { a: 0, b: Some(1) }, BondInit { a: 0, b: None }]);
    c.tensile_strength = 3.0 * m_b * 9.81 / (4.0 * r * r);
    c.cw = if abrasion { 1.11e-7 } else { 0.0 };
    sc.concrete = Some(c);
    sc.beta = 7500.0;
    // Gravel: 4 mm, 1 m/s along +x, dropped from the height that gravity brings to B's centre
    // at the moment of impact.
    let (rg, v) = (0.004, 1.0);
    for k in 0..4 {
        let t_hit = 0.001 + 0.004 * k as f64;
        let x = -(r + rg) - v * t_hit;
        sc.add_sphere([x, 0.0, z_b + 0.5 * 9.81 * t_hit * t_hit], rg, mg, [v, 0.0, 0.0], [0.0; 3]);
    }
    let kn = e_mod * 2.0 * r;
    let mass = 2400.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    sc.time.dt = std::f64::consts::PI * (0.5 * mass / kn).sqrt() / 20.0;
    sc.neighbor.skin = 0.1 * r;
    let steps = (0.02 / sc.time.dt) as u64;
    let sb = sc.bodies[b].first_sphere;
    (sc, 0, sb, steps)
}

/// Issue 12 §6 (a): a bond below its intact strength breaks because γ_f of an end grew during
/// the run, at the step where the weakened f_b (computed from the snapshot's γ_f) first falls
/// below the bond's tension, on every backend; without abrasion (C_w = 0) it never breaks.
#[test]
fn bond_breaks_when_abrasion_lowers_its_strength_below_the_load() {
    let (sc, k, sb, steps) = hanging_pair(true);
    let mut found = Vec::new();
    for mut be in common::backends(&sc) {
        let cp = concrete_params(&sc);
        let mut brk = None;
        for step in 1..=steps {
            be.advance(1).unwrap();
            let s = be.snapshot().unwrap();
            let bd = &s.bonds[k];
            let tension = cp.kn as f64 * bd.xi[3] as f64;
            let fb = bond_strength(&cp, &s, bd);
            let g = fracture_ratio(&cp, &s.wear[sb]) as f64;
            // f32 strength check vs its f64 re-evaluation: 1e-6 relative.
            if bd.ids[2] == BOND_INTACT {
                assert!(tension <= fb * (1.0 + 1e-6), "{}: step {step}: tension {tension} N over f_b {fb} N yet intact", be.kind());
                continue;
            }
            assert_eq!(bd.ids[3], BREAK_TENSION, "{}", be.kind());
            assert_eq!(bd.broken[3] as u64, step, "{}: break step recorded", be.kind());
            assert!(tension >= fb * (1.0 - 1e-6), "{}: broke at {tension} N below f_b {fb} N", be.kind());
            let fb0 = cp.area as f64 * cp.sigma0 as f64;
            assert!(tension < 0.9 * fb0, "{}: the intact bond ({fb0} N) would have held {tension} N", be.kind());
            assert!(g > 0.5 && g < 1.0, "{}: γ_f,B = {g} at the break", be.kind());
            assert_eq!(s.bonds[1].ids[2], BOND_INTACT, "the foundation bond holds");
            eprintln!(
                "{}: bond broke at step {step} (t = {:.4e} s): tension {tension:.4} N, f_b {fb:.4} N (intact {fb0:.4} N), γ_f,B {g:.4}",
                be.kind(),
                step as f64 * sc.time.dt
            );
            brk = Some((step, g));
            break;
        }
        found.push(brk.unwrap_or_else(|| panic!("{}: the abraded bond never broke", be.kind())));
    }
    if let [(s0, g0), (s1, g1)] = found[..] {
        // Same algorithm, f32 accounts summed in another order by the GPU: the break step
        // agrees to one step and γ_f to 1e-3.
        assert!(s0.abs_diff(s1) <= 1 && (g0 - g1).abs() < 1e-3, "CPU {s0} / {g0} vs GPU {s1} / {g1}");
    }
    // Control: the same impacts without abrasion leave the bond intact.
    let (sc, k, _, steps) = hanging_pair(false);
    let mut be = CpuBackend::new(&sc, 1).unwrap();
    be.advance(steps).unwrap();
    assert_eq!(be.snapshot().unwrap().bonds[k].ids[2], BOND_INTACT, "C_w = 0: the bond must hold");
}

/// The concrete constants in device layout (the same for every backend: built from the scene).
fn concrete_params(sc: &Scene) -> ConcreteParams {
    CpuBackend::new(sc, 1).unwrap().concrete_params()
}

/// Issue 12 §6 (b): a sphere whose γ_f reaches 1 loses all of its bonds at that step
/// (MODEL.md §2) and falls out. A ceiling of three anchored spheres with a row of three bonded
/// below it; a gravel sphere hits the middle one of the lower row from below, with β so large
/// that the one impact takes γ_f past 1 (σ⁽⁰⁾ is the real 2.7 MPa: the ≈ 10 N impact cannot
/// break a 270 N bond by load). At the first step where the backend's γ_f of that sphere reads
/// 1, its three bonds break (mode "abraded", that step) and no other; gravity then pulls it
/// down, held by nothing but its unbonded neighbours' contacts, and `wear::state` counts it
/// plucked.
#[test]
fn fully_abraded_sphere_loses_its_bonds_and_falls_out() {
    let r = 0.005;
    let e_mod = 1e8;
    let mut sc = Scene::empty("ceiling", [-0.05, -0.05, 0.0], [0.05, 0.05, 0.15]);
    sc.gravity = [0.0, 0.0, -9.81];
    let mc = sc.add_material(
        Material { name: "concrete".into(), density: 2400.0, youngs_modulus: e_mod, poisson: 0.2 },
        law(1e5, 0.5, 0.5),
    );
    let mg = sc.add_material(
        Material { name: "gravel".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        law(1e5, 0.5, 0.5),
    );
    sc.set_pair(mg, mc, law(1e5, 0.3, 0.5));
    let (z_top, z_low) = (0.1, 0.1 - 2.0 * r);
    for z in [z_top, z_low] {
        for i in 0..3 {
            sc.add_sphere([2.0 * r * (i as f64 - 1.0), 0.0, z], r, mc, [0.0; 3], [0.0; 3]);
        }
    }
    // Spheres 0–2 the ceiling (anchored), 3–5 the lower row; target: sphere 4.
    let mut bonds = Vec::new();
    for a in 0..6 {
        if a % 3 < 2 {
            bonds.push(BondInit { a, b: Some(a + 1) });
        }
        if a < 3 {
            bonds.push(BondInit { a, b: Some(a + 3) });
            bonds.push(BondInit { a, b: None });
        }
    }
    bonds.sort_by_key(|b| (b.a, b.b.unwrap_or(usize::MAX)));
    sc.concrete = Some(concrete(mc, r, e_mod, bonds));
    let target = 4;
    let rg = 0.004;
    sc.add_sphere([0.0, 0.0, z_low - r - rg - 0.0005], rg, mg, [0.0, 0.0, 1.5], [0.0; 3]);
    sc.beta = 50_000.0;
    let kn = e_mod * 2.0 * r;
    let mass = 2400.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    sc.time.dt = std::f64::consts::PI * (0.5 * mass / kn).sqrt() / 20.0;
    sc.neighbor.skin = 0.1 * r;
    let cp = concrete_params(&sc);
    let of_target = |b: &Bond| b.ids[0] as usize == target || b.ids[1] as usize == target;
    let mut results = Vec::new();
    for mut be in common::backends(&sc) {
        let kind = be.kind();
        // Step through the impact until γ_f of the target reads 1.
        let mut hit = None;
        for step in 1..=2000u64 {
            be.advance(1).unwrap();
            let s = be.snapshot().unwrap();
            let g = fracture_ratio(&cp, &s.wear[target]);
            for b in &s.bonds {
                let want_intact = !(g >= 1.0 && of_target(b));
                assert_eq!(b.ids[2] == BOND_INTACT, want_intact, "{kind}: step {step}, γ_f {g}, bond {:?}", b.ids);
                if !want_intact {
                    assert_eq!((b.ids[3], b.broken[3] as u64), (BREAK_ABRADED, step), "{kind}: mode and step");
                }
            }
            assert!(s.wear.iter().enumerate().all(|(i, w)| i == target || fracture_ratio(&cp, w) < 1.0));
            if g >= 1.0 {
                hit = Some(step);
                break;
            }
        }
        let hit = hit.unwrap_or_else(|| panic!("{kind}: γ_f never reached 1"));
        // Then it falls: 40 ms of free fall is 7.8 mm, more than 1.5 r below its place.
        be.advance((0.04 / sc.time.dt) as u64).unwrap();
        let s = be.snapshot().unwrap();
        let z = s.spheres[target].position()[2];
        let w = cdema::dem::wear::state(&sc, &s).unwrap();
        let breaks = cdema::dem::wear::breaks(&sc, &s);
        eprintln!("{kind}: γ_f reached 1 at step {hit}; 40 ms later the sphere is {:.3e} m below its place", z_low - z);
        assert!(z < z_low - 1.5 * r, "{kind}: the abraded sphere stayed at z = {z}");
        assert_eq!((w.spheres_plucked, w.bonds_broken), (1, 3), "{kind}");
        assert!(w.plucked[target]);
        assert_eq!(breaks.len(), 3);
        assert!(breaks.iter().all(|e| e.mode == "abraded" && (e.time_s - hit as f64 * sc.time.dt).abs() < 1e-12));
        // The anchored ceiling stays (its springs' static and impact deflections are µm); the
        // other two of the lower row keep their bonds (bonds_broken = 3 above) and swing
        // where the falling sphere pushed them.
        for i in 0..3 {
            let (p, p0) = (s.spheres[i].position(), sc.bodies[i].position);
            assert!((0..3).all(|k| (p[k] - p0[k]).abs() < 1e-5), "{kind}: ceiling sphere {i} moved");
        }
        results.push((hit, z));
    }
    if let [(h0, z0), (h1, z1)] = results[..] {
        // Same algorithm; the GPU's f32 sums may cross γ_f = 1 one step apart, and the fall
        // (contacts with the neighbours) is then compared to 0.5 mm.
        assert!(h0.abs_diff(h1) <= 1 && (z0 - z1).abs() < 5e-4, "CPU {h0} / {z0} vs GPU {h1} / {z1}");
    }
}

/// Issue 12 §6 (c): `concrete_contacts_feed`. Two bonded concrete spheres fly apart fast
/// enough to break their bond, bounce off two walls (wall contacts never feed Σ ΔE_nm) and
/// collide head-on. Over the collision, from free flight before to free flight after (no
/// force acts then, so the kinetic energy is exact), the spheres' Σ ΔE_nm must grow by the
/// kinetic energy the collision lost when the flag is on, and stay exactly 0 when it is off.
#[test]
fn concrete_contacts_feed_books_concrete_collisions_after_the_bond_broke() {
    let r: f64 = 0.005;
    let e_mod = 1e7;
    let kn = e_mod * 2.0 * r;
    let mass = 2400.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    for feed in [true, false] {
        let mut sc = Scene::empty("feed", [-0.02, -0.01, -0.01], [0.02, 0.01, 0.01]);
        let m = sc.add_material(
            Material { name: "concrete".into(), density: 2400.0, youngs_modulus: e_mod, poisson: 0.2 },
            law(1e5, 0.5, 0.0),
        );
        let sigma0 = 2.0 * (kn * 0.5 * mass).sqrt() * 0.2 / (4.0 * r * r); // v_break = 0.2 m/s
        sc.add_sphere([-r, 0.0, 0.0], r, m, [-0.3, 0.0, 0.0], [0.0; 3]);
        sc.add_sphere([r, 0.0, 0.0], r, m, [0.3, 0.0, 0.0], [0.0; 3]);
        for x in [-1.0f64, 1.0] {
            sc.add_wall(cdema::scene::WallShape::Plane { point: [x * 0.013, 0.0, 0.0], normal: [-x, 0.0, 0.0] }, m);
        }
        let mut c = concrete(m, r, e_mod, vec![BondInit { a: 0, b: Some(1) }]);
        c.tensile_strength = sigma0;
        c.concrete_contacts_feed = feed;
        sc.concrete = Some(c);
        sc.beta = 1.0;
        sc.time.dt = std::f64::consts::PI * (0.5 * mass / kn).sqrt() / 20.0;
        sc.neighbor.skin = 0.1 * r;
        let mut got = Vec::new();
        for mut be in common::backends(&sc) {
            let kind = be.kind();
            // Samples every 10 steps (free flights last hundreds): (KE, Σ ΔE_nm, sphere
            // contacts, wall contacts, bond intact).
            let mut samples = Vec::new();
            for _ in 0..600 {
                be.advance(10).unwrap();
                let s = be.snapshot().unwrap();
                let e = totals(&sc, &s);
                let acc: f64 = s.wear.iter().map(|w| kahan_value(w.abrasion)).sum();
                let sph: u32 = s.energy.iter().map(|x| x.contacts & 0xffff).sum();
                let wall: u32 = s.energy.iter().map(|x| x.contacts >> 16).sum();
                samples.push((e.kinetic, acc, sph, wall, s.bonds[0].ids[2] == BOND_INTACT));
            }
            let first_touch = samples.iter().position(|x| x.2 > 0).unwrap_or_else(|| panic!("{kind}: no collision"));
            assert!(!samples[first_touch].4, "{kind}: the bond broke before the collision");
            assert!(samples[..first_touch].iter().any(|x| x.3 > 0), "{kind}: they bounced off the walls first");
            let before = samples[..first_touch].iter().rposition(|x| x.2 == 0 && x.3 == 0).unwrap();
            let after = first_touch + samples[first_touch..].iter().position(|x| x.2 == 0 && x.3 == 0).unwrap();
            assert!(samples[before..after].iter().all(|x| x.3 == 0), "{kind}: a wall touched during the collision");
            let lost = samples[before].0 - samples[after].0;
            let booked = samples[after].1 - samples[before].1;
            eprintln!(
                "{kind}, feed {feed}: collision lost {lost:.6e} J of kinetic energy, Σ ΔE_nm grew {booked:.6e} J ({:.1e} of it)",
                (booked - lost) / lost
            );
            assert!(lost > 0.1 * samples[before].0, "{kind}: the collision must dissipate (e = 0.5)");
            if feed {
                // The trapezoid energy term of a contact sums, over a whole collision, to the
                // energy it dissipated (the spring's work cancels once apart); what is left is
                // f32 rounding of the compensated accounts: measured 2e-8, bound 1e-6.
                assert!((booked - lost).abs() <= 1e-6 * lost, "{kind}: booked {booked:e} vs lost {lost:e}");
            } else {
                assert_eq!(samples.last().unwrap().1, 0.0, "{kind}: feed off books nothing");
            }
            got.push((lost, booked));
        }
        if let [(l0, b0), (l1, b1)] = got[..] {
            // GPU vs CPU, f32 contact sums: 1e-4 of the energy lost.
            assert!((l0 - l1).abs() <= 1e-4 * l0 && (b0 - b1).abs() <= 1e-4 * l0, "CPU {l0} / {b0} vs GPU {l1} / {b1}");
        }
    }
}
