//! # Coupling of water and DEM bodies (APM rigid projection, docs/COUPLING.md)
//!
//! | module | role |
//! |---|---|
//! | [`fraction`] | α_p, owner body and ρ_p per water cell from the spheres |
//! | [`refill`] | the bodies' φ hole refilled with the water it hides (a free surface only) |
//! | [`rigid`] | impose the bodies' rigid motion on the faces, reduce the field's momenta, the hydrodynamic load, the momentum a change of the fractions makes, the DEM's free kicks |
//! | [`gpu`] | the wgpu twins of the above, one kernel struct per `shaders/coupling/*.wgsl` |
//! | [`case`] | the `coupling` section of a case ([`CouplingSpec`]) and the checks of a coupled scene |
//! | [`memory`] | host bytes of the coupling state and the coupled step's own GPU buffers (`cdema check`, `run`'s gates) |
//!
//! ## One coupled step ([`CpuCoupled::step`]; passes in order, buffers read → written)
//! 0. `time_step` (r fluid `u`, DEM `bodies`): the fluid's stable Δt for the face speeds and
//!    the body speeds |U_c| + |ω| r_max, n_sub = max(1, ⌊Δt_f / dt_DEM⌋) (≤ the DEM steps left
//!    to the end time), Δt = n_sub dt_DEM.
//! 1. `fraction` (r DEM `spheres`, `bodies`, `wear` → w `alpha`, `owner`, `rho_p`, and the list
//!    of faces with body weights, [`rigid::BodyFaces`], in scan order) at tⁿ;
//!    the fluid's particle cells (padded α_p, ρ_p) from it.
//!    1b. `refill` (free surface only; r `owner`, `alpha`, the static `solid`; rw fluid `phi`,
//!    ghosts): per body the water hidden in its cells into the air of its cut cells and their
//!    neighbours, none within 2 cells of real air ([`refill::refill`]).
//! 2. `exchange` (r the last step's `alpha`, `owner` and fluid `rho`, the new ones after
//!    [`crate::fluid::cpu::CpuFluid::refresh_properties`], `u`, DEM `bodies`, the last step's
//!    free velocities → per-body motions; docs/COUPLING.md, momentum): the rigid motion holding
//!    the field's momentum at the new fractions, less what the change of the fractions made
//!    (booked on the updated faces and the open sides' boundary faces, [`rigid::switch_face`];
//!    less what crossed the open sides, [`rigid::crossed_momentum`]), plus the DEM's contact
//!    change. `impose` of those motions (r the face list → rw fluid
//!    `u`, ghosts), then `project_velocity` (properties and weights from φⁿ, α_p; MG-PCG into
//!    `p1`; rw `u`): the imposed field made solenoidal
//!    ([`crate::fluid::cpu::CpuFluid::project_velocity`]).
//! 3. the fluid step with Δt: `vof.advect` with that field (r `u`, rw `phi`: the bodies carry
//!    their φ ≈ 0 with them; [`crate::fluid::cpu::CpuFluid::advect_vof`]), 3b. `refill` again
//!    (the VOF moved the hole), then [`crate::fluid::cpu::CpuFluid::step_flow`] (properties with α_p, ρ_p, weights, RK2
//!    predictor with the advective term × ρ_fl,f/ρ_f + projections) → u*.
//! 4. `reduce` (r `u`, `rho`, the face list → per-body moments) and `hydro_force`
//!    (→ per-body (F_h, T_h)); `remember`: the DEM velocity that load alone gives in the DEM's
//!    f32 kicks ([`rigid::free_velocity`]) and ω̃, for the next `exchange`.
//! 5. `dem_substeps`: `set_external(F_h, T_h)` and n_sub DEM steps (contacts, bonds, walls).
//! 6. energy: the DEM books the work of (F_h, T_h) per body ([`crate::backend::ExternalForces`]).

pub mod case;
pub mod fraction;
pub mod gpu;
pub mod memory;
pub mod refill;
pub mod rigid;

