//! The wgpu DEM backend: the passes of one step (crate docs, "One step") recorded for many
//! steps per submit, with the rebuild gated on the GPU by indirect dispatch, so the only
//! readback during a run is the 48-byte [`Status`] every `blowup.check_every` steps.
//!
//! | file | kernel struct | shader |
//! |---|---|---|
//! | `integrate.rs` | [`IntegrateKernel`] | `shaders/dem/integrate.wgsl` |
//! | `bin.rs` | [`BinKernel`] | `shaders/dem/bin.wgsl` |
//! | `crate::gpu::scan` | [`ScanKernel`] | `shaders/common/scan.wgsl` |
//! | `neighbors.rs` | [`NeighborsKernel`] | `shaders/dem/neighbors.wgsl` |
//! | `contact.rs` | [`ContactKernel`] | `shaders/dem/contact.wgsl` |
//! | `buffers.rs` | [`SimBuffers`] | the state the kernels bind |
//! | `traffic.rs` | [`traffic::StepTraffic`] | bytes each pass moves (from the kernels' `traffic`) |
//!
//! All pipelines are compiled at start-up ([`GpuPipelines::new`]), each inside an error scope
//! that names its shader; every bind group is built once there. `neighbors.wgsl` and
//! `contact.wgsl` reach the arrays that may outgrow one storage binding
//! ([`buffers::SPLIT_ARRAYS`]) through accessors generated for the scene's window counts
//! ([`SimBuffers::compile`], `crate::gpu::window`); the other kernels bind whole buffers.

pub mod bin;
pub mod bonds;
pub mod buffers;
pub mod contact;
pub mod integrate;
pub mod neighbors;
pub mod traffic;

use std::time::Instant;

pub use bin::{BinKernel, BinPass};
pub use bonds::{BondsKernel, BondsPass};
pub use buffers::{Launch, SimBuffers};
pub use contact::{ContactKernel, ContactPass};
pub use integrate::{IntegrateKernel, IntegratePass};
pub use neighbors::{NeighborsKernel, NeighborsPass};

use crate::backend::{Backend, ContactState, ExternalForces, Snapshot};
use crate::dem::setup::initial_state;
use crate::dem::types::*;
use crate::error::{Error, Result};
use crate::gpu::scan::{self, ScanKernel, ScanPass};
use crate::gpu::shaders;
use crate::gpu::util::{self, PassTimer};
use crate::gpu::GpuContext;
use crate::scene::Scene;
use buffers::{ind_offset, IND_ONE, IND_SCAN_BLOCKS, STATUS_AREA};

/// The DEM's constants for WGSL, generated from [`crate::dem::types`] (never typed twice).
pub fn prelude() -> String {
    use crate::dem::types as t;
    shaders::u32_constants(
        "cdema::dem::gpu::prelude() from src/dem/types.rs",
        &[
            ("WG", t::WG),
            ("MAX_MATERIALS", t::MAX_MATERIALS as u32),
            ("MAX_WALLS", t::MAX_WALLS as u32),
            ("MAX_PLANES", t::MAX_PLANES as u32),
            ("BODY_ACTIVE", t::BODY_ACTIVE),
            ("BODY_PENDING", t::BODY_PENDING),
            ("BODY_REMOVED", t::BODY_REMOVED),
            ("NO_PARTNER", t::NO_PARTNER),
            ("MODEL_LINEAR", t::MODEL_LINEAR),
            ("MODEL_HERTZ", t::MODEL_HERTZ),
            ("DAMP_RESTITUTION", t::DAMP_RESTITUTION),
            ("DAMP_GAMMA", t::DAMP_GAMMA),
            ("WALL_PLANE", t::WALL_PLANE),
            ("WALL_RECT", t::WALL_RECT),
            ("WALL_BOX", t::WALL_BOX),
            ("ERR_NONE", t::ERR_NONE),
            ("ERR_OVERLAP", t::ERR_OVERLAP),
            ("ERR_NONFINITE", t::ERR_NONFINITE),
            ("ERR_NEIGHBOR_OVERFLOW", t::ERR_NEIGHBOR_OVERFLOW),
            ("ERR_INCOMING_OVERFLOW", t::ERR_INCOMING_OVERFLOW),
            ("BOND_INTACT", t::BOND_INTACT),
            ("BREAK_NONE", t::BREAK_NONE),
            ("BREAK_TENSION", t::BREAK_TENSION),
            ("BREAK_SHEAR", t::BREAK_SHEAR),
            ("BREAK_ABRADED", t::BREAK_ABRADED),
            ("N_INDIRECT", neighbors::N_INDIRECT),
        ],
    )
}

