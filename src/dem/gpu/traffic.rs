//! Bytes the DEM step moves through memory, derived from the kernels' bindings and the live
//! counts (the bench's bandwidth figures, `benches/dem.rs` "bandwidth").
//!
//! Each kernel struct reports, per pass, the elements its dispatch reads and writes in each
//! binding it uses ([`Access`], e.g. [`super::ContactKernel::traffic`]) for given [`LiveCounts`];
//! the bytes are elements × the size of the Rust struct the binding holds ([`element_bytes`]).
//! The model counts the unique footprint: every live element a pass touches once per pass
//! (a neighbour's sphere read again by another thread counts once; an event-driven access such
//! as a passage crossing or a bond breaking counts zero). `tests/gpu_traffic.rs` checks without
//! a device that each pass's access list names exactly the storage bindings naga reflects for
//! its entry point, and writes only bindings the shader declares `read_write`.

use super::{BinKernel, BinPass, BondsKernel, BondsPass, ContactKernel, ContactPass, IntegrateKernel, IntegratePass};
use super::{NeighborsKernel, NeighborsPass};
use crate::dem::types::*;
use crate::gpu::scan::{ScanKernel, ScanPass};

/// The live sizes the traffic of a step depends on (read from the device after a run:
/// [`super::GpuBackend::live_counts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LiveCounts {
    pub spheres: u64,
    pub bodies: u64,
    pub walls: u64,
    /// Contact-grid cells.
    pub cells: u64,
    /// `neighbor.capacity`: slots per sphere of the fixed-stride lists.
    pub cap: u64,
    /// Own-list entries of all spheres (each pair once; the incoming lists hold as many).
    pub pairs: u64,
    /// Listed pairs touching now (the pair pass loads their whole history; the others only its
    /// head).
    pub touching: u64,
    /// Sphere–wall contacts touching now.
    pub wall_contacts: u64,
    pub bonds: u64,
    /// Incident-bond slots of all spheres (2 per sphere–sphere bond, 1 per foundation bond).
    pub bond_slots: u64,
    /// Blocks of the cell scan (`gpu::scan::n_blocks(cells)`).
    pub scan_blocks: u64,
    /// Whether the scene has feed bodies (the feed-entry pass then runs every step).
    pub fed: bool,
}

/// Elements of one binding a pass reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Access {
    /// The WGSL global (= `SimBuffers` field) name.
    pub binding: &'static str,
    pub read: u64,
    pub write: u64,
    /// Bytes moved per element: 0 = the whole element ([`element_bytes`]); 16 for a read of a
    /// split array's head member alone (`name_head`, `crate::gpu::window`).
    pub part: u64,
}

impl Access {
    pub fn new(binding: &'static str, read: u64, write: u64) -> Access {
        Access { binding, read, write, part: 0 }
    }

    /// Reads of the 16-byte head member alone of `read` elements.
    pub fn head(binding: &'static str, read: u64) -> Access {
        Access { binding, read, write: 0, part: 16 }
    }

    /// Bytes read and written.
    pub fn bytes(&self) -> (u64, u64) {
        let e = if self.part > 0 { self.part } else { element_bytes(self.binding) };
        (self.read * e, self.write * e)
    }
}

/// Bytes of one element of the binding `name`, from the Rust type it holds (0 for a name no
/// DEM or scan kernel binds: the reflection test fails on it).
pub fn element_bytes(name: &str) -> u64 {
    use std::mem::size_of;
    (match name {
        "bodies" => size_of::<Body>(),
        "spheres" => size_of::<Sphere>(),
        "offsets" | "pos_at_build" => 16,
        "home" => 16,
        "body_ft" | "body_ext" | "sphere_ft" => size_of::<ForceTorque>(),
        "ext_work" => 8,
        "sphere_old" => size_of::<SphereOld>(),
        "hist" | "hist_new" => size_of::<ContactHist>(),
        "pair_out" => size_of::<PairOut>(),
        "wall_hist" => size_of::<WallHist>(),
        "energy" => size_of::<SphereEnergy>(),
        "wear" => size_of::<Wear>(),
        "bonds" => size_of::<Bond>(),
        "bond_out" => size_of::<BondOut>(),
        "status" => size_of::<Status>(),
        "nbr" | "nbr_new" | "inc" | "bond_inc" | "cell_count" | "cell_start" | "cell_sphere" | "sorted" | "args"
        | "passage" | "scan_in" | "scan_out" | "block_sums" => 4,
        _ => 0,
    }) as u64
}

/// One labelled pass of a step with what it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct PassTraffic {
    /// `file_stem.entry`, the pass label of the per-pass timings.
    pub label: String,
    pub accesses: Vec<Access>,
}

impl PassTraffic {
    fn new(module: &str, entry: &str, accesses: Vec<Access>) -> PassTraffic {
        let stem = module.rsplit('/').next().unwrap_or(module).trim_end_matches(".wgsl");
        PassTraffic { label: format!("{stem}.{entry}"), accesses }
    }

    /// Bytes read + written.
    pub fn bytes(&self) -> u64 {
        self.accesses.iter().map(|a| a.bytes().0 + a.bytes().1).sum()
    }
}