pub use case::CouplingSpec;

use crate::backend::{Backend, ExternalForces, Snapshot};
use crate::dem::cpu::{fracture_ratio, CpuBackend};
use crate::dem::types::{ForceTorque, BODY_ACTIVE};
use crate::error::{Error, Result};
use crate::fluid::cpu::{ParticleCells, StepStats};
use crate::fluid::CpuFluid;
use crate::scene::Scene;
use fraction::{Fraction, SolidSphere};
use rigid::{BodyMoments, RigidMotion};

/// What one coupled step did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CoupledStats {
    /// Fluid step Δt = n_sub dt_DEM, s.
    pub dt: f64,
    /// DEM sub-steps in it.
    pub n_sub: u64,
    /// The fluid step's statistics.
    pub fluid: StepStats,
    /// Hydrodynamic load held over the sub-steps, per body (empty on the GPU, which does not
    /// read it back every step: `GpuCoupled::hydro_loads`).
    pub hydro: Vec<ForceTorque>,
}

/// The coupled water + DEM simulation on the CPU reference path.
pub struct CpuCoupled {
    /// The water (its `t` is the coupled time).
    pub fluid: CpuFluid,
    /// The DEM bodies.
    pub dem: CpuBackend,
    scene: Scene,
    spec: CouplingSpec,
    frac: Fraction,
    /// The faces with body weights of `frac` (what `impose` and `reduce` visit).
    faces: rigid::BodyFaces,
    /// Body densities M / V, kg/m³.
    density: Vec<f64>,
    /// Per body after the last step: the DEM velocity its hydrodynamic load alone gives
    /// ([`rigid::free_velocity`]) and the field's ω̃ (`None` before the first step).
    free: Option<Vec<([f32; 3], [f64; 3])>>,
    steps: u64,
    last: CoupledStats,
    /// `coupling.partial_faces = "fluid_part"`: each listed face's fluid part u_f is state.
    fluid_part: bool,
    /// Per body and axis, its excess mass over water beyond the grid's open sides at this
    /// step's and at the last step's fractions ([`rigid::outside_excess`]), kg.
    outside: Vec<[f64; 3]>,
    outside_last: Vec<[f64; 3]>,
    /// The fluid part of every face of `faces` (list order; fluid part only): mapped onto a new
    /// list in `fraction`, advanced after the fluid step.
    uf: Vec<f64>,
}

impl CpuCoupled {
    /// A coupled run of `scene` (needs `fluid` and `coupling`; the case checks of
    /// [`case::check_scene`] apply), `threads` CPU threads for both parts (0: all cores).
    /// The water is displaced by the bodies at t = 0 (φ ← min(φ, 1 − α_p)).
    pub fn new(scene: &Scene, threads: usize) -> Result<CpuCoupled> {
        let spec = scene.coupling.clone().ok_or_else(|| {
            Error::case(&scene.source, "coupling", "a coupled run needs a `coupling` section (and `fluid`)")
        })?;
        let fspec = scene.fluid.as_ref().ok_or_else(|| {
            Error::case(&scene.source, "fluid", "a coupled run needs a `fluid` section (the water grid)")
        })?;
        case::check_scene(scene)?;
        let mut fluid = CpuFluid::new(fspec)?;
        let dem = CpuBackend::new(scene, threads)?;
        fluid.set_threads(dem.threads());
        let density = scene.bodies.iter().map(|b| if b.volume > 0.0 { b.mass / b.volume } else { 0.0 }).collect();
        let fluid_part = spec.partial_faces == case::PartialFaces::FluidPart;
        let mut c = CpuCoupled {
            fluid,
            dem,
            scene: scene.clone(),
            spec,
            frac: Fraction::default(),
            faces: rigid::BodyFaces::default(),
            density,
            free: None,
            steps: 0,
            last: CoupledStats::default(),
            fluid_part,
            uf: Vec::new(),
            outside: Vec::new(),
            outside_last: Vec::new(),
        };
        let snap = c.dem.snapshot()?;
        c.fraction(&snap);
        if let Some(p) = c.fluid.particles().cloned() {
            c.fluid.displace_water(&p);
        }
        Ok(c)
    }