/// Bytes of GPU buffers beyond `setup::buffer_sizes` (for limit checks).
pub fn extra_buffer_sizes(scene: &Scene) -> Vec<(&'static str, u64)> {
    let cells = crate::dem::setup::grid_for(scene).n_cells();
    vec![
        ("block_sums", scan::block_sums_bytes(cells)),
        ("args", 24 * neighbors::N_INDIRECT as u64),
        ("status", std::mem::size_of::<Status>() as u64),
    ]
}

/// Storage bindings of the widest DEM entry points besides its two split arrays
/// (`contact.pairs`: spheres, nbr, sphere_old, status, bond_inc, bonds; `neighbors.build`:
/// spheres, status, cell_start, sorted, nbr, nbr_new).
pub const WIDEST_OTHER_STORAGE: u32 = 6;

/// Largest bytes a split array ([`buffers::SPLIT_ARRAYS`]) may have on an adapter with
/// `limits`: one buffer, in as many windows as the widest entry point (two split arrays of
/// equal size beside [`WIDEST_OTHER_STORAGE`] bindings) can bind.
pub fn split_limit(limits: &wgpu::Limits) -> u64 {
    let windows = (limits.max_storage_buffers_per_shader_stage.saturating_sub(WIDEST_OTHER_STORAGE) / 2).max(1);
    (windows as u64 * crate::gpu::window::window_bytes(limits)).min(limits.max_buffer_size)
}

/// Every buffer of the DEM GPU backend against the adapter's limits: the split arrays
/// ([`buffers::SPLIT_ARRAYS`], bound as windows) against [`split_limit`], the other storage
/// buffers against max_storage_buffer_binding_size and max_buffer_size, the scene uniform
/// against max_uniform_buffer_binding_size. The error names the first buffer over its limit,
/// what to change, and every other buffer over its limit.
pub fn check_limits(scene: &Scene, limits: &wgpu::Limits) -> Result<()> {
    let storage_limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    let limit_of = |name: &str| {
        if buffers::SPLIT_ARRAYS.iter().any(|a| a.0 == name) {
            split_limit(limits)
        } else {
            storage_limit
        }
    };
    let mut sizes = crate::dem::setup::buffer_sizes(scene);
    sizes.extend(extra_buffer_sizes(scene));
    let over: Vec<(&str, u64)> = sizes.iter().copied().filter(|&(name, need)| need > limit_of(name)).collect();
    if let Some(&(name, need)) = over.first() {
        let mut fix = match name {
            "nbr" | "nbr_new" | "hist" | "hist_new" | "inc" | "pair_out" => {
                "use fewer spheres or a lower neighbor.capacity".to_string()
            }
            "wall_hist" => "use fewer spheres or fewer walls".to_string(),
            "cell_count" | "cell_start" | "block_sums" => {
                "shrink the domain box (fewer grid cells) or use larger spheres".to_string()
            }
            _ => "use fewer spheres".to_string(),
        };
        // Every other buffer over the limit too, so one check says all that must shrink.
        if over.len() > 1 {
            let rest: Vec<String> = over[1..].iter().map(|(n, b)| format!("`{n}` {:.0} MB", *b as f64 / 1e6)).collect();
            fix.push_str(&format!(" (also over the limit: {})", rest.join(", ")));
        }
        return Err(Error::Limits { what: format!("GPU buffer `{name}`"), need, limit: limit_of(name), fix });
    }
    let su = std::mem::size_of::<SceneUniform>() as u64;
    if su > limits.max_uniform_buffer_binding_size {
        return Err(Error::Limits {
            what: "GPU uniform `scene`".into(),
            need: su,
            limit: limits.max_uniform_buffer_binding_size,
            fix: "this adapter is too small for the scene constants".into(),
        });
    }
    Ok(())
}

