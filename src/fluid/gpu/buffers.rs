//! The GPU fluid state: every buffer the fluid kernels bind, by name ([`FluidBuffers::get`],
//! as `SimBuffers::get` for the DEM), with the pressure solver's buffers in
//! [`SolverBuffers`] (built from a multigrid hierarchy alone, so the solver can run on its
//! own). All f32; padded layouts of `grid::Field` unless compact.
//!
//! | name | content | layout |
//! |---|---|---|
//! | `u0`, `u1`, `u2` | face velocity per component (uⁿ at the step start, u⁽¹⁾ after stage 1, uⁿ⁺¹ at the end) | padded faces |
//! | `ubase0..2` | uⁿ for the second RK stage | padded faces |
//! | `pred0..2` | predicted velocity (the RK combination) | padded faces |
//! | `f0..2` | momentum right-hand side F(u) | padded faces |
//! | `phi`, `rho`, `mu` | water fraction, mixture density, viscosity (+ eddy viscosity) | padded cells |
//! | `solid` | solid fraction α_s: the one copy every kernel binds | compact cells |
//! | `mask0..2` | u32 1 on updated faces (from the initial `solid`) | compact faces |
//! | `phic`, `flux` | VOF indicator and face fluxes of one sweep | padded cells; compact faces |
//! | `bflux` | the step's water in, out through the sides of each axis, cell volumes | 8 f32 (x in, x out, y…, z…, 2 unused) |
//! | `w0..2` | fine face weights 1/ρ_f (copied into the multigrid level 0) | compact faces |
//! | `div` | projection right-hand side (copied into `mg_b`) | compact cells |
//! | `guess1`, `guess2` | pressure of stage 1 / 2, the next step's initial guesses | compact cells |
//! | `smax` | u32 bit patterns of max \|u_c\| | 16 bytes |
//! | `stats_part`, `stats_out` | partial sums; water volume / h³ and max \|∇·u\| | 2 per workgroup; 16 bytes |
//! | uniforms | `momentum{c}`, `stage`, `step`, `vof{a}`, `fill.phi{a}`, `fill.mu{a}`, `fillu{c}.{axis}`, `weights{c}`, `smagorinsky`, `divergence{s}`, `correct{s}.{c}`, `speed{c}`, `stats` | one block each |
//! | solver | `mg_w`, `mg_diag`, `mg_x`, `mg_b`, `mg_r` (all levels); `pcg_d`, `pcg_q`, `pcg_sol`, `pcg_base`, `pcg_delta`, `pcg_partial`, `pcg_scal`; uniforms `level{k}`, `pcg` | [`SolverBuffers`] |
//!
//! A kernel binds a WGSL global to a buffer of the set through [`FluidBuffers::bind`]: the
//! global's own name, or the set name it is mapped to (`uf` → `u1` for the y component).

use std::collections::BTreeMap;

use super::pcg::{LevelParams, PcgParams};
use super::{correct, divergence, faces, fill, fillu, momentum, smagorinsky, speed, stats, vof, weights};
use crate::fluid::case::FluidSpec;
use crate::fluid::grid::{Field, Grid};
use crate::fluid::mg::Multigrid;
use crate::gpu::util::{buffer, buffer_init, groups_2d, STORAGE};
use crate::gpu::GpuContext;

/// Usage of every parameter block: bound as a uniform, rewritten by the queue.
const UNIFORM: wgpu::BufferUsages = wgpu::BufferUsages::UNIFORM.union(wgpu::BufferUsages::COPY_DST);

/// Bytes read back after every step: `smax`, `stats_out`, `bflux`.
pub const STAGING_BYTES: u64 = 64;

/// Named parameter blocks, created from `Pod` values.
#[derive(Default)]
struct Uniforms(BTreeMap<String, wgpu::Buffer>);

impl Uniforms {
    fn add<T: bytemuck::Pod>(&mut self, device: &wgpu::Device, name: String, v: &T) {
        let b = buffer_init(device, &format!("fluid.{name}"), bytemuck::bytes_of(v), UNIFORM);
        self.0.insert(name, b);
    }
}