    /// Coupled time, s.
    pub fn time(&self) -> f64 {
        self.fluid.t
    }
    /// Coupled steps done.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The last step's statistics.
    pub fn stats(&self) -> &CoupledStats {
        &self.last
    }
    /// The scene it runs.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// The coupling parameters.
    pub fn spec(&self) -> &CouplingSpec {
        &self.spec
    }
    /// α_p, owner, ρ_p of the last `fraction` pass.
    pub fn fraction_cells(&self) -> &Fraction {
        &self.frac
    }
    /// DEM state (bodies, spheres, accounts).
    pub fn snapshot(&mut self) -> Result<Snapshot> {
        self.dem.snapshot()
    }
    /// Water volume Σ φ h³ (m³): what the VOF conserves (the bodies carry φ ≈ 0 inside).
    pub fn water_volume(&self) -> f64 {
        self.fluid.water_volume()
    }

    /// One coupled step (module doc, steps 0–6).
    pub fn step(&mut self) -> Result<&CoupledStats> {
        let snap = self.dem.snapshot()?;
        let (dt, n_sub, speed) = self.time_step(&snap);
        let old = self.keep();
        self.fraction(&snap);
        self.refill();
        let motions = self.exchange(&snap, &old);
        let fst = self.fluid_step(&motions, dt, speed)?;
        let moments = self.reduce(&motions);
        let mut hydro = rigid::hydro_force(&snap.bodies, &moments, dt, self.scene.gravity);
        rigid::drop_unloaded(&self.scene, &mut hydro);
        self.remember(&snap, &moments, &hydro, n_sub);
        self.dem_substeps(&hydro, n_sub)?;
        self.steps += 1;
        self.last = CoupledStats { dt, n_sub, fluid: fst, hydro };
        Ok(&self.last)
    }

    /// Step until the fluid's end time or `t_end` (s), whichever is earlier.
    pub fn run_to(&mut self, t_end: f64) -> Result<()> {
        let end = t_end.min(self.fluid.spec.time.end);
        while self.time() < end - 1e-12 * end.abs().max(1.0) {
            self.step()?;
        }
        Ok(())
    }

    /// Step 0: (Δt, n_sub, face speeds with the bodies') — see the module doc.
    pub fn time_step(&self, snap: &Snapshot) -> (f64, u64, [f64; 3]) {
        time_step(&self.scene, &self.fluid, self.fluid.max_speed(), self.fluid.t, snap)
    }

    /// Step 1: α_p, owner, ρ_p from the DEM state; the fluid's particle cells.
    pub fn fraction(&mut self, snap: &Snapshot) {
        let spheres = self.water_spheres(snap);
        self.frac = fraction::fraction_threads(
            &self.fluid.grid,
            &spheres,
            &self.density,
            self.spec.subsamples,
            self.fluid.threads(),
        );
        let prev = std::mem::replace(&mut self.faces, rigid::BodyFaces::new(&self.fluid, &self.frac, self.fluid.threads()));
        if self.fluid_part {
            self.uf = rigid::map_fluid_part(&self.fluid, &prev, &self.uf, &self.faces);
        }
        let cells = ParticleCells::from_compact(&self.fluid.grid, &self.frac.alpha, &self.frac.rho_p);
        self.fluid.set_particles(Some(cells));
        let out = rigid::outside_excess(&self.fluid.grid, &snap.bodies, &snap.spheres, self.fluid.spec.water.density);
        self.outside_last = std::mem::replace(&mut self.outside, out);
    }