/// Every kernel of the DEM step, compiled once, bind groups built once.
pub struct GpuPipelines {
    pub integrate: IntegrateKernel,
    pub bin: BinKernel,
    pub scan: ScanKernel,
    pub neighbors: NeighborsKernel,
    pub contact: ContactKernel,
    pub bonds: BondsKernel,
}

impl GpuPipelines {
    pub fn new(device: &wgpu::Device, b: &SimBuffers) -> Result<GpuPipelines> {
        let scan_module = crate::shaders::compile(device, "common/scan.wgsl")?;
        Ok(GpuPipelines {
            integrate: IntegrateKernel::new(device, b)?,
            bin: BinKernel::new(device, b)?,
            scan: ScanKernel::new(device, &scan_module, &b.cell_count, &b.cell_start, b.n_cells)?,
            neighbors: NeighborsKernel::new(device, b)?,
            contact: ContactKernel::new(device, b)?,
            bonds: BondsKernel::new(device, b)?,
        })
    }
}

/// Compute passes per step (one per kernel launch), for timestamp budgeting.
const PASSES_PER_STEP: u32 = 21;

/// Where the kernels of a step are recorded: `Timed` gives every kernel launch its own
/// labelled compute pass with timestamps (per-pass timings); `One` records them all into one
/// compute pass, each in a labelled debug group (wgpu still orders the dispatches and inserts
/// the barriers). One pass is what runs by default: on lavapipe a pass costs ~60 µs of fixed
/// overhead (18 passes per step: 1.2 ms/step for a single body), and on real GPUs pass
/// boundaries cost far more than the DEM work of a small scene.
pub enum Rec<'r> {
    Timed(&'r mut wgpu::CommandEncoder, &'r mut PassTimer),
    One(&'r mut wgpu::ComputePass<'static>),
}

/// One labelled kernel launch (its own pass with timestamps when timed).
fn pass(rec: &mut Rec<'_>, label: &str, body: impl FnOnce(&mut wgpu::ComputePass<'_>)) {
    match rec {
        Rec::Timed(enc, timer) => {
            let tw = timer.writes(label);
            let mut p = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(label),
                timestamp_writes: tw,
            });
            body(&mut p);
        }
        Rec::One(p) => {
            p.push_debug_group(label);
            body(p);
            p.pop_debug_group();
        }
    }
}

/// Chunks between timed chunks (the first chunk of a backend is always timed): per-pass
/// timings are sampled on 1 chunk in 16 and scaled to all steps.
const TIMED_EVERY: u64 = 16;

/// The rebuild: counting sort, scan, per-cell sort, lists, copy-back.
fn record_rebuild(rec: &mut Rec<'_>, k: &GpuPipelines, l: Launch<'_>) {
    pass(rec, &k.bin.clear.label, |p| k.bin.dispatch(p, BinPass::Clear, l));
    pass(rec, &k.bin.count.label, |p| k.bin.dispatch(p, BinPass::Count, l));
    for which in ScanPass::ALL {
        pass(rec, &k.scan.entry(which).label, |p| match l {
            Launch::Direct => k.scan.dispatch(p, which),
            Launch::Indirect(args) => {
                let slot = if which == ScanPass::Top { IND_ONE } else { IND_SCAN_BLOCKS };
                k.scan.dispatch_indirect(p, which, args, ind_offset(slot))
            }
        });
    }
    pass(rec, &k.bin.scatter.label, |p| k.bin.dispatch(p, BinPass::Scatter, l));
    pass(rec, &k.bin.sort_cells.label, |p| k.bin.dispatch(p, BinPass::SortCells, l));
    pass(rec, &k.neighbors.build.label, |p| k.neighbors.dispatch(p, NeighborsPass::Build, l));
    pass(rec, &k.neighbors.copy_back.label, |p| {
        k.neighbors.dispatch(p, NeighborsPass::CopyBack, l)
    });
    pass(rec, &k.neighbors.incoming.label, |p| {
        k.neighbors.dispatch(p, NeighborsPass::Incoming, l)
    });
}

