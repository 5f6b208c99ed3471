//! Every `.wgsl` under `shaders/` (DEM, fluid, common) parses and validates with naga's
//! default capabilities, as the runtime assembles it from the one registry
//! (`cdema::shaders::MODULES`: preludes + included files + kernel). No device needed. Fails when it
//! finds no shader, when a file on disk differs from the copy compiled into the crate, or when
//! a file is neither a kernel module nor included by one.

use std::path::{Path, PathBuf};

use cdema::gpu::shaders;
use cdema::shaders::{self as registry, MODULES};

fn wgsl_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read shaders/") {
        let p = e.expect("dir entry").path();
        if p.is_dir() {
            wgsl_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "wgsl") {
            out.push(p);
        }
    }
}

#[test]
fn every_shader_validates_as_assembled() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut files = Vec::new();
    wgsl_files(&root, &mut files);
    files.sort();
    assert!(!files.is_empty(), "no .wgsl files found under {}", root.display());
    let mut failures = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&root).unwrap().to_string_lossy().replace('\\', "/");
        let disk = std::fs::read_to_string(f).unwrap();
        match shaders::file(&rel) {
            Ok(src) if src == disk => {}
            Ok(_) => failures.push(format!("{rel}: differs from the compiled-in copy (rebuild)")),
            Err(_) => failures.push(format!("{rel}: not listed in cdema::gpu::shaders::FILES")),
        }
        let is_module = MODULES.iter().any(|m| m.main == rel);
        let included = MODULES.iter().any(|m| m.includes.contains(&rel.as_str()));
        if !is_module && !included {
            failures.push(format!("{rel}: neither a kernel module nor included by one"));
        }
        if is_module {
            let src = registry::assemble(&rel).unwrap();
            match shaders::validate(&format!("shaders/{rel}"), &src) {
                Ok((m, _)) => {
                    assert!(!m.entry_points.is_empty(), "{rel}: no entry points");
                    println!("ok  {rel}: {} entry points", m.entry_points.len());
                }
                Err(e) => failures.push(e.to_string()),
            }
        }
    }
    assert!(failures.is_empty(), "shader failures:\n{}", failures.join("\n"));
}

#[test]
fn prelude_constants_come_from_types_rs() {
    let p = cdema::dem::gpu::prelude();
    assert!(p.contains(&format!("const WG: u32 = {}u;", cdema::dem::types::WG)));
    assert!(p.contains(&format!("const NO_PARTNER: u32 = {}u;", u32::MAX)));
    let f = cdema::fluid::gpu::prelude();
    assert!(f.contains(&format!("const WG_FLUID: u32 = {}u;", cdema::fluid::gpu::WG_FLUID)));
    assert!(f.contains(&format!("const G_FLUID: u32 = {}u;", cdema::fluid::grid::G)));
    // Each parses on its own, and the coupling set (DEM + fluid together) has no clashes.
    for (name, pre) in
        [("dem", cdema::shaders::DEM), ("fluid", cdema::shaders::FLUID), ("coupling", cdema::shaders::COUPLING)]
    {
        let src: String = pre.iter().map(|p| p()).collect();
        shaders::validate(name, &src).unwrap();
    }
}

/// A coupling module sees the DEM types and the fluid grid constants together.
#[test]
fn a_coupling_module_sees_dem_types_and_fluid_constants() {
    let body = "@group(0) @binding(0) var<storage, read_write> out: array<u32>;
                @compute @workgroup_size(WG_FLUID) fn main(@builtin(global_invocation_id) g: vec3<u32>) {
                    let s = Sphere();
    out[g.x] = G_FLUID + WG + s.ids.x;
}
";
    let src = registry::assemble_with(cdema::shaders::COUPLING, &["common/types.wgsl"], body).unwrap();
    shaders::validate("coupling probe", &src).unwrap_or_else(|e| panic!("{e}"));
}

