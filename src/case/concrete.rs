//! The `concrete` section: simple-cubic lattices of bonded spheres (MODEL.md §2–3).
//!
//! Each region `[min, max]` holds spheres of radius r_c at min + r_c + 2 r_c·(i, j, k), as many
//! as fit on each axis (n = ⌊(max − min) / 2 r_c⌋). Every sphere becomes a one-sphere body.
//! Bonds join spheres whose centres are 2 r_c apart along one axis (face neighbours), within a
//! region and across regions whose lattices touch; spheres on the region's `anchor_faces` get a
//! bond to the fixed foundation. Sphere–sphere bonds have `a < b`; the bond list is sorted by
//! (a, b) with a sphere's foundation bond after its sphere bonds.

use std::collections::HashMap;
use std::path::Path;

use crate::error::{Error, Result};
use crate::scene::BondInit;

use super::generate::Placed;
use super::schema::{ConcreteSpec, V3};

/// Default Young's modulus of the bonds, Pa.
pub const DEFAULT_YOUNGS: f64 = 30e9;
/// Default k_s / k_n.
pub const DEFAULT_SHEAR_RATIO: f64 = 0.2;
/// Default σ_t,max⁽⁰⁾, Pa.
pub const DEFAULT_TENSILE: f64 = 2.7e6;
/// Default C_w, m³/J.
pub const DEFAULT_CW: f64 = 1.11e-7;
/// Default depth-map cell, m.
pub const DEFAULT_MAP_CELL: f64 = 0.01;
/// Default bond slots per sphere (6 face bonds + 1 foundation bond).
pub const DEFAULT_BOND_CAPACITY: u32 = 7;
/// Largest accepted bond capacity.
pub const MAX_BOND_CAPACITY: u32 = 64;
/// Largest number of concrete spheres a case may generate.
pub const MAX_SPHERES: u64 = 20_000_000;

/// k_s / k_n from a Poisson ratio: (1 − 4ν)/(1 + ν) (the relation of a random isotropic
/// packing of bonded spheres under uniform strain; a simple-cubic lattice with face bonds only
/// has ν = 0 for any ratio, so this is a convention that lets a case quote a material's ν).
pub fn shear_ratio_from_poisson(nu: f64) -> f64 {
    (1.0 - 4.0 * nu) / (1.0 + nu)
}

/// The resolved parameters and generated lattice.
pub struct Built {
    /// One entry per concrete sphere, in scene order.
    pub placed: Vec<Placed>,
    /// Bonds with global sphere indices (the first concrete sphere has index `first`).
    pub bonds: Vec<BondInit>,
    /// Most bonds of one sphere.
    pub needed_capacity: u32,
    pub bond_capacity: u32,
    pub youngs_modulus: f64,
    pub shear_ratio: f64,
    pub tensile_strength: f64,
    pub shear_failure: Option<(f64, f64)>,
    pub cw: f64,
    pub map_cell: f64,
    pub map_min: [f64; 2],
    pub map_max: [f64; 2],
    /// Lattice extent of every region: lower and upper sphere surface, m (for feed checks).
    pub boxes: Vec<(V3, V3)>,
}

const FACES: [&str; 6] = ["x-", "x+", "y-", "y+", "z-", "z+"];