/// Pair forces, wall contacts, gather per sphere; then the concrete bonds (when the scene has
/// any: a scene without concrete runs no bond pass).
fn record_contacts(rec: &mut Rec<'_>, k: &GpuPipelines, n_bonds: u32) {
    for which in ContactPass::ALL {
        pass(rec, &k.contact.entry(which).label, |p| k.contact.dispatch(p, which));
    }
    if n_bonds > 0 {
        for which in [BondsPass::Forces, BondsPass::Gather] {
            pass(rec, &k.bonds.entry(which).label, |p| k.bonds.dispatch(p, which));
        }
    }
}

/// One KDK step, in the order of the crate docs.
fn record_step(rec: &mut Rec<'_>, k: &GpuPipelines, b: &SimBuffers) {
    let i = &k.integrate;
    if b.fed {
        pass(rec, &i.admit.label, |p| i.dispatch(p, IntegratePass::Admit));
    }
    pass(rec, &i.kick_drift.label, |p| i.dispatch(p, IntegratePass::KickDrift));
    pass(rec, &i.update_members.label, |p| i.dispatch(p, IntegratePass::UpdateMembers));
    let n = &k.neighbors;
    pass(rec, &n.check.label, |p| n.dispatch(p, NeighborsPass::Check, Launch::Direct));
    pass(rec, &n.prepare.label, |p| n.dispatch(p, NeighborsPass::Prepare, Launch::Direct));
    record_rebuild(rec, k, Launch::Indirect(&b.args));
    record_contacts(rec, k, b.n_bonds);
    pass(rec, &i.gather_kick.label, |p| i.dispatch(p, IntegratePass::GatherKick));
}

/// The GPU's wall-major `wall_hist` (w N + i) in the CPU's sphere-major order (i n_walls + w).
fn sphere_major(wall_major: &[WallHist], n: usize, n_walls: usize) -> Vec<WallHist> {
    (0..n * n_walls).map(|k| wall_major[(k % n_walls) * n + k / n_walls]).collect()
}

/// The wgpu DEM backend.
pub struct GpuBackend {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    params: Params,
    check_every: u64,
    pub pipelines: GpuPipelines,
    pub buffers: SimBuffers,
    timer: PassTimer,
    wall_seconds: f64,
    status: Status,
    /// Chunks submitted, steps run, steps run with per-pass timestamps.
    chunks: u64,
    total_steps: u64,
    timed_steps: u64,
}

impl GpuBackend {
    /// Backend on `ctx`'s device.
    pub fn new(ctx: &GpuContext, scene: &Scene) -> Result<GpuBackend> {
        let mut b = GpuBackend::with_device(&ctx.device, &ctx.queue, scene)?;
        b.adapter = ctx.adapter_info();
        Ok(b)
    }