/// WebGPU's default limit is 8 storage buffers per shader stage (lavapipe allows more, so a
/// GPU test would not catch it): every entry point of every module binds at most 8 (each entry
/// point's layout holds only what it uses, `gpu::util::Entry`).
#[test]
fn every_entry_point_fits_the_default_storage_buffer_limit() {
    let limit = wgpu::Limits::default().max_storage_buffers_per_shader_stage as usize;
    let mut over = Vec::new();
    let mut checked = 0;
    for m in MODULES {
        let src = registry::assemble(m.main).unwrap();
        let (module, info) = shaders::validate(m.main, &src).unwrap();
        for (i, ep) in module.entry_points.iter().enumerate() {
            let fi = info.get_entry_point(i);
            let n = module
                .global_variables
                .iter()
                .filter(|(h, v)| !fi[*h].is_empty() && matches!(v.space, naga::AddressSpace::Storage { .. }))
                .count();
            checked += 1;
            if n > limit {
                over.push(format!("{}::{}: {n} storage buffers", m.main, ep.name));
            }
        }
    }
    assert!(checked > 0, "no entry points found");
    assert!(over.is_empty(), "over the default {limit} storage buffers per stage:\n{}", over.join("\n"));
}

/// The split arrays (`cdema::gpu::window`): each kernel file holds the one-window accessor
/// block exactly as the generator writes it, and the block for several windows validates with
/// naga. Each entry point binds at most two split arrays and at most `WIDEST_OTHER_STORAGE`
/// other storage buffers (the assumption of `dem::gpu::split_limit`).
#[test]
fn split_array_accessors_validate_for_several_windows() {
    use cdema::dem::gpu::{buffers::SPLIT_ARRAYS, contact, neighbors, WIDEST_OTHER_STORAGE};
    use cdema::gpu::window::{self, Split};
    let splits = |names: &[&str], windows: u32| -> Vec<Split> {
        names
            .iter()
            .map(|n| {
                let (name, ty, elem, head) = *SPLIT_ARRAYS.iter().find(|a| a.0 == *n).unwrap();
                Split { name, ty, elem, head, windows }
            })
            .collect()
    };
    // Windows of 32256 B: 672 histories, 504 wall histories each.
    let win = 42 * window::WINDOW_QUANTUM;
    for (main, names) in [("dem/contact.wgsl", &contact::SPLITS[..]), ("dem/neighbors.wgsl", &neighbors::SPLITS[..])] {
        let src = registry::assemble(main).unwrap();
        let one = window::specialise(main, &src, &splits(names, 1), win).unwrap();
        assert_eq!(one, src, "{main}: stale accessor block");
        let multi = window::specialise(main, &src, &splits(names, 5), win).unwrap();
        let (module, info) = shaders::validate(main, &multi).unwrap_or_else(|e| panic!("{e}"));
        for (i, ep) in module.entry_points.iter().enumerate() {
            let fi = info.get_entry_point(i);
            let used: Vec<String> = module
                .global_variables
                .iter()
                .filter(|(h, v)| !fi[*h].is_empty() && matches!(v.space, naga::AddressSpace::Storage { .. }))
                .map(|(_, v)| v.name.clone().unwrap_or_default())
                .collect();
            let split_of = |g: &String| names.iter().find(|n| window::parse_window(g, n).is_some());
            let arrays: std::collections::BTreeSet<&&str> = used.iter().filter_map(split_of).collect();
            let windows = used.iter().filter(|g| split_of(g).is_some()).count();
            assert_eq!(windows, 5 * arrays.len(), "{main}::{}: every window of a used split array", ep.name);
            assert!(arrays.len() <= 2, "{main}::{}: {} split arrays", ep.name, arrays.len());
            assert!(
                used.len() - windows <= WIDEST_OTHER_STORAGE as usize,
                "{main}::{}: {} other storage buffers",
                ep.name,
                used.len() - windows
            );
        }
    }
}