/// Build the lattice. `first`: scene index the first concrete sphere will get; `material`,
/// `density`: the checked concrete material; `si`: SI sanity ranges apply.
#[allow(clippy::too_many_arguments)]
pub fn build(
    spec: &ConcreteSpec,
    file: &Path,
    material: usize,
    density: f64,
    first: usize,
    dmin: V3,
    dmax: V3,
    si: bool,
) -> Result<Built> {
    let err = |path: &str, msg: String| Error::case(file, path, msg);
    let r = spec.radius;
    if !(r > 0.0 && r.is_finite()) {
        return Err(err(
            "concrete.radius",
            format!("radius {r} m (expected > 0)"),
        ));
    }
    if si && r > super::si::MAX_RADIUS {
        return Err(err(
            "concrete.radius",
            format!(
                "radius {r} m is outside the SI sanity range (expected at most {} m)",
                super::si::MAX_RADIUS
            ),
        ));
    }
    let e = spec.youngs_modulus.unwrap_or(DEFAULT_YOUNGS);
    if !(e > 0.0 && e.is_finite()) {
        return Err(err(
            "concrete.youngs_modulus",
            format!("Young's modulus {e} Pa (expected > 0)"),
        ));
    }
    if si && e > super::si::MAX_YOUNGS {
        return Err(err(
            "concrete.youngs_modulus",
            format!(
                "Young's modulus {e} Pa is outside the SI sanity range (expected at most {} Pa)",
                super::si::MAX_YOUNGS
            ),
        ));
    }
    if si
        && e < DEFAULT_YOUNGS
        && spec
            .softening_note
            .as_deref()
            .is_none_or(|n| n.trim().is_empty())
    {
        return Err(err(
            "concrete.youngs_modulus",
            format!(
                "Young's modulus {e} Pa is softened below concrete's {DEFAULT_YOUNGS} Pa without \
                 a reason (expected concrete.softening_note saying why, e.g. to allow a larger dt)"
            ),
        ));
    }
    let shear_ratio = match (spec.shear_ratio, spec.poisson) {
        (Some(_), Some(_)) => {
            return Err(err(
                "concrete",
                "both shear_ratio and poisson given (expected one of them)".into(),
            ))
        }
        (Some(a), None) => {
            if !(a >= 0.0 && a.is_finite()) {
                return Err(err(
                    "concrete.shear_ratio",
                    format!("shear_ratio {a} (expected ≥ 0)"),
                ));
            }
            a
        }
        (None, Some(nu)) => {
            if !(nu > -1.0 && nu <= 0.25) {
                return Err(err(
                    "concrete.poisson",
                    format!(
                        "Poisson ratio {nu} (expected −1 < ν ≤ 0.25, so that k_s/k_n = \
                         (1 − 4ν)/(1 + ν) ≥ 0)"
                    ),
                ));
            }
            shear_ratio_from_poisson(nu)
        }
        (None, None) => DEFAULT_SHEAR_RATIO,
    };
    let non_neg = |path: &str, what: &str, v: f64, unit: &str| -> Result<f64> {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(err(path, format!("{what} {v} {unit} (expected ≥ 0)")));
        }
        Ok(v)
    };
    let tensile = non_neg(
        "concrete.tensile_strength",
        "tensile strength",
        spec.tensile_strength.unwrap_or(DEFAULT_TENSILE),
        "Pa",
    )?;
    let shear_failure = match &spec.shear_failure {
        None => None,
        Some(s) => Some((
            non_neg(
                "concrete.shear_failure.cohesion",
                "cohesion",
                s.cohesion,
                "Pa",
            )?,
            non_neg(
                "concrete.shear_failure.friction",
                "friction",
                s.friction,
                "",
            )?,
        )),
    };
    let cw = non_neg("concrete.cw", "C_w", spec.cw.unwrap_or(DEFAULT_CW), "m³/J")?;
    let map_cell = spec.map_cell.unwrap_or(DEFAULT_MAP_CELL);
    if !(map_cell > 0.0 && map_cell.is_finite()) {
        return Err(err(
            "concrete.map_cell",
            format!("map_cell {map_cell} m (expected > 0)"),
        ));
    }
    if spec.regions.is_empty() {
        return Err(err(
            "concrete.regions",
            "no regions (expected at least one)".into(),
        ));
    }

    // Lattices.
    let d = 2.0 * r;
    let mut placed = Vec::new();
    let mut anchored: Vec<bool> = Vec::new();
    let mut boxes: Vec<(V3, V3)> = Vec::new();
    let mut total: u64 = 0;
    for (ri, reg) in spec.regions.iter().enumerate() {
        let p = format!("concrete.regions[{ri}]");
        let mut n = [0u64; 3];
        for k in 0..3 {
            if !(reg.min[k] < reg.max[k]) {
                return Err(err(
                    &format!("{p}.max"),
                    format!(
                        "max[{k}] = {} is not above min[{k}] = {} (expected min < max)",
                        reg.max[k], reg.min[k]
                    ),
                ));
            }
            if !(reg.min[k] >= dmin[k]) {
                return Err(err(
                    &format!("{p}.min"),
                    format!(
                        "min {:?} lies outside the domain (expected min[{k}] ≥ {} on axis {k})",
                        reg.min, dmin[k]
                    ),
                ));
            }
            if !(reg.max[k] <= dmax[k]) {
                return Err(err(
                    &format!("{p}.max"),
                    format!(
                        "max {:?} lies outside the domain (expected max[{k}] ≤ {} on axis {k})",
                        reg.max, dmax[k]
                    ),
                ));
            }
            let ext = reg.max[k] - reg.min[k];
            let c = (ext / d * (1.0 + 1e-9)).floor();
            if c < 1.0 {
                return Err(err(
                    &format!("{p}.max"),
                    format!(
                        "the region is {ext} m thick on axis {k}, too thin for one layer \
                         (expected at least 2 r_c = {d} m)"
                    ),
                ));
            }
            n[k] = c as u64;
        }
        let count = n[0].saturating_mul(n[1]).saturating_mul(n[2]);
        total = total.saturating_add(count);
        if total > MAX_SPHERES {
            return Err(err(
                &p,
                format!(
                    "the regions hold {total} or more spheres of radius {r} m (expected at most \
                     {MAX_SPHERES})"
                ),
            ));
        }
        let mut faces = [false; 6];
        for (fi, f) in reg.anchor_faces.iter().enumerate() {
            match FACES.iter().position(|x| x == f) {
                Some(k) => faces[k] = true,
                None => {
                    return Err(err(
                        &format!("{p}.anchor_faces[{fi}]"),
                        format!("unknown face `{f}` (expected one of {FACES:?})"),
                    ))
                }
            }
        }
        // Sphere order: x fastest, then y, then z.
        for kz in 0..n[2] {
            for ky in 0..n[1] {
                for kx in 0..n[0] {
                    let ijk = [kx, ky, kz];
                    let pos = [0, 1, 2].map(|a| reg.min[a] + r + d * ijk[a] as f64);
                    let mut anchor = false;
                    for a in 0..3 {
                        anchor |= faces[2 * a] && ijk[a] == 0;
                        anchor |= faces[2 * a + 1] && ijk[a] == n[a] - 1;
                    }
                    anchored.push(anchor);
                    placed.push(Placed {
                        position: pos,
                        radius: r,
                        velocity: [0.0; 3],
                        angular_velocity: [0.0; 3],
                        density,
                        material,
                        source: p.clone(),
                        label: format!("lattice point ({kx}, {ky}, {kz})"),
                    });
                }
            }
        }
        let hi = [0, 1, 2].map(|a| reg.min[a] + d * n[a] as f64);
        for (oi, (olo, ohi)) in boxes.iter().enumerate() {
            if (0..3).all(|a| reg.min[a].max(olo[a]) < hi[a].min(ohi[a]) - 1e-6 * r) {
                return Err(err(
                    &p,
                    format!(
                        "its lattice ({:?} to {hi:?}) overlaps that of concrete.regions[{oi}] \
                         ({olo:?} to {ohi:?}) (expected regions that at most touch)",
                        reg.min
                    ),
                ));
            }
        }
        // The depth map's lattice columns (src/output/abrasion.rs) must not overlap: regions
        // above one another share their columns (x–y offsets a multiple of 2 r_c).
        for (oi, (olo, ohi)) in boxes.iter().enumerate() {
            let over_xy = (0..2).all(|a| reg.min[a].max(olo[a]) < hi[a].min(ohi[a]) - 1e-6 * r);
            let off = |a: usize| {
                let q = (reg.min[a] - olo[a]) / d;
                (q - q.round()).abs() * d
            };
            if over_xy && (off(0) > 1e-6 * r || off(1) > 1e-6 * r) {
                return Err(err(
                    &format!("{p}.min"),
                    format!(
                        "its lattice lies above or below that of concrete.regions[{oi}] with an x–y \
                         offset of ({:e}, {:e}) m, not a multiple of 2 r_c = {d} m, so their lattice \
                         columns overlap and the abrasion-depth map cannot assign them (expected \
                         min[0] − {} and min[1] − {} to be multiples of {d} m)",
                        reg.min[0] - olo[0],
                        reg.min[1] - olo[1],
                        olo[0],
                        olo[1]
                    ),
                ));
            }
        }
        boxes.push((reg.min, hi));
    }

    // Face-neighbour bonds: a sphere 2 r_c away along +x, +y or +z (within 1e-6 r_c).
    let key = |q: &V3| [0, 1, 2].map(|a| (q[a] / d).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, s) in placed.iter().enumerate() {
        grid.entry(key(&s.position)).or_default().push(i);
    }
    let tol = 1e-6 * r;
    let mut bonds = Vec::new();
    let mut per = vec![0u32; placed.len()];
    for (i, s) in placed.iter().enumerate() {
        for a in 0..3 {
            let mut t = s.position;
            t[a] += d;
            let kk = key(&t);
            let mut found = None;
            'search: for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        if let Some(list) = grid.get(&[kk[0] + dx, kk[1] + dy, kk[2] + dz]) {
                            for &j in list {
                                let q = placed[j].position;
                                let dist = ((q[0] - t[0]).powi(2)
                                    + (q[1] - t[1]).powi(2)
                                    + (q[2] - t[2]).powi(2))
                                .sqrt();
                                if j != i && dist < tol {
                                    found = Some(j);
                                    break 'search;
                                }
                            }
                        }
                    }
                }
            }
            if let Some(j) = found {
                let (lo, hi) = (i.min(j), i.max(j));
                bonds.push(BondInit {
                    a: first + lo,
                    b: Some(first + hi),
                });
                per[i] += 1;
                per[j] += 1;
            }
        }
        if anchored[i] {
            bonds.push(BondInit {
                a: first + i,
                b: None,
            });
            per[i] += 1;
        }
    }
    bonds.sort_by_key(|b| (b.a, b.b.unwrap_or(usize::MAX)));
    let needed = per.iter().copied().max().unwrap_or(0);
    let bond_capacity = spec.bond_capacity.unwrap_or(DEFAULT_BOND_CAPACITY);
    if !(1..=MAX_BOND_CAPACITY).contains(&bond_capacity) {
        return Err(err(
            "concrete.bond_capacity",
            format!("bond_capacity {bond_capacity} (expected 1 ..= {MAX_BOND_CAPACITY})"),
        ));
    }
    if bond_capacity < needed {
        let worst = per.iter().position(|&c| c == needed).unwrap_or(0);
        return Err(err(
            "concrete.bond_capacity",
            format!(
                "bond_capacity {bond_capacity} is too small for the lattice: sphere {} ({}, {}) \
                 has {needed} bonds (expected at least {needed})",
                first + worst,
                placed[worst].source,
                placed[worst].label
            ),
        ));
    }

    let mut map_min = [f64::INFINITY; 2];
    let mut map_max = [f64::NEG_INFINITY; 2];
    for (lo, hi) in &boxes {
        for a in 0..2 {
            map_min[a] = map_min[a].min(lo[a]);
            map_max[a] = map_max[a].max(hi[a]);
        }
    }
    Ok(Built {
        placed,
        bonds,
        needed_capacity: needed,
        bond_capacity,
        youngs_modulus: e,
        shear_ratio,
        tensile_strength: tensile,
        shear_failure,
        cw,
        map_cell,
        map_min,
        map_max,
        boxes,
    })
}

/// Lattice neighbours of one sphere within the neighbour cutoff 2 r_c + skin (6 face
/// neighbours, 12 edge ones from skin ≥ (2√2 − 2) r_c, …), for the neighbour capacity.
pub fn lattice_neighbors(r: f64, skin: f64) -> u32 {
    let cut = 2.0 * r + skin;
    let m = (cut / (2.0 * r)).ceil() as i64 + 1;
    let mut n = 0;
    for i in -m..=m {
        for j in -m..=m {
            for k in -m..=m {
                if (i, j, k) == (0, 0, 0) {
                    continue;
                }
                let dist = 2.0 * r * ((i * i + j * j + k * k) as f64).sqrt();
                if dist < cut {
                    n += 1;
                }
            }
        }
    }
    n
}