    /// Backend on an injected device: checks the scene against the device's limits, uploads
    /// the initial state, compiles every kernel and runs the priming pass (t = 0 forces).
    pub fn with_device(device: &wgpu::Device, queue: &wgpu::Queue, scene: &Scene) -> Result<GpuBackend> {

        check_limits(scene, &device.limits())?;
        let init = initial_state(scene);
        let timestamps = device.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let timer = PassTimer::new(device, queue, timestamps, wgpu::QUERY_SET_MAX_QUERIES / 2);
        let ts_bytes = if timestamps { wgpu::QUERY_SET_MAX_QUERIES as u64 * 8 } else { 0 };
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let buffers = SimBuffers::new(device, &init, ts_bytes);
        util::pop_scope(scope, "GPU buffers")?;
        let pipelines = GpuPipelines::new(device, &buffers)?;
        let mut me = GpuBackend {
            device: device.clone(),
            queue: queue.clone(),
            adapter: "wgpu device".to_string(),
            params: init.params,
            check_every: scene.blowup.check_every.max(1),
            pipelines,
            buffers,
            timer,
            wall_seconds: 0.0,
            status: Status::new(),
            chunks: 0,
            total_steps: 0,
            timed_steps: 0,
        };
        me.prime()?;
        Ok(me)
    }

