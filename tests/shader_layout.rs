//! Every struct of `src/dem/types.rs` (and the scan's `ScanParams`) has a WGSL twin whose
//! field offsets and size, by naga's layouter, equal the Rust `offset_of!` / `size_of`. A Rust
//! array field `x: [T; N]` may be mirrored by one member `x` or by scalars `x_0 .. x_{N-1}`.
//! No device needed.

use std::mem::{offset_of, size_of};

use cdema::dem::types::*;
use cdema::gpu::scan::ScanParams;
use cdema::gpu::shaders;

/// (field name, offset, size) of a Rust struct.
macro_rules! fields {
    ($t:ty { $($f:ident),* $(,)? }) => {{
        let v: Vec<(&'static str, usize, usize)> = vec![$((
            stringify!($f),
            offset_of!($t, $f),
            {
                fn sz<T>(_: fn(&$t) -> &T) -> usize { size_of::<T>() }
                sz(|x: &$t| &x.$f)
            },
        )),*];
        (stringify!($t), size_of::<$t>(), v)
    }};
}

fn check(module: &naga::Module, layouter: &naga::proc::Layouter, name: &str, size: usize, fields: &[(&str, usize, usize)]) -> Vec<String> {
    let mut errs = Vec::new();
    let Some((h, ty)) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)) else {
        return vec![format!("{name}: no WGSL struct of that name")];
    };
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        return vec![format!("{name}: not a struct in WGSL")];
    };
    if *span as usize != size || layouter[h].size as usize != size {
        errs.push(format!("{name}: WGSL size {span}, Rust size {size}"));
    }
    let mut covered = 0usize;
    for (f, off, fsize) in fields {
        if let Some(m) = members.iter().find(|m| m.name.as_deref() == Some(*f)) {
            let msize = layouter[m.ty].size as usize;
            if m.offset as usize != *off || msize != *fsize {
                errs.push(format!(
                    "{name}.{f}: WGSL offset {} size {msize}, Rust offset {off} size {fsize}",
                    m.offset
                ));
            }
            covered += 1;
            continue;
        }
        // Split scalars f_0, f_1, ...
        let parts: Vec<_> = (0..)
            .map_while(|k| members.iter().find(|m| m.name.as_deref() == Some(&format!("{f}_{k}"))))
            .collect();
        if parts.is_empty() {
            errs.push(format!("{name}.{f}: missing in WGSL"));
            continue;
        }
        let mut at = *off;
        for m in &parts {
            if m.offset as usize != at {
                errs.push(format!("{name}.{f}: split member at {} expected {at}", m.offset));
            }
            at += layouter[m.ty].size as usize;
        }
        if at != off + fsize {
            errs.push(format!("{name}.{f}: split members cover {} bytes, Rust {fsize}", at - off));
        }
        covered += parts.len();
    }
    if covered != members.len() {
        errs.push(format!("{name}: WGSL has {} members, Rust fields cover {covered}", members.len()));
    }
    errs
}

