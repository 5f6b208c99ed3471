//! [`GpuCoupled`]: the whole coupled step on the GPU (docs/COUPLING.md), the twin of
//! [`crate::coupling::CpuCoupled`], passes in the CPU's order:
//! 0. host: the DEM's `bodies` (their speeds; not the whole snapshot) and the fluid's max speeds
//!    read back after its last step → [`crate::coupling::time_step`] (the CPU's rule) → Δt, n_sub.
//! 1–2. [`GpuCoupled::record_before_fluid`]: `owner` and the fluid's ρ kept, fraction, padded
//!    copy, `alpha_pad`, `rho_pad` copied into the fluid's `alpha_p`, `rho_p` (one submit); the
//!    fluid's properties of the new fractions, prepare, reduce, switch_momentum, exchange,
//!    impose (a second; docs/COUPLING.md, momentum).
//! 2b–3. [`GpuFluid::step_coupled`]: projection of the imposed field, VOF, flow with the
//!    mixture properties.
//! 4. [`GpuCoupling::record_after_fluid`]: reduce and `hydro_force` into the DEM's `body_ext`.
//! 5. `advance(n_sub)` of the GPU DEM with that load (no host round trip for the load).
//!
//! At t = 0 the water is displaced (φ ← min(φ, 1 − α_p), [`GpuFluid::displace_water`]) with the
//! GPU's α_p.

use crate::backend::{Backend, ExternalForces, Snapshot};
use crate::coupling::case::{self, CouplingSpec};
use crate::coupling::gpu::{FluidRefs, FractionPass, GpuCoupling};
use crate::coupling::CoupledStats;
use crate::dem::gpu::GpuBackend;
use crate::dem::types::{Body, ForceTorque};
use crate::error::{Error, Result};
use crate::fluid::gpu::GpuFluid;
use crate::gpu::{util, GpuContext};
use crate::scene::Scene;

/// The coupled water + DEM simulation on the GPU.
pub struct GpuCoupled {
    pub ctx: GpuContext,
    /// The water (its `t` is the coupled time; `host` is the mirror for frames).
    pub fluid: GpuFluid,
    /// The DEM bodies.
    pub dem: GpuBackend,
    /// The coupling kernels and buffers, bound to `dem` and `fluid`.
    pub coupling: GpuCoupling,
    scene: Scene,
    spec: CouplingSpec,
    steps: u64,
    last: CoupledStats,
}

impl GpuCoupled {
    /// A coupled run of `scene` on `ctx`'s device (needs `fluid` and `coupling`; the checks of
    /// [`case::check_scene`] apply). The water is displaced by the bodies at t = 0.
    pub fn new(ctx: GpuContext, scene: &Scene) -> Result<GpuCoupled> {
        let spec = scene.coupling.clone().ok_or_else(|| {
            Error::case(&scene.source, "coupling", "a coupled run needs a `coupling` section (and `fluid`)")
        })?;
        let fspec = scene.fluid.as_ref().ok_or_else(|| {
            Error::case(&scene.source, "fluid", "a coupled run needs a `fluid` section (the water grid)")
        })?;
        case::check_scene(scene)?;
        crate::fluid::gpu::check_supported(fspec, &scene.source)?;
        let fluid = GpuFluid::new_coupled(&ctx, fspec)?;
        let dem = GpuBackend::new(&ctx, scene)?;
        let b = &fluid.buffers;
        let refs = FluidRefs { u: [&b.u[0], &b.u[1], &b.u[2]], rho: &b.rho, phi: &b.phi, solid: &b.solid };
        let coupling = GpuCoupling::new(&ctx.device, &dem.buffers, &fluid.host.grid, scene, spec.subsamples, refs)?;
        let mut c =
            GpuCoupled { ctx, fluid, dem, coupling, scene: scene.clone(), spec, steps: 0, last: Default::default() };
        c.record(|c, pass| {
            for which in [FractionPass::Fraction, FractionPass::Pad] {
                c.coupling.fraction.dispatch(pass, which);
            }
        });
        let alpha = c.read_f32(&c.coupling.buffers.alpha_pad, c.fluid.buffers.padded_cells as usize)?;
        c.fluid.displace_water(&c.ctx, &alpha)?;
        Ok(c)
    }