/// The pressure solver's buffers for one multigrid hierarchy (all levels at their offsets).
pub struct SolverBuffers {
    pub w: wgpu::Buffer,
    pub diag: wgpu::Buffer,
    pub x: wgpu::Buffer,
    pub b: wgpu::Buffer,
    pub r: wgpu::Buffer,
    pub d: wgpu::Buffer,
    pub q: wgpu::Buffer,
    pub sol: wgpu::Buffer,
    /// p₀ of the last solve (its initial guess) and δ (its increment): p = p₀ + δ.
    pub base: wgpu::Buffer,
    pub delta: wgpu::Buffer,
    pub partial: wgpu::Buffer,
    /// CG scalars (16 f32): converged flag at 6, iterations at 7, residual at 10, ...
    pub scal: wgpu::Buffer,
    /// MAP_READ copy of `scal`.
    pub staging: wgpu::Buffer,
    uniforms: Uniforms,
    /// The `pcg` block as built (re-uploaded before a standalone solve).
    pub params: PcgParams,
    /// Per level: cells, coarse cells, coarse faces.
    pub levels: Vec<[u64; 3]>,
    pub nu: u32,
    pub coarse_sweeps: u32,
    pub singular: bool,
    /// Cells and extents of level 0, face offsets of its x, y, z weights in `w`.
    pub cells: usize,
    pub n0: [usize; 3],
    pub woff0: [usize; 3],
    pub max_dim: u32,
}