    /// t = 0: rebuild, contact forces and gather with `params.prime` = 1, then prime = 0.
    fn prime(&mut self) -> Result<()> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("priming"),
        });
        let k = &self.pipelines;
        {
            let mut rec = Rec::Timed(&mut enc, &mut self.timer);
            record_rebuild(&mut rec, k, Launch::Direct);
            record_contacts(&mut rec, k, self.buffers.n_bonds);
            pass(&mut rec, &k.integrate.gather_kick.label, |p| {
                k.integrate.dispatch(p, IntegratePass::GatherKick)
            });
        }
        self.finish_chunk(enc)?;
        // A one-off: kept out of the per-pass totals, which are scaled to all steps.
        self.timer.reset();
        util::pop_scope(scope, "priming pass")?;
        self.queue.write_buffer(&self.buffers.params, 0, bytemuck::bytes_of(&self.params));
        self.check_status()
    }

    /// Copy status (and timestamps) to the readback buffer, submit, read them back.
    fn finish_chunk(&mut self, mut enc: wgpu::CommandEncoder) -> Result<()> {
        let b = &self.buffers;
        enc.copy_buffer_to_buffer(&b.status, 0, &b.readback, 0, std::mem::size_of::<Status>() as u64);
        let ts = self.timer.resolve(&mut enc, &b.readback, STATUS_AREA);
        self.queue.submit([enc.finish()]);
        let bytes = util::map_read(&self.device, &b.readback, STATUS_AREA + ts)?;
        self.status = bytemuck::pod_read_unaligned(&bytes[..std::mem::size_of::<Status>()]);
        self.timer.accumulate(&bytes[STATUS_AREA as usize..]);
        Ok(())
    }

    /// The last status read back, decoded (`err_sphere` is a sphere index again).
    pub fn status(&self) -> Status {
        let mut s = self.status;
        if s.err_step != u32::MAX {
            let packed = s.err_sphere;
            s.err_sphere = packed / 2;
            if s.err_kind != ERR_NEIGHBOR_OVERFLOW && s.err_kind != ERR_INCOMING_OVERFLOW {
                s.err_kind = if packed & 1 == 1 { ERR_NONFINITE } else { ERR_OVERLAP };
            }
        }
        s
    }

    /// Turn a flagged status into the error the CPU path gives for the same event.
    fn check_status(&mut self) -> Result<()> {
        let s = self.status();
        if s.err_step == u32::MAX {
            return Ok(());
        }
        let step = s.err_step as u64;
        let sphere = s.err_sphere;
        Err(match s.err_kind {
            ERR_NEIGHBOR_OVERFLOW | ERR_INCOMING_OVERFLOW => Error::Capacity {
                step,
                sphere,
                what: format!(
                    "more than neighbor.capacity = {} neighbours {} it; raise neighbor.capacity",
                    self.params.nbr_cap,
                    if s.err_kind == ERR_NEIGHBOR_OVERFLOW { "above" } else { "below" }
                ),
            },
            ERR_OVERLAP => {
                let sz = std::mem::size_of::<Sphere>() as u64;
                let bytes =
                    util::read_buffer(&self.device, &self.queue, &self.buffers.spheres, sphere as u64 * sz, sz)?;
                let sp: Sphere = bytemuck::pod_read_unaligned(&bytes);
                Error::BlowUp {
                    step,
                    sphere: Some(sphere),
                    what: format!(
                        "contact overlap beyond {} of the radius at ({:.4e}, {:.4e}, {:.4e}): the \
                         time step is too large for the contact stiffness (use time.dt = \"auto\")",
                        self.params.max_overlap_ratio, sp.pos_r[0], sp.pos_r[1], sp.pos_r[2]
                    ),
                }
            }
            _ => Error::BlowUp {
                step,
                sphere: Some(sphere),
                what: "non-finite position or velocity".into(),
            },
        })
    }

    /// The live sizes of the state now (list entries, wall contacts, incident bonds), read
    /// back from the device: what [`traffic::StepTraffic`] needs.
    pub fn live_counts(&self) -> Result<traffic::LiveCounts> {
        let b = &self.buffers;
        let n = b.n_spheres as u64;
        let list = [
            (&b.nbr, n * 4),
            (&b.energy, n * std::mem::size_of::<SphereEnergy>() as u64),
            (&b.bond_inc, if b.n_bonds > 0 { n * 4 } else { 0 }),
        ];
        let r = self.read_many(&list)?;
        let sum = |bytes: &[u8]| bytemuck::pod_collect_to_vec::<u8, u32>(bytes).iter().map(|&x| x as u64).sum::<u64>();
        let energy: Vec<SphereEnergy> = bytemuck::pod_collect_to_vec(&r[1]);
        Ok(traffic::LiveCounts {
            spheres: n,
            bodies: b.n_bodies as u64,
            walls: b.n_walls as u64,
            cells: b.n_cells as u64,
            cap: b.nbr_cap as u64,
            pairs: sum(&r[0]),
            // Each touching pair counts on both of its spheres (`gather`'s pair count).
            touching: energy.iter().map(|e| (e.contacts & 0xffff) as u64).sum::<u64>() / 2,
            wall_contacts: energy.iter().map(|e| (e.contacts >> 16) as u64).sum(),
            bonds: b.n_bonds as u64,
            bond_slots: sum(&r[2]),
            scan_blocks: scan::n_blocks(b.n_cells) as u64,
            fed: b.fed,
        })
    }

    /// Read several buffers with one submit: (buffer, bytes) → bytes.
    fn read_many(&self, list: &[(&wgpu::Buffer, u64)]) -> Result<Vec<Vec<u8>>> {
        let mut offs = Vec::new();
        let mut total = 0u64;
        for (_, len) in list {
            offs.push(total);
            total += len.next_multiple_of(16);
        }
        let staging = util::buffer(
            &self.device,
            "snapshot readback",
            total,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("snapshot"),
        });
        for ((buf, len), off) in list.iter().zip(&offs) {
            if *len > 0 {
                enc.copy_buffer_to_buffer(buf, 0, &staging, *off, len.next_multiple_of(4));
            }
        }
        self.queue.submit([enc.finish()]);
        let bytes = util::map_read(&self.device, &staging, total)?;
        Ok(list
            .iter()
            .zip(&offs)
            .map(|((_, len), off)| bytes[*off as usize..(*off + *len) as usize].to_vec())
            .collect())
    }
}

