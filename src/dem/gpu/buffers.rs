//! The GPU simulation state: every buffer of the crate docs' table, named as the WGSL globals
//! that bind them, plus the indirect-dispatch arguments and the status readback buffer.

use super::neighbors::N_INDIRECT;
use crate::dem::setup::InitialState;
use crate::dem::types::*;
use crate::gpu::scan;
use crate::error::Result;
use crate::gpu::util::{self, CompiledModule, Entry, STORAGE};
use crate::gpu::window::{self, Split};

/// The arrays that may exceed one storage binding and are bound as windows when they do
/// (`crate::gpu::window`): (WGSL global, element type, element bytes, head member). At 1M
/// spheres with 24 slots the histories and pair outputs are 1.15 GB each and the wall
/// histories of 5 walls 320 MB; every other array of the 1M bed stays within lavapipe's
/// 128 MiB binding.
pub const SPLIT_ARRAYS: [(&str, &str, u64, &str); 4] = [
    ("hist", "ContactHist", std::mem::size_of::<ContactHist>() as u64, "xi_d"),
    ("hist_new", "ContactHist", std::mem::size_of::<ContactHist>() as u64, "xi_d"),
    ("pair_out", "PairOut", std::mem::size_of::<PairOut>() as u64, "f_de"),
    ("wall_hist", "WallHist", std::mem::size_of::<WallHist>() as u64, "xi_d"),
];

/// Indirect slots (see [`N_INDIRECT`]).
pub const IND_CELLS: u32 = 0;
pub const IND_SPHERES: u32 = 1;
pub const IND_SCAN_BLOCKS: u32 = 2;
pub const IND_ONE: u32 = 3;

/// Byte offset of a live indirect slot in `args`.
pub fn ind_offset(slot: u32) -> u64 {
    slot as u64 * 12
}

/// Bytes of the status readback area before the timestamp ticks (resolve alignment).
pub const STATUS_AREA: u64 = 256;

/// How a rebuild pass is launched: directly (priming) or through the `args` slots that
/// `neighbors.prepare` wrote on the GPU (every step).
#[derive(Clone, Copy)]
pub enum Launch<'a> {
    Direct,
    Indirect(&'a wgpu::Buffer),
}

impl Launch<'_> {
    pub fn run(&self, e: &Entry, pass: &mut wgpu::ComputePass<'_>, groups: [u32; 3], slot: u32) {
        match self {
            Launch::Direct => e.dispatch(pass, groups),
            Launch::Indirect(args) => e.dispatch_indirect(pass, args, ind_offset(slot)),
        }
    }
}

/// Workgroup counts per size class.
#[derive(Clone, Copy, Debug)]
pub struct Groups {
    pub bodies: [u32; 3],
    pub spheres: [u32; 3],
    pub cells: [u32; 3],
    pub scan_blocks: [u32; 3],
    pub bonds: [u32; 3],
}

pub struct SimBuffers {
    pub params: wgpu::Buffer,
    pub scene: wgpu::Buffer,
    pub bodies: wgpu::Buffer,
    pub offsets: wgpu::Buffer,
    pub spheres: wgpu::Buffer,
    pub body_ft: wgpu::Buffer,
    /// External force and torque per body ([`crate::backend::ExternalForces`]), zero at start;
    /// `set_external` uploads into it, the coupling kernels write it on the device.
    pub body_ext: wgpu::Buffer,
    /// Work of `body_ext` per body, compensated `[s, c]` f32 pairs, J.
    pub ext_work: wgpu::Buffer,
    pub sphere_ft: wgpu::Buffer,
    pub sphere_old: wgpu::Buffer,
    pub nbr: wgpu::Buffer,
    pub hist: wgpu::Buffer,
    pub nbr_new: wgpu::Buffer,
    pub hist_new: wgpu::Buffer,
    pub inc: wgpu::Buffer,
    pub pair_out: wgpu::Buffer,
    pub wall_hist: wgpu::Buffer,
    pub passage: wgpu::Buffer,
    pub energy: wgpu::Buffer,
    pub wear: wgpu::Buffer,
    pub bonds: wgpu::Buffer,
    pub bond_out: wgpu::Buffer,
    pub bond_inc: wgpu::Buffer,
    pub home: wgpu::Buffer,
    pub concrete: wgpu::Buffer,
    pub n_bonds: u32,
    /// Whether the scene has feed bodies (pending at t = 0): the feed-entry pass runs.
    pub fed: bool,
    pub pos_at_build: wgpu::Buffer,
    pub cell_count: wgpu::Buffer,
    pub cell_start: wgpu::Buffer,
    pub cell_sphere: wgpu::Buffer,
    pub sorted: wgpu::Buffer,
    pub status: wgpu::Buffer,
    pub args: wgpu::Buffer,
    /// MAP_READ: status (first 48 bytes of STATUS_AREA), then timestamp ticks.
    pub readback: wgpu::Buffer,
    pub groups: Groups,
    pub n_spheres: u32,
    pub n_bodies: u32,
    pub n_walls: u32,
    pub n_passage: u32,
    pub nbr_cap: u32,
    pub n_cells: u32,
    /// Bytes of one window of a split array on this device (`window::window_bytes`).
    pub window: u64,
}