impl SolverBuffers {
    /// Buffers for the hierarchy of `mg` (its extents, flags, ν, coarse sweeps), relative
    /// tolerance `tol` and at most `max_it` iterations.
    pub fn new(device: &wgpu::Device, mg: &Multigrid, tol: f64, max_it: u32) -> SolverBuffers {
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        let lv = &mg.levels;
        let mut coff = Vec::new();
        let mut woff = Vec::new();
        let (mut c, mut f) = (0usize, 0usize);
        for l in lv {
            coff.push(c);
            c += l.cells();
            let mut o = [0usize; 3];
            for (a, oa) in o.iter_mut().enumerate() {
                *oa = f;
                f += faces(l.n, a);
            }
            woff.push(o);
        }
        let (total_c, total_f) = (c, f);
        let st = STORAGE;
        let n0 = lv[0].cells();
        let g0 = groups_2d(n0 as u64, super::WG_FLUID, max_dim);
        let nparts = g0[0] * g0[1];
        let params =
            PcgParams { cells: n0 as u32, nwg: g0[0], nparts, max_it, tol2: (tol * tol) as f32, ..Default::default() };
        let mut uniforms = Uniforms::default();
        uniforms.add(device, "pcg".into(), &params);
        let nl = lv.len();
        for k in 0..nl {
            uniforms.add(device, format!("level{k}"), &level_params(lv, k, &coff, &woff));
        }
        let levels = (0..nl)
            .map(|k| {
                let last = k + 1 == nl;
                [
                    lv[k].cells() as u64,
                    if last { 0 } else { lv[k + 1].cells() as u64 },
                    if last { 0 } else { (0..3).map(|a| faces(lv[k + 1].n, a) as u64).sum() },
                ]
            })
            .collect();
        SolverBuffers {
            w: buffer(device, "fluid.mg.w", (total_f * 4) as u64, st),
            diag: buffer(device, "fluid.mg.diag", (total_c * 4) as u64, st),
            x: buffer(device, "fluid.mg.x", (total_c * 4) as u64, st),
            b: buffer(device, "fluid.mg.b", (total_c * 4) as u64, st),
            r: buffer(device, "fluid.mg.r", (total_c * 4) as u64, st),
            d: buffer(device, "fluid.pcg.d", (n0 * 4) as u64, st),
            q: buffer(device, "fluid.pcg.q", (n0 * 4) as u64, st),
            sol: buffer(device, "fluid.pcg.sol", (n0 * 4) as u64, st),
            base: buffer(device, "fluid.pcg.base", (n0 * 4) as u64, st),
            delta: buffer(device, "fluid.pcg.delta", (n0 * 4) as u64, st),
            partial: buffer(device, "fluid.pcg.partial", (2 * nparts as u64) * 4, st),
            scal: buffer(device, "fluid.pcg.scal", 64, st),
            staging: buffer(
                device,
                "fluid.pcg.scal readback",
                64,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            uniforms,
            params,
            levels,
            nu: mg.nu,
            coarse_sweeps: mg.coarse_sweeps,
            singular: mg.singular(),
            cells: n0,
            n0: lv[0].n,
            woff0: woff[0],
            max_dim,
        }
    }

    /// The set name a WGSL global of `mg.wgsl` / `pcg.wgsl` binds at level `k`: `lv` →
    /// `level{k}`, `pp` → `pcg`, the multigrid vectors → `mg_*`, the CG vectors → `pcg_*`.
    pub fn global(name: &str, k: usize) -> String {
        match name {
            "lv" => format!("level{k}"),
            "pp" => "pcg".into(),
            "w" | "diag" | "x" | "b" | "r" => format!("mg_{name}"),
            _ => format!("pcg_{name}"),
        }
    }

    /// The buffer named `name` (see the module doc).
    pub fn get(&self, name: &str) -> Option<&wgpu::Buffer> {
        Some(match name {
            "mg_w" => &self.w,
            "mg_diag" => &self.diag,
            "mg_x" => &self.x,
            "mg_b" => &self.b,
            "mg_r" => &self.r,
            "pcg_d" => &self.d,
            "pcg_q" => &self.q,
            "pcg_sol" => &self.sol,
            "pcg_base" => &self.base,
            "pcg_delta" => &self.delta,
            "pcg_partial" => &self.partial,
            "pcg_scal" => &self.scal,
            _ => return self.uniforms.0.get(name),
        })
    }

    /// Record copying compact fine weights per component (the layout of
    /// [`Multigrid::set_weights`]) into level 0.
    pub fn copy_fine_weights(&self, enc: &mut wgpu::CommandEncoder, w: &[wgpu::Buffer; 3]) {
        for (a, wa) in w.iter().enumerate() {
            let bytes = (faces(self.n0, a) * 4) as u64;
            enc.copy_buffer_to_buffer(wa, 0, &self.w, (self.woff0[a] * 4) as u64, bytes);
        }
    }
}

/// The `Level` block of level `k` (extents, flags, offsets of it and its coarse level).
fn level_params(lv: &[crate::fluid::mg::Level], k: usize, coff: &[usize], woff: &[[usize; 3]]) -> LevelParams {
    let nl = lv.len();
    let l = &lv[k];
    let mut flags = 0u32;
    for a in 0..3 {
        if l.periodic[a] {
            flags |= 1 << a;
        }
        if k + 1 < nl && l.coarsen[a] {
            flags |= 1 << (3 + a);
        }
        for s in 0..2 {
            if l.dirichlet[a][s] {
                flags |= 1 << (6 + 2 * a + s);
            }
        }
    }
    let (nc, coff_c, cw) = if k + 1 < nl {
        let c = &lv[k + 1];
        (
            [c.n[0] as u32, c.n[1] as u32, c.n[2] as u32, c.cells() as u32],
            coff[k + 1] as u32,
            [woff[k + 1][0] as u32, woff[k + 1][1] as u32, woff[k + 1][2] as u32, 0],
        )
    } else {
        ([0; 4], 0, [0; 4])
    };
    LevelParams {
        n: [l.n[0] as u32, l.n[1] as u32, l.n[2] as u32, l.cells() as u32],
        nc,
        off: [coff[k] as u32, coff_c, 0, 0],
        woff: [woff[k][0] as u32, woff[k][1] as u32, woff[k][2] as u32, 0],
        cwoff: cw,
        flags: [flags, 0, 0, 0],
    }
}

/// Every buffer of the fluid step for one grid and case.
pub struct FluidBuffers {
    pub u: [wgpu::Buffer; 3],
    pub ubase: [wgpu::Buffer; 3],
    pub pred: [wgpu::Buffer; 3],
    pub f: [wgpu::Buffer; 3],
    pub phi: wgpu::Buffer,
    pub rho: wgpu::Buffer,
    pub mu: wgpu::Buffer,
    /// Particle cells of a coupled step (padded cell layout): solid fraction α_p and owner
    /// density ρ_p (kg/m³), copied from the coupling's `alpha_pad`, `rho_pad` each step. A
    /// water-only set ([`FluidBuffers::new`]) holds 4-byte placeholders (bound, never read).
    pub alpha_p: wgpu::Buffer,
    pub rho_p: wgpu::Buffer,
    /// The fluid's density ρ_fl for the advective term's share of a coupled step (padded cells,
    /// kg/m³; the bodies' volume counted as water), written by every `properties_mixture`
    /// before `rhs_mixture` reads it, so checkpoints need not carry it. A water-only set holds
    /// a 4-byte placeholder.
    pub rho_fl: wgpu::Buffer,
    /// α_s per cell, compact: the one copy (a coupling pass may rewrite it between steps).
    pub solid: wgpu::Buffer,
    pub mask: [wgpu::Buffer; 3],
    pub phic: wgpu::Buffer,
    pub flux: wgpu::Buffer,
    pub bflux: wgpu::Buffer,
    pub w: [wgpu::Buffer; 3],
    pub div: wgpu::Buffer,
    pub guess1: wgpu::Buffer,
    pub guess2: wgpu::Buffer,
    pub smax: wgpu::Buffer,
    pub stats_part: wgpu::Buffer,
    pub stats_out: wgpu::Buffer,
    /// MAP_READ: `smax` (16 bytes), `stats_out` (16 bytes), then `bflux` (32 bytes).
    pub staging: wgpu::Buffer,
    uniforms: Uniforms,
    pub solver: SolverBuffers,
    pub grid: Grid,
    /// Whether the Smagorinsky blocks exist (the case sets a constant).
    pub smagorinsky: bool,
    /// Padded cells, compact cells, faces per component, padded faces per component.
    pub padded_cells: u64,
    pub cells: u64,
    pub faces: [u64; 3],
    pub face_len: [usize; 3],
    /// Workgroups of `stats.partial`.
    pub stats_groups: [u32; 3],
    pub max_dim: u32,
    /// The τ = 1 blocks of `divergence{s}` and `correct{s}.{c}` ([`FluidBuffers::set_dt`]).
    div_base: divergence::DivParams,
    correct_base: [correct::CorrectParams; 3],
}

impl FluidBuffers {
    /// The buffers of `spec` on `grid`, with the solver's for `mg` (fields zero; the step
    /// uploads the initial state).
    pub fn new(device: &wgpu::Device, grid: &Grid, spec: &FluidSpec, mg: &Multigrid) -> FluidBuffers {
        FluidBuffers::with_particles(device, grid, spec, mg, false)
    }