impl Backend for GpuBackend {
    fn kind(&self) -> &'static str {
        "gpu"
    }

    fn adapter(&self) -> String {
        self.adapter.clone()
    }

    fn advance(&mut self, n: u64) -> Result<()> {
        let t0 = Instant::now();
        let mut left = n;
        while left > 0 {
            let mut chunk = left.min(self.check_every);
            let timed = self.timer.enabled() && self.chunks.is_multiple_of(TIMED_EVERY);
            if timed {
                chunk = chunk.min((self.timer.free() / PASSES_PER_STEP).max(1) as u64);
            }
            let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("steps"),
            });
            if timed {
                let mut rec = Rec::Timed(&mut enc, &mut self.timer);
                for _ in 0..chunk {
                    record_step(&mut rec, &self.pipelines, &self.buffers);
                }
                self.timed_steps += chunk;
            } else {
                let mut p = enc
                    .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("steps"), timestamp_writes: None })
                    .forget_lifetime();
                let mut rec = Rec::One(&mut p);
                for _ in 0..chunk {
                    record_step(&mut rec, &self.pipelines, &self.buffers);
                }
            }
            self.chunks += 1;
            self.total_steps += chunk;
            self.finish_chunk(enc)?;
            util::pop_scope(scope, "DEM steps")?;
            left -= chunk;
            self.check_status()?;
        }
        self.wall_seconds += t0.elapsed().as_secs_f64();
        Ok(())
    }

    fn snapshot(&mut self) -> Result<Snapshot> {
        let b = &self.buffers;
        let n = b.n_spheres as u64;
        let list = [
            (&b.bodies, b.n_bodies as u64 * std::mem::size_of::<Body>() as u64),
            (&b.spheres, n * std::mem::size_of::<Sphere>() as u64),
            (&b.energy, n * std::mem::size_of::<SphereEnergy>() as u64),
            (&b.wall_hist, n * b.n_walls as u64 * std::mem::size_of::<WallHist>() as u64),
            (&b.status, std::mem::size_of::<Status>() as u64),
            (&b.passage, b.n_bodies as u64 * 8 * b.n_passage as u64),
            (&b.bonds, b.n_bonds as u64 * std::mem::size_of::<Bond>() as u64),
            (&b.wear, n * std::mem::size_of::<Wear>() as u64),
        ];
        let r = self.read_many(&list)?;
        self.status = bytemuck::pod_read_unaligned(&r[4]);
        let s = self.status();
        Ok(Snapshot {
            step: s.step as u64,
            bodies: bytemuck::pod_collect_to_vec(&r[0]),
            spheres: bytemuck::pod_collect_to_vec(&r[1]),
            energy: bytemuck::pod_collect_to_vec(&r[2]),
            wall_hist: sphere_major(&bytemuck::pod_collect_to_vec(&r[3]), b.n_spheres as usize, b.n_walls as usize),
            passage: bytemuck::pod_collect_to_vec(&r[5]),
            bonds: bytemuck::pod_collect_to_vec(&r[6]),
            wear: bytemuck::pod_collect_to_vec(&r[7]),
            rebuilds: s.rebuilds as u64,
            max_contacts: s.max_contacts,
            max_neighbors: s.max_neighbors,
        })
    }

    fn contact_state(&mut self) -> Result<ContactState> {
        let b = &self.buffers;
        let n = b.n_spheres as usize;
        let cap = b.nbr_cap as u64;
        let list = [
            (&b.nbr, n as u64 * (1 + cap) * 4),
            (&b.hist, n as u64 * cap * std::mem::size_of::<ContactHist>() as u64),
        ];
        let r = self.read_many(&list)?;
        let nbr: Vec<u32> = bytemuck::pod_collect_to_vec(&r[0]);
        let hist: Vec<ContactHist> = bytemuck::pod_collect_to_vec(&r[1]);
        // Slot-major on the device (slot s of sphere i at s N + i), sphere-major here (i cap + s).
        let cap = cap as usize;
        let at = |k: usize| (k % cap) * n + k / cap;
        Ok(ContactState {
            counts: nbr[..n].to_vec(),
            partners: (0..n * cap).map(|k| nbr[n + at(k)]).collect(),
            hist: (0..n * cap).map(|k| hist[at(k)]).collect(),
        })
    }

    fn save_state(&mut self, e: &mut crate::checkpoint::Enc) -> Result<()> {
        GpuBackend::save_state(self, e)
    }
    fn load_state(&mut self, d: &mut crate::checkpoint::Dec) -> Result<()> {
        GpuBackend::load_state(self, d)
    }
    /// Per-pass GPU time from the timed chunks, scaled by steps run / steps timed (the priming
    /// pass is not in the sample: a one-off), plus the wall time of all `advance` calls.
    fn timings(&self) -> Vec<(String, f64)> {
        let mut t = Vec::new();
        if self.timer.enabled() && self.timed_steps > 0 {
            let scale = self.total_steps as f64 / self.timed_steps as f64;
            t.extend(self.timer.totals().into_iter().map(|(k, v)| (k, v * scale)));
        }
        t.push(("advance wall time".to_string(), self.wall_seconds));
        t
    }
}