impl SimBuffers {
    /// Upload the initial state; `params.prime` starts at 1 (the priming pass runs first).
    pub fn new(device: &wgpu::Device, init: &InitialState, readback_bytes: u64) -> SimBuffers {
        let p = init.params;
        let n = p.n_spheres as u64;
        let nb = p.n_bodies as u64;
        let cap = p.nbr_cap as u64;
        let nw = p.n_walls as u64;
        let cells = p.grid_dims[3];
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        let groups = Groups {
            bodies: util::groups_2d(nb, WG, max_dim),
            spheres: util::groups_2d(n, WG, max_dim),
            cells: util::groups_2d(cells as u64, WG, max_dim),
            scan_blocks: util::groups_2d(scan::n_blocks(cells) as u64, 1, max_dim),
            bonds: util::groups_2d(init.bonds.len() as u64, WG, max_dim),
        };
        let mut primed = p;
        primed.prime = 1;
        let mut status = Status::new();
        status.rebuilds = 1; // the priming rebuild, as on the CPU path
        let mut args = vec![0u32; 6 * N_INDIRECT as usize];
        let sizes = [groups.cells, groups.spheres, groups.scan_blocks, [1, 1, 1]];
        debug_assert_eq!(sizes.len(), N_INDIRECT as usize);
        for (k, g) in sizes.iter().enumerate() {
            args[3 * N_INDIRECT as usize + 3 * k..][..3].copy_from_slice(g);
        }
        let _ = (IND_CELLS, IND_SCAN_BLOCKS, IND_ONE);
        let b = |label: &str, bytes: u64| util::buffer(device, label, bytes, STORAGE);
        let bi = |label: &str, data: &[u8]| util::buffer_init(device, label, data, STORAGE);
        SimBuffers {
            params: util::buffer_init(
                device,
                "params",
                bytemuck::bytes_of(&primed),
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            ),
            scene: util::buffer_init(
                device,
                "scene",
                bytemuck::bytes_of(&init.scene_uniform),
                wgpu::BufferUsages::UNIFORM,
            ),
            bodies: bi("bodies", bytemuck::cast_slice(&init.bodies)),
            offsets: bi("offsets", bytemuck::cast_slice(&init.offsets)),
            spheres: bi("spheres", bytemuck::cast_slice(&init.spheres)),
            body_ft: b("body_ft", nb * std::mem::size_of::<ForceTorque>() as u64),
            body_ext: b("body_ext", nb * std::mem::size_of::<ForceTorque>() as u64),
            ext_work: b("ext_work", nb * 8),
            sphere_ft: b("sphere_ft", n * std::mem::size_of::<ForceTorque>() as u64),
            sphere_old: b("sphere_old", n * std::mem::size_of::<SphereOld>() as u64),
            nbr: b("nbr", n * (1 + cap) * 4),
            hist: b("hist", n * cap * std::mem::size_of::<ContactHist>() as u64),
            nbr_new: b("nbr_new", n * (1 + cap) * 4),
            hist_new: b("hist_new", n * cap * std::mem::size_of::<ContactHist>() as u64),
            inc: b("inc", n * (1 + cap) * 4),
            pair_out: b("pair_out", n * cap * std::mem::size_of::<PairOut>() as u64),
            wall_hist: b("wall_hist", n * nw * std::mem::size_of::<WallHist>() as u64),
            passage: b("passage", nb * 8 * init.scene_uniform.n_passage as u64),
            energy: b("energy", n * std::mem::size_of::<SphereEnergy>() as u64),
            wear: b("wear", n * std::mem::size_of::<Wear>() as u64),
            bonds: bi("bonds", bytemuck::cast_slice(&init.bonds)),
            bond_out: b("bond_out", init.bonds.len() as u64 * std::mem::size_of::<BondOut>() as u64),
            bond_inc: bi("bond_inc", bytemuck::cast_slice(&init.bond_inc)),
            home: bi(
                "home",
                bytemuck::cast_slice(
                    &init.spheres.iter().flat_map(|s| [s.pos_r, s.pos_lo]).collect::<Vec<[f32; 4]>>(),
                ),
            ),
            concrete: util::buffer_init(
                device,
                "concrete",
                bytemuck::bytes_of(&init.concrete),
                wgpu::BufferUsages::UNIFORM,
            ),
            n_bonds: init.bonds.len() as u32,
            fed: init.bodies.iter().any(|b| b.members[2] == BODY_PENDING),
            pos_at_build: b("pos_at_build", n * 16),
            cell_count: b("cell_count", cells as u64 * 4),
            cell_start: b("cell_start", (cells as u64 + 1) * 4),
            cell_sphere: b("cell_sphere", n * 4),
            sorted: b("sorted", n * 4),
            status: bi("status", bytemuck::bytes_of(&status)),
            args: util::buffer_init(
                device,
                "args",
                bytemuck::cast_slice(&args),
                // Copies for checkpoints (saved and restored whole).
                STORAGE | wgpu::BufferUsages::INDIRECT,
            ),
            readback: util::buffer(
                device,
                "status readback",
                STATUS_AREA + readback_bytes,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            groups,
            n_spheres: p.n_spheres,
            n_bodies: p.n_bodies,
            n_walls: p.n_walls,
            n_passage: init.scene_uniform.n_passage,
            nbr_cap: p.nbr_cap,
            n_cells: cells,
            window: window::window_bytes(&device.limits()),
        }
    }

    /// Windows the split array `name` is bound as (1: one binding; 0: not a split array).
    pub fn windows(&self, name: &str) -> u32 {
        match (SPLIT_ARRAYS.iter().any(|a| a.0 == name), self.get(name)) {
            (true, Some(buf)) => window::windows_for(buf.size(), self.window),
            _ => 0,
        }
    }

    /// The split arrays `names` (of [`SPLIT_ARRAYS`], in the order of a module's accessor
    /// block) with their window counts.
    pub fn splits(&self, names: &[&str]) -> Vec<Split> {
        names
            .iter()
            .map(|&n| {
                let (name, ty, elem, head) = *SPLIT_ARRAYS.iter().find(|a| a.0 == n).expect("a SPLIT_ARRAYS name");
                Split { name, ty, elem, head, windows: self.windows(n) }
            })
            .collect()
    }

    /// The buffer range bound to the WGSL global `name`: a window of a split array
    /// (`hist`, `hist_w1`, …) or a whole buffer.
    pub fn binding(&self, name: &str) -> Option<wgpu::BufferBinding<'_>> {
        for (base, _, _, _) in SPLIT_ARRAYS {
            let Some(k) = window::parse_window(name, base) else { continue };
            let buffer = self.get(base)?;
            let windows = self.windows(base);
            if k >= windows {
                return None;
            }
            let (offset, size) = window::window_range(buffer.size(), self.window, windows, k);
            return Some(wgpu::BufferBinding { buffer, offset, size: std::num::NonZeroU64::new(size) });
        }
        self.get(name).map(|b| b.as_entire_buffer_binding())
    }