    /// [`FluidBuffers::new`], with the particle cells `alpha_p`, `rho_p` sized for a coupled
    /// step when `particles`.
    pub fn with_particles(
        device: &wgpu::Device,
        grid: &Grid,
        spec: &FluidSpec,
        mg: &Multigrid,
        particles: bool,
    ) -> FluidBuffers {
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        let padded = Field::new(grid.n).data.len() as u64;
        let cells = grid.cells() as u64;
        let face_len = [0, 1, 2].map(|c| Field::new(grid.face_dims(c)).data.len());
        let fcount = [0, 1, 2].map(|c| faces(grid.n, c) as u64);
        let per_face = |stem: &str| {
            [0, 1, 2].map(|c| buffer(device, &format!("fluid.{stem}{c}"), face_len[c] as u64 * 4, STORAGE))
        };
        let stats_groups = groups_2d(cells, super::WG_FLUID, max_dim);
        let nparts = stats_groups[0] * stats_groups[1];
        let maxf = fcount.iter().copied().max().unwrap_or(1);
        let mut un = Uniforms::default();
        for (c, p) in momentum::params(grid, spec).iter().enumerate() {
            un.add(device, format!("momentum{c}"), p);
        }
        un.add(device, "stage".into(), &momentum::StageParams::default());
        un.add(device, "step".into(), &vof::StepParams::default());
        for (a, p) in vof::params(grid, spec.advection.thinc_beta).iter().enumerate() {
            un.add(device, format!("vof{a}"), p);
        }
        for (a, p) in fill::params(grid, None).iter().enumerate() {
            un.add(device, format!("fill.phi{a}"), p);
        }
        if let Some(cs) = spec.smagorinsky {
            for (a, p) in fill::params(grid, Some(spec.air.viscosity)).iter().enumerate() {
                un.add(device, format!("fill.mu{a}"), p);
            }
            un.add(device, "smagorinsky".into(), &smagorinsky::params(grid, spec, cs));
        }
        for (c, row) in fillu::params(grid).iter().enumerate() {
            for (axis, p) in row.iter().enumerate() {
                un.add(device, format!("fillu{c}.{axis}"), p);
            }
        }
        for (c, p) in weights::params(grid).iter().enumerate() {
            un.add(device, format!("weights{c}"), p);
        }
        let div_base = divergence::params(grid);
        let correct_base = correct::params(grid);
        for s in 0..2 {
            un.add(device, format!("divergence{s}"), &div_base);
            for (c, p) in correct_base.iter().enumerate() {
                un.add(device, format!("correct{s}.{c}"), p);
            }
        }
        for (c, p) in speed::params(grid).iter().enumerate() {
            un.add(device, format!("speed{c}"), p);
        }
        un.add(device, "stats".into(), &stats::params(grid, nparts));
        let cell_buf = |name: &str| buffer(device, &format!("fluid.{name}"), padded * 4, STORAGE);
        let compact = |name: &str| buffer(device, &format!("fluid.{name}"), cells * 4, STORAGE);
        FluidBuffers {
            u: per_face("u"),
            ubase: per_face("ubase"),
            pred: per_face("pred"),
            f: per_face("f"),
            phi: cell_buf("phi"),
            rho: cell_buf("rho"),
            mu: cell_buf("mu"),
            alpha_p: buffer(device, "fluid.alpha_p", if particles { padded * 4 } else { 4 }, STORAGE),
            rho_p: buffer(device, "fluid.rho_p", if particles { padded * 4 } else { 4 }, STORAGE),
            rho_fl: buffer(device, "fluid.rho_fl", if particles { padded * 4 } else { 4 }, STORAGE),
            solid: buffer_init(device, "fluid.solid", bytemuck::cast_slice(&grid.solid), STORAGE),
            mask: [0, 1, 2].map(|c| {
                buffer_init(device, &format!("fluid.mask{c}"), bytemuck::cast_slice(&grid.updated_mask(c)), STORAGE)
            }),
            phic: cell_buf("phic"),
            flux: buffer(device, "fluid.flux", maxf * 4, STORAGE),
            bflux: buffer(device, "fluid.bflux", 32, STORAGE),
            w: [0, 1, 2].map(|c| buffer(device, &format!("fluid.w{c}"), fcount[c].max(1) * 4, STORAGE)),
            div: compact("div"),
            guess1: compact("guess1"),
            guess2: compact("guess2"),
            smax: buffer(device, "fluid.smax", 16, STORAGE),
            stats_part: buffer(device, "fluid.stats_part", 2 * nparts as u64 * 4, STORAGE),
            stats_out: buffer(device, "fluid.stats_out", 16, STORAGE),
            staging: buffer(
                device,
                "fluid.stats readback",
                STAGING_BYTES,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            uniforms: un,
            solver: SolverBuffers::new(device, mg, spec.solver.tolerance, spec.solver.max_iterations),
            grid: grid.clone(),
            smagorinsky: spec.smagorinsky.is_some(),
            padded_cells: padded,
            cells,
            faces: fcount,
            face_len,
            stats_groups,
            max_dim,
            div_base,
            correct_base,
        }
    }

    /// The buffer named `name` (see the module doc), or None.
    pub fn get(&self, name: &str) -> Option<&wgpu::Buffer> {
        let comp = |stem: &str| name.strip_prefix(stem).and_then(|k| k.parse::<usize>().ok()).filter(|&k| k < 3);
        let per_face: [(&str, &[wgpu::Buffer; 3]); 6] = [
            ("ubase", &self.ubase),
            ("pred", &self.pred),
            ("mask", &self.mask),
            ("u", &self.u),
            ("f", &self.f),
            ("w", &self.w),
        ];
        for (stem, arr) in per_face {
            if let Some(c) = comp(stem) {
                return Some(&arr[c]);
            }
        }
        Some(match name {
            "phi" => &self.phi,
            "rho" => &self.rho,
            "mu" => &self.mu,
            "alpha_p" => &self.alpha_p,
            "rho_p" => &self.rho_p,
            "rho_fl" => &self.rho_fl,
            "solid" => &self.solid,
            "phic" => &self.phic,
            "flux" => &self.flux,
            "bflux" => &self.bflux,
            "div" => &self.div,
            "guess1" => &self.guess1,
            "guess2" => &self.guess2,
            "smax" => &self.smax,
            "stats_part" => &self.stats_part,
            "stats_out" => &self.stats_out,
            _ => return self.uniforms.0.get(name).or_else(|| self.solver.get(name)),
        })
    }

    /// A lookup for [`crate::gpu::util::Entry::new`]: the WGSL global `g` binds the set's
    /// buffer `map[g]` when `map` lists it, else the buffer named `g`.
    pub fn bind<'a>(&'a self, map: &'a [(&'a str, String)]) -> impl Fn(&str) -> Option<&'a wgpu::Buffer> + 'a {
        move |g: &str| {
            let name = map.iter().find(|(from, _)| *from == g).map(|(_, to)| to.as_str()).unwrap_or(g);
            self.get(name)
        }
    }

    fn uniform(&self, name: &str) -> &wgpu::Buffer {
        &self.uniforms.0[name]
    }

    /// Δt (s) of the next submitted step: the VOF's `step`, τ = Δt / Δt/2 of the two stages'
    /// `divergence{s}` and `correct{s}.{c}`.
    pub fn set_dt(&self, ctx: &GpuContext, dt: f64) {
        let q = &ctx.queue;
        q.write_buffer(self.uniform("step"), 0, bytemuck::bytes_of(&vof::StepParams { dt: dt as f32, _p: [0.0; 3] }));
        for (s, tau) in [dt, 0.5 * dt].into_iter().enumerate() {
            let mut p = self.div_base;
            p.par[1] = tau as f32;
            q.write_buffer(self.uniform(&format!("divergence{s}")), 0, bytemuck::bytes_of(&p));
            for c in 0..3 {
                let mut p = self.correct_base[c];
                p.par[1] = tau as f32;
                q.write_buffer(self.uniform(&format!("correct{s}.{c}")), 0, bytemuck::bytes_of(&p));
            }
        }
    }

    /// The RK combination of the next `momentum.stage`: stage 1 `(dt, 0, 1)` gives
    /// pred = u + Δt F; stage 2 `(dt, ½, ½)` gives ½ ubase + ½(u + Δt F).
    pub fn set_stage(&self, ctx: &GpuContext, dt: f64, sa: f64, sb: f64) {
        let sp = momentum::StageParams { c: [dt as f32, sa as f32, sb as f32, 0.0] };
        ctx.queue.write_buffer(self.uniform("stage"), 0, bytemuck::bytes_of(&sp));
    }

    /// Record copying three padded face fields `from` → `to`.
    pub fn copy_faces(&self, enc: &mut wgpu::CommandEncoder, from: &[wgpu::Buffer; 3], to: &[wgpu::Buffer; 3]) {
        for c in 0..3 {
            enc.copy_buffer_to_buffer(&from[c], 0, &to[c], 0, self.face_len[c] as u64 * 4);
        }
    }
}