#[test]
fn wgsl_twins_match_rust_layout() {
    let src = cdema::shaders::assemble_with(cdema::shaders::DEM, &["common/types.wgsl"], "").unwrap();
    let (module, _) = shaders::validate("common/types.wgsl", &src).unwrap();
    let scan_src = cdema::shaders::assemble("common/scan.wgsl").unwrap();
    let (scan_module, _) = shaders::validate("common/scan.wgsl", &scan_src).unwrap();
    let structs = vec![
        fields!(PairParams { model, damping, clip, _pad0, kn, kt, damp, tdamp, friction, _pad1 }),
        fields!(WallGpu { a, b, c, vel, kind, material, _pad }),
        fields!(PlaneGpu { point, normal }),
        fields!(SceneUniform { pairs, walls, planes, n_materials, n_walls, n_outflow, n_passage }),
        fields!(Params {
            n_spheres, n_bodies, n_walls, nbr_cap, grid_dims, grid_origin, gravity, dt, one, skin,
            max_overlap_ratio, prime, _pad, _pad2
        }),
        fields!(Body { pos_mass, pos_lo, quat, vel, omega, ang_mom, inertia, members }),
        fields!(Sphere { pos_r, pos_lo, vel_m, omega, ids }),
        fields!(SphereOld { vel, omega }),
        fields!(ConcreteParams {
            kn, ks, sigma0, area, cohesion, shear_mu, gamma_factor, shear_on, material,
            concrete_feed, n_bonds, bond_cap
        }),
        fields!(Wear { abrasion, bond }),
        fields!(Bond { ids, anchor, anchor_lo, xi, force, normal, broken }),
        fields!(BondOut { f_de, ta_el, tb }),
        fields!(ContactHist { xi_d, force, normal }),
        fields!(PairOut { f_de, ti_el, tj_on }),
        fields!(WallHist { xi_d, force, normal, energy }),
        fields!(SphereEnergy { acc, elastic, contacts }),
        fields!(ForceTorque { force, torque }),
        fields!(Status {
            step, rebuild_flag, rebuilds, err_step, err_sphere, err_kind, max_neighbors,
            max_contacts, _pad
        }),
    ];
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let mut errs = Vec::new();
    for (name, size, f) in &structs {
        errs.extend(check(&module, &layouter, name, *size, f));
    }
    let mut scan_layouter = naga::proc::Layouter::default();
    scan_layouter.update(scan_module.to_ctx()).unwrap();
    let (name, size, f) = fields!(ScanParams { n, n_blocks, _pad0, _pad1 });
    errs.extend(check(&scan_module, &scan_layouter, name, size, &f));
    assert!(errs.is_empty(), "layout mismatches:\n{}", errs.join("\n"));
    assert_eq!(structs.len(), 18, "every struct of types.rs is checked");
}

/// The coupling's host structs (`src/coupling/gpu/mod.rs`) against `shaders/coupling/types.wgsl`.
#[test]
fn coupling_twins_match_rust_layout() {
    use cdema::coupling::gpu::{BodyCoupling, BodyExchange, BodyRefill, CouplingParams};
    let src = cdema::shaders::assemble_with(cdema::shaders::COUPLING, &["common/types.wgsl", "coupling/types.wgsl"], "").unwrap();
    let (module, _) = shaders::validate("coupling/types.wgsl", &src).unwrap();
    let structs = vec![
        fields!(CouplingParams { origin_h, cells, periodic, subsamples, n_bodies, n_spheres, search, gravity_dt, unloaded, water_density, fluid_part, skin_rate, open }),
        fields!(BodyCoupling { box_lo, box_hi, centre, vel, omega, sums }),
        fields!(BodyExchange { free_vel, field_omega, switched, outside, outside_last }),
        fields!(BodyRefill { hidden, air }),
    ];
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let mut errs = Vec::new();
    for (name, size, f) in &structs {
        errs.extend(check(&module, &layouter, name, *size, f));
    }
    assert!(errs.is_empty(), "layout mismatches:\n{}", errs.join("\n"));
}

/// The figure renderer's host structs (`src/output/render.rs`, `render_gpu.rs`) against
/// `shaders/output/render.wgsl` (the vertex-input structs laid out as 32-byte elements).
#[test]
fn render_twins_match_rust_layout() {
    use cdema::output::render::{Sprite, WaterVertex};
    use cdema::output::render_gpu::ViewUniform;
    let src = cdema::shaders::assemble("output/render.wgsl").unwrap();
    let (module, _) = shaders::validate("output/render.wgsl", &src).unwrap();
    let structs = vec![
        fields!(ViewUniform { size, depth_per_px, ambient, light }),
        fields!(Sprite { centre_depth_radius, colour }),
        fields!(WaterVertex { position, colour }),
    ];
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let mut errs = Vec::new();
    for (name, size, f) in &structs {
        errs.extend(check(&module, &layouter, name, *size, f));
    }
    assert!(errs.is_empty(), "layout mismatches:\n{}", errs.join("\n"));
}