    /// Compile the kernel module `main` with the accessor block of its split arrays `splits`
    /// (in the file's order) for this scene's window counts.
    pub fn compile(&self, device: &wgpu::Device, main: &str, splits: &[&str]) -> Result<CompiledModule> {
        let name = format!("shaders/{main}");
        let src = window::specialise(&name, &crate::shaders::assemble(main)?, &self.splits(splits), self.window)?;
        util::compile_source(device, &name, &src)
    }

    /// The entry point `entry` of `m` bound to these buffers (split arrays by window).
    pub fn entry(&self, device: &wgpu::Device, m: &CompiledModule, entry: &str) -> Result<Entry> {
        Entry::with_bindings(device, m, entry, &|n| self.binding(n))
    }

    /// The buffer bound to the WGSL global `name`.
    pub fn get(&self, name: &str) -> Option<&wgpu::Buffer> {
        Some(match name {
            "params" => &self.params,
            "scene" => &self.scene,
            "bodies" => &self.bodies,
            "offsets" => &self.offsets,
            "spheres" => &self.spheres,
            "body_ft" => &self.body_ft,
            "body_ext" => &self.body_ext,
            "ext_work" => &self.ext_work,
            "sphere_ft" => &self.sphere_ft,
            "sphere_old" => &self.sphere_old,
            "nbr" => &self.nbr,
            "hist" => &self.hist,
            "nbr_new" => &self.nbr_new,
            "hist_new" => &self.hist_new,
            "inc" => &self.inc,
            "pair_out" => &self.pair_out,
            "wall_hist" => &self.wall_hist,
            "passage" => &self.passage,
            "energy" => &self.energy,
            "wear" => &self.wear,
            "bonds" => &self.bonds,
            "bond_out" => &self.bond_out,
            "bond_inc" => &self.bond_inc,
            "home" => &self.home,
            "concrete" => &self.concrete,
            "pos_at_build" => &self.pos_at_build,
            "cell_count" => &self.cell_count,
            "cell_start" => &self.cell_start,
            "cell_sphere" => &self.cell_sphere,
            "sorted" => &self.sorted,
            "status" => &self.status,
            "args" => &self.args,
            _ => return None,
        })
    }
}