    /// The spheres as the water sees them: active bodies only; a concrete sphere with radius
    /// (1 − γ_f) r.
    pub fn water_spheres(&self, snap: &Snapshot) -> Vec<SolidSphere> {
        let cp = self.dem.concrete_params();
        let concrete = self.scene.concrete.is_some();
        snap.spheres
            .iter()
            .enumerate()
            .filter(|(_, s)| s.ids[2] != 0)
            .map(|(i, s)| {
                let mut r = s.pos_r[3] as f64;
                if concrete && s.ids[1] == cp.material {
                    if let Some(w) = snap.wear.get(i) {
                        r *= 1.0 - fracture_ratio(&cp, w) as f64;
                    }
                }
                SolidSphere { centre: s.position(), radius: r, body: s.ids[0] }
            })
            .collect()
    }

    /// Step 2a, the motions `impose` writes (docs/COUPLING.md, momentum): per body the rigid
    /// motion with the momenta the field holds on the body's faces at the NEW fractions (`frac`,
    /// weights of the new mixture densities), less the momentum the change of the fractions
    /// from `old` made (the bodies' excess mass over water relabelled) ([`rigid::switch_momentum`])
    /// and less what that booked for mass that crossed the grid's open sides
    /// ([`rigid::crossed_momentum`]), plus the velocity change the DEM's contacts gave in the
    /// last sub-steps (the DEM velocity less [`rigid::free_velocity`]; ω: the DEM's less the
    /// field's ω̃). `impose` then changes the
    /// field momentum by the contacts' share only. Before the first step, and for a body
    /// without faces now, the DEM's motion.
    pub fn exchange(&mut self, snap: &Snapshot, old: &Fraction) -> Vec<RigidMotion> {
        let mut motions: Vec<RigidMotion> = snap.bodies.iter().map(RigidMotion::of).collect();
        let Some(free) = self.free.take() else { return motions };
        self.fluid.refresh_properties();
        let mut moments = self.reduce(&motions);
        let switched = rigid::switch_momentum(&self.fluid, &self.frac, old, motions.len());
        for (b, ((m, mo), (body, &(v_free, w_field)))) in
            motions.iter_mut().zip(moments.iter_mut()).zip(snap.bodies.iter().zip(&free)).enumerate()
        {
            // an unloaded (concrete) body gets no load, so it keeps the DEM's motion
            if body.members[2] != BODY_ACTIVE || rigid::is_unloaded(&self.scene, b) {
                continue;
            }
            let last = self.outside_last.get(b).copied().unwrap_or_default();
            let now = self.outside.get(b).copied().unwrap_or_default();
            let crossed = rigid::crossed_momentum(last, now, v_free);
            for ((r, s), x) in mo.rhs[..3].iter_mut().zip(&switched[b]).zip(crossed) {
                *r -= s;
                *r -= x;
            }
            let Some((u, w)) = rigid::rigid_velocity(mo) else { continue };
            for c in 0..3 {
                m.velocity[c] = u[c] + (body.vel[c] as f64 - v_free[c] as f64);
                m.omega[c] = w[c] + (body.omega[c] as f64 - w_field[c]);
            }
        }
        motions
    }

    /// Before step 1: the last step's fractions, for [`CpuCoupled::exchange`].
    pub fn keep(&mut self) -> Fraction {
        std::mem::take(&mut self.frac)
    }

    /// After step 4: per body the DEM velocity the load `hydro` alone gives over `n_sub` steps
    /// from `snap` and the field's ω̃ of `moments` (the next step's [`CpuCoupled::exchange`]
    /// takes the contacts' change from them).
    pub fn remember(&mut self, snap: &Snapshot, moments: &[BodyMoments], hydro: &[ForceTorque], n_sub: u64) {
        let (dt, g) = (self.scene.time.dt as f32, self.scene.gravity.map(|x| x as f32));
        let free = snap
            .bodies
            .iter()
            .zip(moments.iter().zip(hydro))
            .map(|(b, (m, f))| {
                let w = rigid::rigid_velocity(m).map_or([0, 1, 2].map(|k| b.omega[k] as f64), |x| x.1);
                (rigid::free_velocity(b, f, dt, g, n_sub), w)
            })
            .collect();
        self.free = Some(free);
    }

