//! # cdema — water, gravel and concrete that wears
//!
//! A discrete-element (DEM) simulator on wgpu with a CPU reference path that implements the same
//! algorithms. This crate is the foundation: case files, CLI, CPU and GPU backends and the
//! sphere DEM with per-sphere contact-energy accounts; gravel clumps (rigid bodies of member
//! spheres, grading curves, sediment feed, outflow and passage counting); bonded concrete with
//! energy-driven fracture ratios and abrasion-depth maps (abraded volume per lattice-column
//! area, `output::abrasion`). The water solver runs water-only
//! cases on both backends; water and DEM bodies are coupled by the rigid projection on both
//! backends ([`coupling::CpuCoupled`], [`coupling::gpu::GpuCoupled`]; docs/COUPLING.md).
//!
//! ## Parts
//! | module | role |
//! |---|---|
//! | [`case`] | JSON case files → validated [`scene::Scene`] (generators, CSV loader, time step rule) |
//! | [`scene`] | the resolved scene every backend is built from |
//! | [`dem`] | device layout ([`dem::types`]), contact laws, CPU backend, energy bookkeeping |
//! | [`gpu`] | physics-free GPU plumbing: adapter/device creation, WGSL files, assembly and naga validation, compute entries (pipelines and bind groups built once), buffers, readback, pass timing, the prefix scan; the DEM's GPU backend is [`dem::gpu`], the water's [`fluid::gpu`] |
//! | [`shaders`] | the one shader registry: every kernel module (DEM, fluid, coupling) with the generated constant preludes (from [`gpu::scan`], [`dem::gpu`], [`fluid::gpu`]) and common files it lists |
//! | [`backend`] | the `Backend` trait and `Snapshot` |
//! | [`sim`] | the one driver of every kind of run: [`sim::run`] builds the scene's [`sim::Stepper`] (DEM: [`sim::DemStepper`] over a `Backend`; water: [`sim::WaterStepper`] over [`fluid::Solver`]; coupled: [`sim::CoupledStepper`] over [`coupling::CpuCoupled`] or [`coupling::gpu::GpuCoupled`], the DEM's and the water's outputs at one cadence, `coupled.pvd` pairing their frames) and drives it with one cadence of series rows, frames, progress line and summary.json (the order of one run is in its module doc); blow-up stops; `cdema compare`'s snapshot comparison |
//! | [`pool`] | the CPU path's persistent worker pool (DEM passes and water loops) |
//! | [`memory`] | host memory (`/proc/meminfo`, `CDEMA_MEMORY_LIMIT_BYTES`) against a case's estimate: `check` warns, `run` refuses (exit 2) unless `--force` |
//! | [`output`] | series.csv, summary.json (typed: the driver's header, the DEM section, the `water` and `coupling` sections), VTK `.vtp` frames + `.pvd` collections (one part, or several per time: [`output::vtk::write_pvd_parts`]); the paper's figures ([`output::plot`]: `cdema plot`, PNG through [`output::png`], Fig. 5 by [`output::render`] on the CPU or [`output::render_gpu`] on any adapter); the abrasion-depth map ([`output::abrasion`]) and the paper's Fig. 7 data, depth / (β × volume through x₀) along the centre line ([`output::abrasion_rate`]); the gravel's trajectories (`tracks.csv`, [`output::tracks`]) and their hops against Sklar & Dietrich 2004 ([`output::saltation`]: `cdema saltation`) |
//! | [`estimate`] | `cdema check`'s wall-time estimates per backend: steps × measured unit costs (README benchmarks) |
//! | [`reference`] | published reference tables (Martin & Moyce, Ghia, ten Cate), built in from `cases/validation/reference/` |
//! | [`validate`] | `cdema validate`: the bundled validation cases (`cases/validation/`) run against their references, one table, `validation.md` / `validation.json` |
//! | [`coupling`] | water + DEM bodies (APM rigid projection, docs/COUPLING.md): [`coupling::fraction`] (α_p, owner, ρ_p per water cell), [`coupling::refill`] (the bodies' φ hole refilled with the water it hides), [`coupling::rigid`] (impose, reduce, hydrodynamic load), [`coupling::CpuCoupled`] (the coupled step on the CPU; its passes and the buffers each reads and writes are in the [`coupling`] module doc), [`coupling::gpu`] (the GPU twins: fraction, impose, reduce, hydro_force into the DEM's `body_ext`, chained by [`coupling::gpu::GpuCoupling`]; [`coupling::gpu::GpuCoupled`]: the whole coupled step on the GPU — GPU DEM, [`fluid::gpu::GpuFluid::step_coupled`] with the mixture properties of the particle cells, the coupling kernels), [`coupling::memory`] (its host bytes and GPU buffers for `check` and `run`'s gates); DEM loads through [`backend::ExternalForces`] |
//! | [`fluid`] | the free-surface water solver: CPU reference step and the same step on the GPU ([`fluid::gpu::GpuFluid`], shaped like the DEM's: buffer set [`fluid::gpu::FluidBuffers`] bound by name, one kernel struct per WGSL file); its passes in order and the buffers each reads and writes are in the [`fluid`], [`fluid::gpu::step`] and [`fluid::gpu::buffers`] module docs; water-only cases run through `cdema run/check/compare` and the same driver as DEM cases (a scene without water runs no fluid pass, a scene with only water no DEM pass) |
//!
//! ## State (buffers; the CPU path holds the same arrays in `Vec`s)
//! The CPU path packs `nbr`, `hist` and `inc` (sphere i's entries at `start[i]..start[i + 1]`,
//! no empty slots) and keeps bodies and spheres in cell (Z-order) order internally
//! ([`dem::order`]); its snapshots and contact states are in this layout and the case order.
//! It fuses the gather's owner half into `contact.pairs` (per block of owners, after their
//! wall contacts: the same sums in the same order) and keeps no `pair_out`: the pair pass
//! writes each evaluated pair's partner half (force, ΔE, partner torque, U, flags; CPU-only
//! 36 bytes) straight to its place in incoming order, stamped with the pass number, so
//! `contact.gather` reads one contiguous run per sphere. At each rebuild it also notes per
//! sphere the walls that may come within reach before the next one (`wall_near`, a bit mask
//! of `pos_at_build`: static walls whose gap there is below −(skin + rounding) are left out),
//! and its wall contacts test only those and the live ones: the same walls in the same order
//! as a test of every wall, so the same bits.
//!
//! | buffer | type | size |
//! |---|---|---|
//! | `bodies` | [`dem::types::Body`] (split position hi + lo, quaternion, v, ω, angular momentum L, inertia, members, state) | n_bodies |
//! | `offsets` | `[f32;4]` member offset in the body frame | n_spheres |
//! | `spheres` | [`dem::types::Sphere`] world-frame members (split position) | n_spheres |
//! | `body_ft` | [`dem::types::ForceTorque`] on each body, about its centre of mass | n_bodies |
//! | `body_ext` | [`dem::types::ForceTorque`] external load per body (`backend::ExternalForces`; the coupling's F_h, T_h), zero unless set | n_bodies |
//! | `ext_work` | `[f32;2]` compensated work of `body_ext` per body, J | n_bodies |
//! | `sphere_ft` | [`dem::types::ForceTorque`] on each sphere, about its centre | n_spheres |
//! | `sphere_old` | [`dem::types::SphereOld`] member velocity and ω at the orientation before the drift | n_spheres |
//! | `passage` | `u32` crossings [forward, backward] per (body, passage plane) | 2 n_bodies n_passage |
//! | `bonds` | [`dem::types::Bond`] concrete bonds (owner a < b, or a foundation bond) | n_bonds |
//! | `bond_out` | [`dem::types::BondOut`] force, torques, work, elastic energy per bond | n_bonds |
//! | `bond_inc` | `u32`: incident bonds per sphere, `2·bond + side`, ascending | N(1+bond_cap) |
//! | `wear` | [`dem::types::Wear`] abrasion Σ ΔE_nm and bond work per sphere | N |
//! | `home` | `[f32;4]×2` initial centre (hi, lo): bond strains from displacements | 2N |
//! | `concrete` (uniform) | [`dem::types::ConcreteParams`] k_n, k_s, σ⁽⁰⁾, A, β C_w / V, … | 1 |
//! | `nbr` | `u32`: own-list counts `[0, N)`, then `N × cap` partner ids (partners j > i; on the GPU slot-major, slot s of sphere i at N + s·N + i) | N(1+cap) |
//! | `hist` | [`dem::types::ContactHist`] aligned with the own slots (one per pair; GPU: s·N + i) | N × cap |
//! | `inc` | `u32`: incoming counts, then `N × cap` owner slots `i·cap + s` naming the sphere, ascending | N(1+cap) |
//! | `pair_out` | [`dem::types::PairOut`] per own slot: force, torques, ΔE, U (GPU: s·N + i) | N × cap |
//! | `nbr_new`, `hist_new` | GPU rebuild targets, copied back into `nbr`, `hist` | as above |
//! | `wall_hist` | [`dem::types::WallHist`] per (sphere, wall), with the wall's account (wall-major on the GPU, sphere-major in snapshots) | N × n_walls |
//! | `energy` | [`dem::types::SphereEnergy`] account, elastic, contact counts | N |
//! | `pos_at_build` | `[f32;4]` sphere centre at the last rebuild | N |
//! | `cell_count`, `cell_start` | `u32` per grid cell (+1) | n_cells |
//! | `cell_sphere`, `sorted` | `u32` cell of each sphere; spheres sorted by cell | N |
//! | `status` | [`dem::types::Status`] step, rebuild flag, errors, maxima | 1 |
//!
//! On the GPU, `hist`, `hist_new`, `pair_out` and `wall_hist` may exceed one storage binding
//! (lavapipe: 128 MiB; at 1M spheres and 24 slots each history array is 1.15 GB): each stays
//! one buffer and is bound as windows of it ([`gpu::window`]; `hist`, `hist_w1`, …), the
//! kernels reach it through generated accessors, and `cdema check` holds it against the
//! windows the widest entry point can bind ([`dem::gpu::split_limit`]) and the largest buffer.
//! Every other buffer must fit one binding.
//!
//! ## One step (KDK leapfrog; passes in order, each a labelled compute pass on the GPU)
//! At entry `body_ft` holds the forces of the end of the previous step. Priming at t = 0 (before
//! step 1, `step` stays 0): a rebuild, then the three `contact.*` passes and
//! `integrate.gather_kick` with `params.prime = 1`: forces are computed, histories record δ, the
//! force and the normal but keep ξ, the accounts get the springs' initial energy, and
//! `gather_kick` only stores `body_ft` (no kick). Step 1 then rebuilds only if a sphere moved.
//! The CPU path fuses passes 1–3 into one loop over bodies.
//! 0. `integrate.admit` (scenes with feed bodies only; bodies; r `spheres`, `offsets`,
//!    `cell_start`, `sorted`, rw `bodies`, `status`): a pending body whose insertion step has
//!    come becomes active (and flags a rebuild) if no member overlaps an active sphere or one
//!    of a body due before it, in `spheres` as the previous step left them ([`dem::entry`]; the
//!    GPU takes the candidates from the last rebuild's grid, the CPU tests every sphere); else
//!    it waits for the next step.
//! 1. `integrate.kick_drift` (active bodies; r `body_ft`, `body_ext`, rw `bodies`, `passage`, w `sphere_old`):
//!    v += (F/m + g)·Δt/2, L += T·Δt/2, (x_hi, x_lo) += v·Δt by an exact two-sum; rotation by
//!    the free-body splitting of [`dem::clump::rotate_free`] (exact q ← exp(ωΔt) q, ω = L/I,
//!    for isotropic bodies); members' old velocity and ω into `sphere_old`; passage-plane
//!    crossings of the centre counted per body and direction.
//! 2. `integrate.update_members` (spheres; r `bodies`, `offsets`, w `spheres`): world centre
//!    X + R(q)·o (split), centre velocity V + ω × R(q)o, ω, body mass.
//! 3. `neighbors.check` (spheres; r `spheres`, `pos_at_build`, rw `status`): flag a rebuild when
//!    |x − x_build| > skin/2.
//! 4. `neighbors.prepare` (1 thread; rw `status`, w indirect args): step += 1; when flagged,
//!    enables the rebuild passes below through indirect dispatch arguments (no host readback).
//! 5. rebuild (only when flagged): `bin.clear` → `bin.count` (atomic integer counts per cell) →
//!    `scan.{blocks,top,add}` (exclusive prefix sum → `cell_start`) → `bin.scatter` →
//!    `bin.sort_cells` (each cell's run sorted by sphere index: deterministic order) →
//!    `neighbors.build` (r `spheres`, `cell_start`, `sorted`, `nbr`, `hist`; w `nbr_new`,
//!    `hist_new`): each sphere i scans its 27 cells, z-y-x order, for partners j > i of another
//!    body with |x_i − x_j| < r_i + r_j + skin, carrying over the history of partners it had;
//!    new slots start with ξ = 0, F = 0, δ = current overlap; overflow flags the sphere →
//!    `neighbors.copy_back` (→ `nbr`, `hist`, `pos_at_build`) → `neighbors.incoming` (r `nbr`,
//!    w `inc`): for each sphere the owner slots that name it, ascending.
//! 6. `contact.pairs` (owners; r `spheres`, `nbr`, rw `hist`, w `pair_out`): each pair once,
//!    by the law below; δ > max_overlap_ratio·min(r) flags a blow-up.
//!    `contact.walls` (spheres; rw `wall_hist`, `energy`, w `sphere_ft`): walls in index order.
//!    `contact.gather` (spheres; r `nbr`, `inc`, `pair_out`, rw `sphere_ft`, `energy`): each
//!    sphere adds its own slots in order, then its incoming slots (±F, its torque, ½ΔE into its
//!    account, ½U): no float atomics.
//!    Pairs of spheres that share an intact bond are skipped (the bond carries them); each
//!    pair's `PairOut` says which side's abrasion account it feeds (concrete–gravel by
//!    default), and the gather adds ½ΔE into `wear.abrasion` for those.
//!    Concrete only (a scene without bonds records no bond pass): `bonds.forces` (bonds; r
//!    `spheres`, `sphere_old`, `wear`, `home`, rw `bonds`, w `bond_out`): normal and shear
//!    springs, γ_f = min(1, β C_w Σ ΔE_nm / V) of both ends weakens f_b = A (σ_a + σ_b)/2 with
//!    σ = (1 − γ_f) σ⁽⁰⁾; a bond over it breaks for good (mode, place, step; flags a rebuild),
//!    and every bond of a sphere at γ_f = 1 breaks whatever its load (mode `BREAK_ABRADED`:
//!    the sphere is then held by contacts only and counts as plucked)
//!    → `bonds.gather` (spheres; r `bond_inc`, `bond_out`, rw `sphere_ft`, `energy`, `wear`).
//! 7. `integrate.gather_kick` (bodies; r `sphere_ft`, `spheres`, w `body_ft`, rw `bodies`,
//!    `status`, `ext_work`): F = Σ members, T = Σ (τ_s + (x_s − X) × F_s) into `body_ft`; the
//!    external work (F_ext·v + T_ext·ω)·Δt at the half-step v, ω into `ext_work`; both half
//!    kicks use F + F_ext, T + T_ext; v += (F/m + g)·Δt/2,
//!    L += T·Δt/2, ω = R I⁻¹ Rᵀ L; a body whose centre passed an outflow plane is removed
//!    (frozen, its members' `ids.z` cleared (w `spheres`), flags a rebuild); non-finite state
//!    flags a blow-up.
//!
//! Inactive bodies (pending feed bodies, removed ones) have `ids.z = 0` spheres: no lists, no
//! wall contacts, no forces. On the GPU all kernels of a chunk of steps go into one compute
//! pass (labelled debug groups); one chunk in 16 runs each kernel in its own timestamped pass
//! for the per-pass `timings_s`. Only the 48-byte `status` is read back per chunk. The bytes
//! each pass moves for given live counts are [`dem::gpu::traffic`] (each kernel struct's
//! `traffic`, checked against the shaders' bindings by `tests/gpu_traffic.rs`);
//! `cargo bench --bench dem -- bandwidth` sets them against the adapter's copy bandwidth
//! measured in the same run ([`gpu::copy`]).
//!
//! ## Contact law (both backends; `dem::law` and `shaders/dem/contact.wgsl`)
//! n = (x_j − x_i)/d, δ = r_i + r_j − d > 0, contact arms a_i = (r_i − δ/2) n,
//! a_j = −(r_j − δ/2) n, relative contact-point velocity v_r = (v_i + ω_i × a_i) −
//! (v_j + ω_j × a_j), δ̇ = v_n = v_r·n (> 0 approaching), v_t = v_r − v_n n.
//! Separations use the split positions: x_j − x_i = (hi_j − hi_i) + (lo_j − lo_i).
//! m* = m_i m_j/(m_i + m_j) (body masses; m* = m_i for walls), R* likewise.
//! * Normal: linear F_s = k_n δ, U = k_n δ²/2; Hertz F_s = k_H δ^{3/2}, k_H = (4/3)E*√R*,
//!   U = (2/5) k_H δ^{5/2}. Dashpot F_d = c_n δ̇ with c_n from [`dem::types::PairParams`]:
//!   γ mode c_n = γ_n m*; restitution mode, linear c_n = 2ζ√(m* k_n), Hertz the Tsuji dashpot
//!   c_n = α √(m* k_H √δ) (Tsuji et al. 1992), α resolved by the case so that a binary impact
//!   rebounds at `restitution` for the pair's clip setting, at any speed ([`dem::restitution`]).
//!   F_n = F_s + F_d, clipped at ≥ 0 when `clip` = 1 (then a linear pair rebounds above its
//!   nominal e: 0.2 → 0.325; see docs/CASE_FORMAT.md, "What `restitution` means"). Force on i:
//!   −F_n n.
//! * Tangential: ξ ← ξ − (ξ·n)n rescaled to its old length; ξ += v_t Δt; F_t = −k_t ξ − c_t v_t
//!   (Hertz: k_t = 8G*√(R*δ)); when |F_t| > μ F_n⁺: F_t ← μ F_n⁺ F̂_t, ξ ← −(F_t + c_t v_t)/k_t.
//! * Torque on i about its centre: a_i × F_i.
//!
//! ## Energy accounts
//! Per contact and step the pair loses ΔE = ∫ f_i·(v_j − v_i) dt (MODEL.md §2), taken by the
//! trapezoid rule −½(F_old·v_r,old + F_new·v_r)Δt (v_r = v_i^c − v_j^c): the total contact force on i at the start
//! and end of the step (`hist.force`; 0 when apart), and the half-step contact-point
//! velocities at the last step's arms (`hist.normal`, δ_old, and `sphere_old`: a clump's
//! lever arms and ω = R I⁻¹ Rᵀ L turn during the drift) and the current ones. That is
//! exactly the energy the KDK integrator removes from the bodies, rotation and the entry and
//! exit steps included, so the balance closes to rounding; over a whole collision of a linear
//! spring the elastic part cancels exactly. Each side credits its ½ share to its own account
//! (`energy.acc`), the wall's ½ share goes to `wall_hist.energy`. Accounts are compensated
//! (Kahan) f32 pairs, so 10⁷ increments of 1e-9 J do not stall. Summed over spheres and walls,
//! the accounts equal the mechanical energy lost, which includes what the springs hold now;
//! reported `dissipated` = Σ accounts − elastic. The priming pass books each contact's initial
//! spring energy into the accounts (½ each side), so `dissipated` starts at 0 for a bed that
//! starts with overlaps.
//!
//! ## Coupled step (a case with water and bodies; [`coupling::CpuCoupled::step`])
//! | pass | reads | writes |
//! |---|---|---|
//! | `time_step` | fluid `u`, DEM `bodies` | Δt = n_sub dt_DEM |
//! | `fraction` | DEM `spheres`, `bodies`, `wear` | `alpha`, `owner`, `rho_p` (per water cell); the list of faces with body weights (`rigid::BodyFaces`); per body its excess mass beyond the grid's open sides (`outside`, the last step's kept: `rigid::outside_excess`) |
//! | `refill` (free surface only, [`coupling::refill`]) | `owner`, `alpha`, fluid `phi`, the static `solid` | fluid `phi`: per body the water hidden in its cells into the air of its cut cells and their neighbours, none within 2 cells of real air |
//! | `exchange` | last step's `alpha`, `owner` and fluid `rho`; `refresh_properties` → `rho`; `u` (the switched momentum over the updated faces and the open sides' boundary faces: `rigid::switch_face`), `outside` and its last value, DEM `bodies`, the last step's free velocities | per-body motions holding the field's momentum (docs/COUPLING.md, momentum; "A body crossing an open side") |
//! | `impose` | the body-face list, the motions; with `coupling.partial_faces = "fluid_part"` the fluid parts `uf` (the last step's mapped onto this step's list by face id: `rigid::map_fluid_part`), u ← Σ a_b V_b + (1 − A) u_f | fluid `u` (body faces, ghosts) |
//! | `project_velocity` | `phi`, `alpha`, `rho_p`, `u` | `rho`, `mu`, MG weights, `p1`, `u` |
//! | fluid step (VOF, `refill` again, properties, RK2 + projections) | `u`, `phi`, `alpha`, `rho_p` | `phi`, `rho`, `mu`, `u`, `p`, `p1`, the water in/out through the sides (`boundary_flux`; GPU `bflux`) |
//! | `advance_fluid_part` (fluid part only) | `u` (u*), the imposed values, `rho`, `phi`, `alpha` (`rigid::SurfaceMask`, empty in single-phase cases) | `uf`: the step's increment with the water's weight, the skin friction; u_f = u* next to a free surface |
//! | `reduce` + `hydro_force` + `remember` | `u`, `rho`, the body-face list (fluid part: less (1 − A) u_f per face), DEM `bodies` | per-body (F_h, T_h); the DEM velocity they alone give (f32 kicks) and ω̃ for the next `exchange` |
//! | `dem_substeps` | (F_h, T_h) | DEM `ext` (held load), then the DEM step above n_sub times, `ext_work` |
//!
//! On the GPU ([`coupling::gpu::GpuCoupled::step`]) the same passes in the same order: the host
//! reads back the DEM bodies and the fluid's max speeds for `time_step` (the shared rule
//! [`coupling::time_step`]); `owner` and the fluid's `rho` kept, `fraction`, `pad` in one
//! submit with `alpha_pad`, `rho_pad` copied into the fluid's `alpha_p`, `rho_p`;
//! `prepare` (also `body_x.outside`, the last kept in `outside_last`), the refill (free surface only: `reach_cells`, `shut_cells` → `reach`, `shut`;
//! `body_sums` → `body_fill`; `apply` → fluid `phi`; φ's ghost fill), `properties_mixture`,
//! `reduce`, `switch_cells`, `switch_momentum`, `exchange`, `impose` in a second; then
//! [`fluid::gpu::GpuFluid::step_coupled`] (ghost fill, `properties_mixture`, weights, MG-PCG
//! into `guess1`, correction = `project_velocity`; then VOF, the refill again, and the flow
//! with `properties_mixture`, `rhs_mixture`); `reduce`, `hydro_force` → DEM `body_ext` and
//! `body_x`; n_sub GPU DEM steps. With `coupling.partial_faces = "fluid_part"` also
//! `face_weight` after `fraction` (r `alpha_p`, `owner`, `face_mask`; w `face_a`), `parts_out`
//! and `parts_back` around each `reduce` (the body parts into `u_*`, the face values kept in
//! `u_save`), `impose` reading and leaving the parts in `u_part`, and after the fluid step the
//! free-surface test (`solid_x`…`near_z`: `alpha_p`, `phi` → `near_a`, `near_b`) and
//! `advance_parts` (r `u_*`, `rho`, `face_a`, `near_a`; rw `u_part`).
//!
//! ## Determinism
//! Cell lists are sorted by index, neighbour lists built in a fixed cell order, forces gathered
//! per sphere: the same case on the same backend gives the same bits on every run; the CPU path
//! gives the same bits for any thread count (its parallel loops split index ranges by item and
//! thread counts only and run on one persistent pool, [`pool`]: the DEM's passes and the
//! water's loops by the hot hand-over `pool::run_jobs_hot`, whose poll length changes speed
//! only), its SIMD pair lanes ([`dem::lanes`], SSE / AVX / AVX-512 builds
//! chosen at run time) do the scalar code's operations in its order, and its internal cell-order
//! sort changes no bits (pair owners, list orders and sums follow case indices). The fluid's reductions (PCG dot products, water
//! volume, max |∇·u|) are two-stage in a fixed order; its max-speed reduction takes `atomicMax`
//! of u32 bit patterns of non-negative floats, which is order-independent. A run stopped and
//! resumed from a checkpoint ([`checkpoint`], `cdema run --resume`) gives the same bits as one
//! never stopped: a checkpoint holds every array and device buffer the next step reads.

// Validation writes `!(x > 0.0)` on purpose: it rejects NaN, which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod backend;
pub mod case;
pub mod checkpoint;
pub mod coupling;
pub mod dem;
pub mod error;
pub mod estimate;
pub mod fluid;
pub mod gpu;
pub mod memory;
pub mod output;
pub mod pool;
pub mod reference;
pub mod scene;
pub mod shaders;
pub mod sim;
pub mod validate;

pub use error::{Error, Result};