impl FluidBuffers {
    /// Every storage buffer of the set and its solver's, by name (checkpoints save them whole;
    /// the uniforms are written from the host before every step that reads them).
    pub fn state_buffers(&self) -> Vec<(String, &wgpu::Buffer)> {
        let mut out = Vec::new();
        let per_face = [
            ("u", &self.u),
            ("ubase", &self.ubase),
            ("pred", &self.pred),
            ("f", &self.f),
            ("mask", &self.mask),
            ("w", &self.w),
        ];
        for (stem, arr) in per_face {
            for (c, b) in arr.iter().enumerate() {
                out.push((format!("{stem}{c}"), b));
            }
        }
        let cells = [
            "phi", "rho", "mu", "alpha_p", "rho_p", "solid", "phic", "flux", "bflux", "div", "guess1", "guess2",
            "smax", "stats_part", "stats_out",
        ];
        for name in cells {
            out.push((name.to_string(), self.get(name).expect("a FluidBuffers name")));
        }
        let s = &self.solver;
        for (name, b) in [
            ("mg_w", &s.w),
            ("mg_diag", &s.diag),
            ("mg_x", &s.x),
            ("mg_b", &s.b),
            ("mg_r", &s.r),
            ("pcg_d", &s.d),
            ("pcg_q", &s.q),
            ("pcg_sol", &s.sol),
            ("pcg_base", &s.base),
            ("pcg_delta", &s.delta),
            ("pcg_partial", &s.partial),
            ("pcg_scal", &s.scal),
        ] {
            out.push((name.to_string(), b));
        }
        out
    }
}