    /// Step 2: the bodies' rigid motion into the faces they cover.
    pub fn impose(&mut self, motions: &[RigidMotion]) {
        rigid::impose(&mut self.fluid, &self.faces, motions);
    }

    /// Steps 2–3: `impose` the motions, project the imposed field, move φ with it, then the
    /// flow part of the fluid step (Δt `dt` s, `speed` the face speeds Δt was chosen from).
    /// With fluid parts (`coupling.partial_faces = "fluid_part"`) `impose` writes
    /// Σ a_b V_b + (1 − A) u_f and the parts advance after the flow ([`rigid::advance_fluid_part`]).
    /// The refill of the bodies' φ hole runs between the VOF and the flow ([`CpuCoupled::refill`]).
    pub fn fluid_step(&mut self, motions: &[RigidMotion], dt: f64, speed: [f64; 3]) -> Result<StepStats> {
        let imposed = if self.fluid_part {
            Some(rigid::impose_parts(&mut self.fluid, &self.faces, motions, &self.uf))
        } else {
            self.impose(motions);
            None
        };
        self.fluid.project_velocity(dt);
        let clamp = self.fluid.advect_vof(dt);
        self.refill();
        let st = self.fluid.step_flow(dt, speed, clamp)?;
        if let Some(imposed) = imposed {
            let w = &self.fluid.spec.water;
            let h = self.fluid.grid.h;
            let skin = rigid::SkinFriction { k: self.spec.skin_friction, nu: w.viscosity / w.density, h, dt };
            rigid::advance_fluid_part(&self.fluid, &self.frac, &self.faces, motions.len(), &imposed, &mut self.uf, skin);
        }
        Ok(st)
    }

    /// `du` (m/s) added to the fluid part of every listed face of component `c`, what a
    /// uniform body force that adds `du` to every face value does to the water in the partly
    /// covered faces (nothing without fluid parts). The GPU keeps a part as its excess over
    /// the face value, which such a change carries along.
    pub fn shift_fluid_parts(&mut self, c: usize, du: f64) {
        for (f, uf) in self.faces.0.iter().zip(self.uf.iter_mut()) {
            if f.c == c {
                *uf += du;
            }
        }
    }

    /// Steps 1b and 3b: the refill of the bodies' φ hole against this step's fractions
    /// ([`refill::refill`]; nothing without a free surface), after `fraction` (the bodies
    /// moved) and after the VOF (φ moved), so that every properties pass of the step sees
    /// the water in the bodies' non-solid part.
    pub fn refill(&mut self) -> refill::RefillStats {
        refill::refill(&mut self.fluid, &self.frac, self.scene.bodies.len())
    }

    /// Step 4a: the field's momenta per body after the fluid step.
    pub fn reduce(&self, motions: &[RigidMotion]) -> Vec<BodyMoments> {
        if self.fluid_part {
            return rigid::reduce_parts(&self.fluid, &self.faces, motions, &self.uf);
        }
        rigid::reduce(&self.fluid, &self.faces, motions)
    }

    /// Step 5: the load held over `n_sub` DEM steps.
    pub fn dem_substeps(&mut self, hydro: &[ForceTorque], n_sub: u64) -> Result<()> {
        self.dem.set_external(hydro)?;
        self.dem.advance(n_sub)
    }

    /// Work of the hydrodynamic loads on each body since t = 0, J.
    pub fn hydro_work(&mut self) -> Result<Vec<f64>> {
        self.dem.external_work()
    }
}