    /// One compute pass recorded by `f`, then the particle cells copied into the fluid's, submitted.
    fn record(&self, f: impl FnOnce(&Self, &mut wgpu::ComputePass<'_>)) {
        self.record_after(|_, _| {}, f)
    }

    /// [`GpuCoupled::record`] with `pre` recorded into the encoder before the pass.
    fn record_after(
        &self,
        pre: impl FnOnce(&Self, &mut wgpu::CommandEncoder),
        f: impl FnOnce(&Self, &mut wgpu::ComputePass<'_>),
    ) {
        let mut enc =
            self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("coupled") });
        pre(self, &mut enc);
        {
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("coupled"), timestamp_writes: None });
            f(self, &mut pass);
        }
        let (cb, fb) = (&self.coupling.buffers, &self.fluid.buffers);
        let bytes = fb.padded_cells * 4;
        enc.copy_buffer_to_buffer(&cb.alpha_pad, 0, &fb.alpha_p, 0, bytes);
        enc.copy_buffer_to_buffer(&cb.rho_pad, 0, &fb.rho_p, 0, bytes);
        self.ctx.queue.submit([enc.finish()]);
    }

    fn read_f32(&self, buf: &wgpu::Buffer, n: usize) -> Result<Vec<f64>> {
        Ok(util::read_pod::<f32>(&self.ctx.device, &self.ctx.queue, buf, n)?.into_iter().map(f64::from).collect())
    }

    /// Coupled time, s.
    pub fn time(&self) -> f64 {
        self.fluid.t
    }
    /// Coupled steps done.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The last step's statistics (`fluid.vof_clamp` is not measured on the GPU: 0; `hydro` is
    /// empty: [`GpuCoupled::hydro_loads`] reads the loads back).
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
    /// DEM state (bodies, spheres, accounts).
    pub fn snapshot(&mut self) -> Result<Snapshot> {
        self.dem.snapshot()
    }
    /// Water volume Σ φ h³ (m³) read back after the last step (at t = 0: after the displacement).
    pub fn water_volume(&self) -> f64 {
        self.fluid.volume
    }
    /// The hydrodynamic loads (F_h, T_h) the last step held, per body, read back from the DEM's
    /// `body_ext` (the step itself does not read them: its `stats().hydro` is empty).
    pub fn hydro_loads(&self) -> Result<Vec<ForceTorque>> {
        let nb = self.scene.bodies.len();
        util::read_pod::<ForceTorque>(&self.ctx.device, &self.ctx.queue, &self.dem.buffers.body_ext, nb)
    }

    /// Work of the hydrodynamic loads on each body since t = 0, J.
    pub fn hydro_work(&mut self) -> Result<Vec<f64>> {
        self.dem.external_work()
    }
    /// Download the fluid's fields into its host mirror (`fluid.host`) for frames.
    pub fn download(&mut self) -> Result<()> {
        self.fluid.download(&self.ctx)
    }

    /// One coupled step (module doc, steps 0–5).
    pub fn step(&mut self) -> Result<&CoupledStats> {
        let (dt, n_sub, speed) = self.set_time_step()?;
        self.record_before_fluid();
        let fst = self.fluid_step(dt, speed)?;
        self.record(|c, pass| c.coupling.record_after_fluid(pass));
        self.dem.advance(n_sub)?;
        self.steps += 1;
        self.last = CoupledStats { dt, n_sub, fluid: fst, hydro: Vec::new() };
        Ok(&self.last)
    }

    /// Steps 1–2 (Δt set): keep `owner` and the fluid's ρ, `fraction` and the padded copy into
    /// the fluid's particle cells (one submit); `prepare` and the refill of the φ hole (with
    /// φ's ghost fill; a free surface only), the fluid's properties of the new fractions,
    /// `reduce`, `switch_momentum`, `exchange`, `impose` (a second).
    pub fn record_before_fluid(&self) {
        self.fraction();
        self.record_motion(false);
    }

    /// Step 0: Δt, n_sub and the face speeds of [`crate::coupling::time_step`], Δt set in the
    /// coupling's uniform. `time_step` needs the bodies' speeds only: the bodies are read
    /// back, not the whole DEM state (the DEM checks its own status in `advance`).
    fn set_time_step(&mut self) -> Result<(f64, u64, [f64; 3])> {
        let nb = self.scene.bodies.len();
        let bodies = util::read_pod::<Body>(&self.ctx.device, &self.ctx.queue, &self.dem.buffers.bodies, nb)?;
        let snap = Snapshot { bodies, ..Default::default() };
        let step = crate::coupling::time_step(&self.scene, &self.fluid.host, self.fluid.max_speed, self.fluid.t, &snap);
        self.coupling.buffers.set_dt(&self.ctx.queue, step.0);
        Ok(step)
    }

    /// Step 2 (one submit): `prepare` and the refill of the φ hole (with φ's ghost fill; a free
    /// surface only), the fluid's properties of the new fractions, then `impose` of the
    /// momentum-keeping motions (moments, `switch_momentum`, `exchange`) or, `held`, of the
    /// bodies' DEM motion.
    fn record_motion(&self, held: bool) {
        self.record(|c, pass| {
            c.coupling.record_prepare(pass);
            if c.coupling.refills() {
                c.fluid.record_fill_phi(pass);
            }
            c.fluid.record_refresh_properties(pass);
            if held {
                c.coupling.record_impose_held(pass);
            } else {
                c.coupling.record_impose(pass);
            }
        });
    }

    /// Step 1 alone: keep `owner` and the fluid's ρ, `fraction` from the DEM state and the
    /// padded copy into the fluid's particle cells (one submit).
    pub fn fraction(&self) {
        self.record_after(|c, enc| c.coupling.record_keep(enc), |c, pass| c.coupling.record_fraction(pass));
    }

    /// One step of the water with every body held at its DEM motion, over the fractions the
    /// last [`GpuCoupled::fraction`] left: `prepare`, the refill (a free surface only), the
    /// fluid's properties, `impose` of that motion, the fluid step and, with fluid parts,
    /// their update. No moments, exchange, loads or DEM sub-steps: the GPU twin of
    /// [`crate::coupling::CpuCoupled::fluid_step`] with the bodies' own motions, the drive of
    /// [`crate::validate::coupled::held_array_drag`]. Returns Δt (s).
    pub fn held_step(&mut self) -> Result<f64> {
        let (dt, _, speed) = self.set_time_step()?;
        self.record_motion(true);
        self.fluid_step(dt, speed)?;
        self.record(|c, pass| c.coupling.record_advance_parts(pass));
        self.steps += 1;
        Ok(dt)
    }

    /// Steps 2b–3 (after [`GpuCoupled::record_before_fluid`]): [`GpuFluid::step_coupled`] with
    /// the refill of the φ hole between its VOF and its properties (a free surface only).
    pub fn fluid_step(&mut self, dt: f64, speed: [f64; 3]) -> Result<crate::fluid::cpu::StepStats> {
        let coupling = &self.coupling;
        let refill = |pass: &mut wgpu::ComputePass<'_>| coupling.record_refill(pass);
        let after_vof: Option<&dyn Fn(&mut wgpu::ComputePass<'_>)> = if coupling.refills() { Some(&refill) } else { None };
        self.fluid.step_coupled(&self.ctx, dt, speed, after_vof)
    }

    /// Step until the fluid's end time or `t_end` (s), whichever is earlier.
    pub fn run_to(&mut self, t_end: f64) -> Result<()> {
        let end = t_end.min(self.fluid.host.spec.time.end);
        while self.time() < end - 1e-12 * end.abs().max(1.0) {
            self.step()?;
        }
        Ok(())
    }
}