impl ExternalForces for GpuBackend {
    /// Uploads into `body_ext` (SimBuffers); the next `advance` adds it in both half kicks.
    fn set_external(&mut self, ext: &[ForceTorque]) -> Result<()> {
        if ext.len() != self.buffers.n_bodies as usize {
            return Err(Error::Other(format!(
                "set_external: {} loads for {} bodies (one per body is needed)",
                ext.len(),
                self.buffers.n_bodies
            )));
        }
        if !ext.is_empty() {
            self.queue.write_buffer(&self.buffers.body_ext, 0, bytemuck::cast_slice(ext));
        }
        Ok(())
    }

    /// Reads `ext_work` back (one small copy).
    fn external_work(&mut self) -> Result<Vec<f64>> {
        let n = self.buffers.n_bodies as usize;
        let acc: Vec<[f32; 2]> = util::read_pod(&self.device, &self.queue, &self.buffers.ext_work, n)?;
        Ok(acc.into_iter().map(kahan_value).collect())
    }
}

/// Checkpoints ([`crate::checkpoint`]): every storage buffer of [`SimBuffers`] whole (state,
/// lists, histories, accounts, the status with its step counter, the indirect arguments),
/// the last status read back and the wall time so far. The uniforms (`params`, `scene`,
/// `concrete`) are the case's and rebuilt from it.
impl GpuBackend {
    fn state_buffers(&self) -> Vec<(&'static str, &wgpu::Buffer)> {
        const NAMES: [&str; 29] = [
            "bodies",
            "offsets",
            "spheres",
            "body_ft",
            "body_ext",
            "ext_work",
            "sphere_ft",
            "sphere_old",
            "nbr",
            "hist",
            "nbr_new",
            "hist_new",
            "inc",
            "pair_out",
            "wall_hist",
            "passage",
            "energy",
            "wear",
            "bonds",
            "bond_out",
            "bond_inc",
            "home",
            "pos_at_build",
            "cell_count",
            "cell_start",
            "cell_sphere",
            "sorted",
            "status",
            "args",
        ];
        NAMES.iter().map(|&n| (n, self.buffers.get(n).expect("a SimBuffers name"))).collect()
    }

    pub fn save_state(&self, e: &mut crate::checkpoint::Enc) -> Result<()> {
        e.tag("dem.gpu");
        crate::checkpoint::save_buffers(e, &self.device, &self.queue, &self.state_buffers())?;
        e.pods(std::slice::from_ref(&self.status));
        e.f64(self.wall_seconds);
        Ok(())
    }

    /// Restore what [`Self::save_state`] wrote (into a backend built from the same case).
    pub fn load_state(&mut self, d: &mut crate::checkpoint::Dec) -> Result<()> {
        d.tag("dem.gpu")?;
        crate::checkpoint::load_buffers(d, &self.queue, &self.state_buffers())?;
        let s: Vec<Status> = d.pods()?;
        self.status = *s.first().ok_or_else(|| d.corrupt("no DEM status"))?;
        self.wall_seconds = d.f64()?;
        util::wait(&self.device)
    }
}