/// Which part of a step a pass belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Runs every step.
    Every,
    /// Runs (non-empty) only on a rebuild step; otherwise launched with zero workgroups.
    Rebuild,
    /// Runs every step when the scene has bonds.
    Bonds,
    /// Runs every step when the scene has feed bodies (`integrate.admit`).
    Feed,
}

/// One pass of the step: kernel module, entry point, phase and its accesses.
pub struct PassSpec {
    pub module: &'static str,
    pub entry: &'static str,
    pub phase: Phase,
    pub traffic: Vec<Access>,
}

/// Every pass of a step in recording order (`record_step`) with its traffic for `c`.
pub fn passes(c: &LiveCounts) -> Vec<PassSpec> {
    use Phase::*;
    let p = |module, entry, phase, traffic| PassSpec { module, entry, phase, traffic };
    let i = |w| IntegrateKernel::traffic(w, c);
    let n = |w| NeighborsKernel::traffic(w, c);
    let b = |w| BinKernel::traffic(w, c);
    let s = |w| ScanKernel::traffic(w, c.cells, c.scan_blocks);
    let k = |w| ContactKernel::traffic(w, c);
    let bd = |w| BondsKernel::traffic(w, c);
    vec![
        p("dem/integrate.wgsl", "admit", Feed, i(IntegratePass::Admit)),
        p("dem/integrate.wgsl", "kick_drift", Every, i(IntegratePass::KickDrift)),
        p("dem/integrate.wgsl", "update_members", Every, i(IntegratePass::UpdateMembers)),
        p("dem/neighbors.wgsl", "check", Every, n(NeighborsPass::Check)),
        p("dem/neighbors.wgsl", "prepare", Every, n(NeighborsPass::Prepare)),
        p("dem/bin.wgsl", "clear", Rebuild, b(BinPass::Clear)),
        p("dem/bin.wgsl", "count", Rebuild, b(BinPass::Count)),
        p("common/scan.wgsl", "scan_blocks", Rebuild, s(ScanPass::Blocks)),
        p("common/scan.wgsl", "scan_top", Rebuild, s(ScanPass::Top)),
        p("common/scan.wgsl", "scan_add", Rebuild, s(ScanPass::Add)),
        p("dem/bin.wgsl", "scatter", Rebuild, b(BinPass::Scatter)),
        p("dem/bin.wgsl", "sort_cells", Rebuild, b(BinPass::SortCells)),
        p("dem/neighbors.wgsl", "build", Rebuild, n(NeighborsPass::Build)),
        p("dem/neighbors.wgsl", "copy_back", Rebuild, n(NeighborsPass::CopyBack)),
        p("dem/neighbors.wgsl", "incoming", Rebuild, n(NeighborsPass::Incoming)),
        p("dem/contact.wgsl", "pairs", Every, k(ContactPass::Pairs)),
        p("dem/contact.wgsl", "walls", Every, k(ContactPass::Walls)),
        p("dem/contact.wgsl", "gather", Every, k(ContactPass::Gather)),
        p("dem/bonds.wgsl", "forces", Bonds, bd(BondsPass::Forces)),
        p("dem/bonds.wgsl", "gather", Bonds, bd(BondsPass::Gather)),
        p("dem/integrate.wgsl", "gather_kick", Every, i(IntegratePass::GatherKick)),
    ]
}

/// Bytes of a step: the passes that run every step and those of one rebuild, apart.
#[derive(Clone, Debug, PartialEq)]
pub struct StepTraffic {
    pub every: Vec<PassTraffic>,
    pub rebuild: Vec<PassTraffic>,
}

impl StepTraffic {
    /// The traffic of a step of a scene with `c` (bond passes only when it has bonds).
    pub fn new(c: &LiveCounts) -> StepTraffic {
        let mut t = StepTraffic { every: Vec::new(), rebuild: Vec::new() };
        for p in passes(c) {
            let pt = PassTraffic::new(p.module, p.entry, p.traffic);
            match p.phase {
                Phase::Every => t.every.push(pt),
                Phase::Bonds if c.bonds > 0 => t.every.push(pt),
                Phase::Bonds => {}
                Phase::Feed if c.fed => t.every.push(pt),
                Phase::Feed => {}
                Phase::Rebuild => t.rebuild.push(pt),
            }
        }
        t
    }

    /// Bytes of the passes that run every step.
    pub fn every_bytes(&self) -> u64 {
        self.every.iter().map(PassTraffic::bytes).sum()
    }

    /// Bytes of one rebuild.
    pub fn rebuild_bytes(&self) -> u64 {
        self.rebuild.iter().map(PassTraffic::bytes).sum()
    }

    /// Mean bytes per step over `steps` steps holding `rebuilds` rebuilds (the rebuild's share
    /// amortised over the steps).
    pub fn per_step(&self, steps: u64, rebuilds: u64) -> f64 {
        self.every_bytes() as f64 + self.rebuild_bytes() as f64 * rebuilds as f64 / steps.max(1) as f64
    }
}