/// Checkpoints ([`crate::checkpoint`]): the water, the DEM, the coupling's storage buffers (with the
/// exchange's `body_x`, `owner_old`, `alpha_old`, `rho_p_old`, `cell_sw`)
/// whole and the step count (its uniform gets Δt before every step).
impl GpuCoupled {
    pub fn save_state(&self, e: &mut crate::checkpoint::Enc) -> Result<()> {
        e.tag("coupled.gpu");
        e.u64(self.steps);
        self.fluid.save_state(&self.ctx, e)?;
        self.dem.save_state(e)?;
        crate::checkpoint::save_buffers(e, &self.ctx.device, &self.ctx.queue, &self.coupling_buffers())
    }
    pub fn load_state(&mut self, d: &mut crate::checkpoint::Dec) -> Result<()> {
        d.tag("coupled.gpu")?;
        self.steps = d.u64()?;
        self.fluid.load_state(&self.ctx, d)?;
        self.dem.load_state(d)?;
        crate::checkpoint::load_buffers(d, &self.ctx.queue, &self.coupling_buffers())?;
        util::wait(&self.ctx.device)
    }
    fn coupling_buffers(&self) -> Vec<(&'static str, &wgpu::Buffer)> {
        let b = &self.coupling.buffers;
        ["alpha_p", "owner", "rho_p", "alpha_pad", "rho_pad", "body_c", "body_x", "owner_old", "alpha_old", "rho_p_old", "cell_sw", "face_mask", "u_part"]
            .into_iter()
            .map(|n| (n, b.get(n).expect("a CouplingBuffers name")))
            .collect()
    }
}
