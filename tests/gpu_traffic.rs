//! The DEM step's traffic model (`cdema::dem::gpu::traffic`) against the shaders, without a
//! device: every pass's access list names exactly the storage bindings naga reflects for its
//! entry point, writes only `read_write` ones, every entry point of the step's modules is in
//! the list, and every binding has an element size. A kernel that gains or drops a binding
//! fails here until its `traffic` says what it moves.

use std::collections::BTreeSet;

use cdema::dem::gpu::traffic::{element_bytes, passes, LiveCounts, Phase, StepTraffic};
use cdema::gpu::{shaders, util};

/// Counts with every term non-zero (bonds too), so no access is hidden by a zero.
fn counts() -> LiveCounts {
    LiveCounts {
        spheres: 1000,
        bodies: 400,
        walls: 3,
        cells: 5000,
        cap: 16,
        pairs: 3000,
        touching: 2000,
        wall_contacts: 50,
        bonds: 700,
        bond_slots: 1300,
        scan_blocks: 5,
        fed: true,
    }
}

#[test]
fn each_pass_moves_exactly_the_bindings_its_entry_point_uses() {
    let c = counts();
    let mut failures = Vec::new();
    let mut modules = BTreeSet::new();
    for p in passes(&c) {
        modules.insert(p.module);
        let src = cdema::shaders::assemble(p.module).unwrap();
        let (m, info) = shaders::validate(p.module, &src).unwrap();
        let reflected: Vec<(String, bool)> = util::bindings(p.module, &m, &info, p.entry)
            .unwrap()
            .into_iter()
            .filter_map(|(_, _, name, ty)| match ty {
                wgpu::BufferBindingType::Storage { read_only } => Some((name, read_only)),
                _ => None,
            })
            .collect();
        let bound: BTreeSet<&str> = reflected.iter().map(|(n, _)| n.as_str()).collect();
        let modelled: BTreeSet<&str> = p.traffic.iter().map(|a| a.binding).collect();
        if bound != modelled {
            failures.push(format!("{}::{}: binds {bound:?}, traffic lists {modelled:?}", p.module, p.entry));
        }
        for a in &p.traffic {
            if element_bytes(a.binding) == 0 {
                failures.push(format!("{}::{}: no element size for `{}`", p.module, p.entry, a.binding));
            }
            let read_only = reflected.iter().find(|(n, _)| n == a.binding).is_some_and(|r| r.1);
            if a.write > 0 && read_only {
                failures.push(format!("{}::{}: writes read-only `{}`", p.module, p.entry, a.binding));
            }
        }
    }
    // Every entry point of those modules is a pass of the step (none forgotten).
    for module in modules {
        let src = cdema::shaders::assemble(module).unwrap();
        let (m, _) = shaders::validate(module, &src).unwrap();
        for ep in &m.entry_points {
            if !passes(&c).iter().any(|p| p.module == module && p.entry == ep.name) {
                failures.push(format!("{module}::{}: not in traffic::passes", ep.name));
            }
        }
    }
    assert!(failures.is_empty(), "traffic model vs shaders:\n{}", failures.join("\n"));
}

/// The amortised bytes per step: all rebuild passes on every step when every step rebuilds,
/// none when none does, linear between; bond passes only with bonds.
#[test]
fn the_rebuild_share_is_amortised_over_the_steps() {
    let c = counts();
    let t = StepTraffic::new(&c);
    let (every, rebuild) = (t.every_bytes() as f64, t.rebuild_bytes() as f64);
    assert!(every > 0.0 && rebuild > 0.0);
    assert_eq!(t.per_step(100, 0), every);
    assert_eq!(t.per_step(100, 100), every + rebuild);
    assert_eq!(t.per_step(100, 25), every + 0.25 * rebuild);
    let n_rebuild = passes(&c).iter().filter(|p| p.phase == Phase::Rebuild).count();
    assert_eq!(t.rebuild.len(), n_rebuild);
    let no_bonds = StepTraffic::new(&LiveCounts { bonds: 0, bond_slots: 0, ..c });
    assert_eq!(no_bonds.every.len() + 2, t.every.len(), "the two bond passes run only with bonds");
    // The streaming floor: update_members reads and writes every sphere (80 B each way) at least.
    let um = t.every.iter().find(|p| p.label == "integrate.update_members").unwrap();
    assert!(um.bytes() >= 2 * 80 * c.spheres);
}