/// Step 0 of both backends: the fluid's stable Δt (the rule of `fluid`, a [`CpuFluid`] or the
/// GPU's host mirror) for its max face speeds `fluid_speed` (m/s) raised to the active bodies'
/// |U_c| + |ω| r_reach, n_sub = max(1, ⌊Δt_f / dt_DEM⌋) at most the DEM steps left from `t` (s)
/// to the fluid's end time; returns (n_sub dt_DEM, n_sub, the raised speeds).
pub fn time_step(
    scene: &Scene,
    fluid: &CpuFluid,
    fluid_speed: [f64; 3],
    t: f64,
    snap: &Snapshot,
) -> (f64, u64, [f64; 3]) {
    let mut speed = fluid_speed;
    for (b, init) in snap.bodies.iter().zip(&scene.bodies) {
        if b.members[2] != BODY_ACTIVE {
            continue;
        }
        let reach = (init.first_sphere..init.first_sphere + init.sphere_count)
            .map(|s| {
                let o = scene.spheres[s].offset;
                (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt() + scene.spheres[s].radius
            })
            .fold(0.0, f64::max);
        let w = (0..3).map(|k| (b.omega[k] as f64).powi(2)).sum::<f64>().sqrt();
        for (c, sp) in speed.iter_mut().enumerate() {
            *sp = sp.max((b.vel[c] as f64).abs() + w * reach);
        }
    }
    let dt_dem = scene.time.dt;
    let dt_f = fluid.stable_dt_for(speed);
    let mut n = ((dt_f / dt_dem).floor() as u64).max(1);
    let left = fluid.spec.time.end - t;
    if left > 0.0 {
        n = n.min(((left / dt_dem).ceil() as u64).max(1));
    }
    (n as f64 * dt_dem, n, speed)
}

/// Checkpoints ([`crate::checkpoint`]): the water, the DEM (with the held hydrodynamic load),
/// the step count, and what the next step's `exchange` reads of the last one: the last
/// fractions (α_p, owner, ρ_p), the bodies' excess mass beyond the grid's open sides (`outside`) and
/// the per-body free velocities and field ω̃ (`free`).
impl CpuCoupled {
    pub fn save_state(&self, e: &mut crate::checkpoint::Enc) {
        e.tag("coupled.cpu");
        e.u64(self.steps);
        self.fluid.save_state(e);
        self.dem.save_state(e);
        e.tag("coupled.cpu.exchange");
        e.f64s(&self.frac.alpha);
        e.pods(&self.frac.owner);
        e.f64s(&self.frac.rho_p);
        e.pods(&self.outside);
        e.bool(self.free.is_some());
        if let Some(free) = &self.free {
            let v: Vec<[f32; 3]> = free.iter().map(|x| x.0).collect();
            let w: Vec<[f64; 3]> = free.iter().map(|x| x.1).collect();
            e.pods(&v);
            e.pods(&w);
        }
        e.tag("coupled.cpu.fluid_part");
        e.f64s(&self.uf);
    }
    pub fn load_state(&mut self, d: &mut crate::checkpoint::Dec) -> Result<()> {
        d.tag("coupled.cpu")?;
        self.steps = d.u64()?;
        self.fluid.load_state(d)?;
        self.dem.load_state(d)?;
        d.tag("coupled.cpu.exchange")?;
        self.frac = Fraction { alpha: d.f64s()?, owner: d.pods()?, rho_p: d.f64s()? };
        self.outside = d.pods()?;
        self.faces = rigid::BodyFaces::new(&self.fluid, &self.frac, self.fluid.threads());
        self.free = if d.bool()? {
            let v: Vec<[f32; 3]> = d.pods()?;
            let w: Vec<[f64; 3]> = d.pods()?;
            if v.len() != w.len() {
                return Err(d.corrupt("coupled.cpu.exchange: free velocity and ω̃ counts differ"));
            }
            Some(v.into_iter().zip(w).collect())
        } else {
            None
        };
        d.tag("coupled.cpu.fluid_part")?;
        self.uf = d.f64s()?;
        if self.fluid_part && self.uf.len() != self.faces.0.len() {
            return Err(d.corrupt("coupled.cpu.fluid_part: fluid parts and partial faces counts differ"));
        }
        Ok(())
    }
}
