//! The `"fluid": {...}` block of a case file: [`FluidSpec`], parsed with serde
//! (`deny_unknown_fields`) and checked by [`FluidSpec::validate`], whose errors name the field
//! as `fluid.<path>`. All quantities SI. A `Scene` can carry `Option<FluidSpec>` as is.
//!
//! ```json
//! "fluid": {
//!   "cells": [160, 1, 48], "cell_size": 0.0017859375,
//!   "boundaries": { "x_min": {"kind": "no_slip"}, "x_max": {"kind": "no_slip"},
//!                   "y_min": {"kind": "periodic"}, "y_max": {"kind": "periodic"},
//!                   "z_min": {"kind": "no_slip"}, "z_max": {"kind": "free_slip"} },
//!   "water_boxes": [ { "min": [0, 0, 0], "max": [0.05715, 1, 0.1143] } ],
//!   "time": { "end": 0.2 }
//! }
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::grid::Side;
use crate::error::{Error, Result};

/// Density and dynamic viscosity of one phase.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Phase {
    /// kg/m³.
    pub density: f64,
    /// Dynamic viscosity, Pa s.
    pub viscosity: f64,
}

fn water() -> Phase {
    Phase { density: 1000.0, viscosity: 1.0e-3 }
}
fn air() -> Phase {
    Phase { density: 1.2, viscosity: 1.8e-5 }
}
fn gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}
fn cfl() -> f64 {
    0.5
}
fn tolerance() -> f64 {
    1e-6
}
fn max_iterations() -> u32 {
    500
}
fn check_every() -> u32 {
    4
}
fn smoothing() -> u32 {
    2
}
fn viscous_tolerance() -> f64 {
    1e-10
}
fn beta() -> f64 {
    3.5
}
fn yes() -> bool {
    true
}

/// The six sides of the box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boundaries {
    pub x_min: Side,
    pub x_max: Side,
    pub y_min: Side,
    pub y_max: Side,
    pub z_min: Side,
    pub z_max: Side,
}

impl Boundaries {
    /// `[axis][low, high]`.
    pub fn sides(&self) -> [[Side; 2]; 3] {
        [[self.x_min, self.x_max], [self.y_min, self.y_max], [self.z_min, self.z_max]]
    }
    /// Closed box of walls of one kind.
    pub fn all(side: Side) -> Boundaries {
        Boundaries { x_min: side, x_max: side, y_min: side, y_max: side, z_min: side, z_max: side }
    }
}

/// An axis-aligned box, m (clipped to the grid).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxRegion {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// Time step rule and end time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Simulated time, s.
    pub end: f64,
    /// Fixed time step, s. Default: none (Δt from `cfl`, viscosity and gravity each step).
    #[serde(default)]
    pub dt: Option<f64>,
    /// Courant number bound, (0, 0.5]. Default 0.5 (the VOF sweep's bound).
    #[serde(default = "cfl")]
    pub cfl: f64,
    /// Largest step, s. Default: none.
    #[serde(default)]
    pub max_dt: Option<f64>,
}

/// Pressure solver (MG-preconditioned CG).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// Relative residual ‖b − Ap‖/‖b‖ to reach. Default 1e-6.
    #[serde(default = "tolerance")]
    pub tolerance: f64,
    /// Iteration cap per solve (not converging is reported, not fatal). Default 500.
    #[serde(default = "max_iterations")]
    pub max_iterations: u32,
    /// GPU: iterations between residual checks (one small readback per check). Default 4.
    #[serde(default = "check_every")]
    pub check_every: u32,
    /// Gauss-Seidel sweeps before and after each coarse correction. Default 2.
    #[serde(default = "smoothing")]
    pub smoothing: u32,
    /// Time integration of the viscous term: `"explicit"` (default; Δt ≤ 0.9 h²/(2dν)) or
    /// `"implicit"` (backward Euler per RK stage, solved by Jacobi-PCG per velocity component;
    /// no viscous Δt limit: for low-Reynolds flows such as the ten Cate settling sphere, where
    /// the explicit limit is 20–50× below the advective one). CPU path only so far.
    #[serde(default)]
    pub viscous: ViscousScheme,
    /// Relative residual of the implicit viscous solve ‖b − Aδ‖/‖b‖. Default 1e-10.
    #[serde(default = "viscous_tolerance")]
    pub viscous_tolerance: f64,
}

/// How the viscous term is stepped ([`SolverSpec::viscous`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ViscousScheme {
    /// In the explicit RK stages (the default; bounds Δt by the viscous limit).
    #[default]
    Explicit,
    /// Backward Euler within each RK stage (no viscous Δt limit).
    Implicit,
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            tolerance: tolerance(),
            max_iterations: max_iterations(),
            check_every: check_every(),
            smoothing: smoothing(),
            viscous: ViscousScheme::Explicit,
            viscous_tolerance: viscous_tolerance(),
        }
    }
}

/// Slope limiter of the MUSCL momentum advection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Limiter {
    /// van Leer's harmonic limiter (default).
    VanLeer,
    /// minmod (most diffusive).
    Minmod,
    /// Unlimited central slope (Fromm): second order everywhere, not TVD.
    None,
}

/// Advection options.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdvectionSpec {
    /// Default `van_leer`.
    #[serde(default = "limiter")]
    pub limiter: Limiter,
    /// THINC interface steepness β (dimensionless). Default 3.5.
    #[serde(default = "beta")]
    pub thinc_beta: f64,
}

fn limiter() -> Limiter {
    Limiter::VanLeer
}

impl Default for AdvectionSpec {
    fn default() -> Self {
        AdvectionSpec { limiter: limiter(), thinc_beta: beta() }
    }
}

/// What a water run writes (the driver's water stepper, `crate::sim::water`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidOutput {
    /// Interval between frames, s. Default: none (first and last frame only). The state at the
    /// end time is always written as the last frame, whatever the interval.
    #[serde(default)]
    pub every: Option<f64>,
    /// VTK image data frames `fluid_NNNNN.vti` (velocity, pressure, φ). Default true.
    #[serde(default = "yes")]
    pub vti: bool,
    /// Water-surface elevation per column `surface_NNNNN.csv`. Default true.
    #[serde(default = "yes")]
    pub surface: bool,
}

impl Default for FluidOutput {
    fn default() -> Self {
        FluidOutput { every: None, vti: true, surface: true }
    }
}

/// The fluid part of a case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Cells per axis [nx, ny, nz] (each ≥ 1). A 1-cell axis with periodic sides makes a 2-D case.
    pub cells: [usize; 3],
    /// Cell edge h, m (cubic cells).
    pub cell_size: f64,
    /// Lower corner of the grid, m. Default [0, 0, 0].
    #[serde(default)]
    pub origin: [f64; 3],
    /// Default density 1000 kg/m³, viscosity 1.0e-3 Pa s.
    #[serde(default = "water")]
    pub water: Phase,
    /// Default density 1.2 kg/m³, viscosity 1.8e-5 Pa s.
    #[serde(default = "air")]
    pub air: Phase,
    /// m/s². Default [0, 0, −9.81].
    #[serde(default = "gravity")]
    pub gravity: [f64; 3],
    pub boundaries: Boundaries,
    /// Water at t = 0 (union of boxes; partial cells get their covered fraction). Default none.
    #[serde(default)]
    pub water_boxes: Vec<BoxRegion>,
    /// Static solids (union of boxes; α_s = covered fraction). Default none.
    #[serde(default)]
    pub solids: Vec<BoxRegion>,
    /// Uniform velocity at t = 0, m/s. Default 0.
    #[serde(default)]
    pub initial_velocity: [f64; 3],
    pub time: TimeSpec,
    #[serde(default)]
    pub solver: SolverSpec,
    #[serde(default)]
    pub advection: AdvectionSpec,
    /// Smagorinsky constant C_s (ν_t = (C_s h)² |S|). Default: none (no LES).
    #[serde(default)]
    pub smagorinsky: Option<f64>,
    #[serde(default)]
    pub output: FluidOutput,
}

impl FluidSpec {
    /// Whether the two phases differ (density or viscosity): only then does φ mark a free
    /// surface. With an air as dense and viscous as the water (the closed-box tests) φ changes
    /// no property and neither backend advects it (`CpuFluid::advect_vof`, the GPU step builds
    /// no VOF kernel), so the φ ≈ 0 a coupled case sets in its bodies at t = 0 stays where they
    /// were released: it is not air.
    pub fn free_surface(&self) -> bool {
        self.air != self.water
    }

    /// A closed box of no-slip walls of `cells` × `cell_size`, run to `end` s, defaults elsewhere.
    pub fn new(cells: [usize; 3], cell_size: f64, boundaries: Boundaries, end: f64) -> FluidSpec {
        FluidSpec {
            cells,
            cell_size,
            origin: [0.0; 3],
            water: water(),
            air: air(),
            gravity: gravity(),
            boundaries,
            water_boxes: Vec::new(),
            solids: Vec::new(),
            initial_velocity: [0.0; 3],
            time: TimeSpec { end, dt: None, cfl: cfl(), max_dt: None },
            solver: SolverSpec::default(),
            advection: AdvectionSpec::default(),
            smagorinsky: None,
            output: FluidOutput::default(),
        }
    }

    /// Parse a `"fluid"` JSON value (for tests and tools; the case loader uses serde directly).
    pub fn from_json(file: &Path, text: &str) -> Result<FluidSpec> {
        let spec: FluidSpec = serde_json::from_str(text)
            .map_err(|e| Error::case(file, "fluid", format!("{e}")))?;
        spec.validate(file)?;
        Ok(spec)
    }

    /// Axes that carry flow (not a one-cell periodic axis), at least 1.
    pub fn active_axes(&self) -> usize {
        let sides = self.boundaries.sides();
        (0..3).filter(|&a| !(self.cells[a] == 1 && sides[a][0] == Side::Periodic)).count().max(1)
    }

    /// The adaptive Δt rule (s) for face speeds `speed` = max |u_c| per component (m/s):
    /// min(cfl·h/Σ_c s_c with inflow and lid velocities included, f_ν h²/(2 d ν_max) with Smagorinsky's
    /// ν_t bound (explicit viscosity only), √(cfl·h/|g|), `max_dt`); f_ν = 0.9, 0.75 with an
    /// outflow side. With none of them binding (still fluid, no gravity): `max_dt`, else h/(1 m/s).
    pub fn adaptive_dt(&self, speed: [f64; 3]) -> f64 {
        let dt = self.limits_dt(speed);
        if dt.is_finite() {
            dt
        } else {
            self.time.max_dt.unwrap_or(self.cell_size)
        }
    }

    /// The limits of [`FluidSpec::adaptive_dt`] without its fallback (∞ when none binds).
    fn limits_dt(&self, speed: [f64; 3]) -> f64 {
        let ts = &self.time;
        let h = self.cell_size;
        let sides = self.boundaries.sides();
        let mut dt = f64::INFINITY;
        // inflow boundary faces are not updated faces but carry their velocity into the first
        // cells (and the VOF sweep): without them the first step from rest ran at Courant > 1
        let mut sp = speed;
        // so do moving lids (their tangential speed enters the first cells through the ghosts)
        for side in sides.iter().flatten() {
            let v = match *side {
                Side::Inflow { velocity, depth } if depth > 0.0 => velocity,
                Side::Moving { velocity } => velocity,
                _ => continue,
            };
            for c in 0..3 {
                sp[c] = sp[c].max(v[c].abs());
            }
        }
        let s: f64 = sp.iter().sum();
        if s > 0.0 {
            dt = dt.min(ts.cfl * h / s);
        }
        let (w, a) = (self.water, self.air);
        let mut nu = (w.viscosity / w.density).max(a.viscosity / a.density);
        if let Some(cs) = self.smagorinsky {
            // |S| ≤ Σ|u|/h scale: ν_t ≤ (C_s h)² · 2 Σ max|u| / h
            nu += (cs * h).powi(2) * 2.0 * s / h;
        }
        if nu > 0.0 && self.solver.viscous == ViscousScheme::Explicit {
            // next to an outflow side 0.9 of the interior bound grows a 2h-mode in x near the
            // outlet (tests/fluid_open.rs Poiseuille, Re_h = 0.5); 0.8 was stable, 0.75 is used
            let outflow = sides.iter().flatten().any(|s| *s == Side::Outflow);
            let fv = if outflow { 0.75 } else { 0.9 };
            dt = dt.min(fv * h * h / (2.0 * self.active_axes() as f64 * nu));
        }
        let g = self.gravity.iter().map(|x| x * x).sum::<f64>().sqrt();
        if g > 0.0 {
            dt = dt.min((ts.cfl * h / g).sqrt());
        }
        if let Some(m) = ts.max_dt {
            dt = dt.min(m);
        }
        dt
    }

    /// The largest fixed `time.dt` (s) the limits known before the run allow: the CFL rule with
    /// the initial, inflow and lid speeds and the explicit-viscosity bound (no gravity or
    /// `max_dt` term; the run stops later if the flow passes Courant 1).
    pub fn start_dt_limit(&self) -> f64 {
        let mut free = self.clone();
        free.gravity = [0.0; 3];
        free.time.max_dt = None;
        free.time.dt = None;
        // no limit at all (fluid at rest, implicit or no viscosity): any fixed Δt may start
        free.limits_dt(self.initial_velocity.map(f64::abs))
    }

    /// Check every field; errors name `fluid.<path>` and what is expected.
    pub fn validate(&self, file: &Path) -> Result<()> {
        let err = |p: &str, m: String| Err(Error::case(file, format!("fluid.{p}"), m));
        let fin = |x: f64| x.is_finite();
        for (a, &n) in self.cells.iter().enumerate() {
            if n == 0 {
                return err(&format!("cells[{a}]"), "must be at least 1".into());
            }
        }
        let total = self.cells.iter().try_fold(1usize, |acc, &n| acc.checked_mul(n));
        if total.is_none_or(|t| t > 1 << 28) {
            return err("cells", format!("{:?} is more than 2^28 cells", self.cells));
        }
        if !(self.cell_size > 0.0 && fin(self.cell_size)) {
            return err("cell_size", format!("must be a positive length in m, got {}", self.cell_size));
        }
        if !self.origin.iter().all(|&x| fin(x)) {
            return err("origin", "must be finite".into());
        }
        for (name, ph) in [("water", self.water), ("air", self.air)] {
            if !(ph.density > 0.0 && fin(ph.density)) {
                return err(&format!("{name}.density"), format!("must be > 0 kg/m³, got {}", ph.density));
            }
            if !(ph.viscosity >= 0.0 && fin(ph.viscosity)) {
                return err(&format!("{name}.viscosity"), format!("must be ≥ 0 Pa s, got {}", ph.viscosity));
            }
        }
        if !self.gravity.iter().all(|&x| fin(x)) {
            return err("gravity", "must be finite".into());
        }
        let names = [["x_min", "x_max"], ["y_min", "y_max"], ["z_min", "z_max"]];
        let sides = self.boundaries.sides();
        for a in 0..3 {
            let (lo, hi) = (sides[a][0], sides[a][1]);
            if (lo == Side::Periodic) != (hi == Side::Periodic) {
                let which = if lo == Side::Periodic { names[a][1] } else { names[a][0] };
                return err(
                    &format!("boundaries.{which}"),
                    format!("periodic must be set on both {} and {}", names[a][0], names[a][1]),
                );
            }
            for s in 0..2 {
                let p = format!("boundaries.{}", names[a][s]);
                match sides[a][s] {
                    Side::Moving { velocity } if !velocity.iter().all(|&x| fin(x)) => {
                        return err(&format!("{p}.velocity"), "must be finite".into());
                    }
                    Side::Inflow { velocity, depth } => {
                        if a == 2 {
                            return err(&p, "inflow is only allowed on x or y sides".into());
                        }
                        if !velocity.iter().all(|&x| fin(x)) {
                            return err(&format!("{p}.velocity"), "must be finite".into());
                        }
                        let inward = if s == 0 { velocity[a] } else { -velocity[a] };
                        if inward < 0.0 {
                            return err(&format!("{p}.velocity"), "must point into the domain".into());
                        }
                        if !(depth >= 0.0 && fin(depth)) {
                            return err(&format!("{p}.depth"), format!("must be ≥ 0 m, got {depth}"));
                        }
                        let top = self.cells[2] as f64 * self.cell_size;
                        if depth > top {
                            return err(
                                &format!("{p}.depth"),
                                format!(
                                    "{depth} m reaches above the domain (its height is {top} m): the inflow \
                                     must lie inside the domain; lower the depth or add cells along z"
                                ),
                            );
                        }
                        if depth > 0.0 && depth <= 0.5 * self.cell_size {
                            return err(
                                &format!("{p}.depth"),
                                format!(
                                    "{depth} m wets no face (faces are wet when their centre, from h/2 = {} m \
                                     up, is below the depth): use at least one cell, or 0 for a dry inflow",
                                    0.5 * self.cell_size
                                ),
                            );
                        }
                    }
                    _ => {}
                }
            }
        }
        for (list, name) in [(&self.water_boxes, "water_boxes"), (&self.solids, "solids")] {
            for (i, b) in list.iter().enumerate() {
                for a in 0..3 {
                    if !(fin(b.min[a]) && fin(b.max[a])) || b.min[a] >= b.max[a] {
                        return err(&format!("{name}[{i}]"), format!("needs min < max on every axis, got {:?}", b));
                    }
                }
                let hi = [0, 1, 2].map(|a| self.origin[a] + self.cells[a] as f64 * self.cell_size);
                if (0..3).any(|a| b.max[a] <= self.origin[a] || b.min[a] >= hi[a]) {
                    return err(
                        &format!("{name}[{i}]"),
                        format!(
                            "{:?}..{:?} lies outside the domain {:?}..{:?} m: move it inside (units are m)",
                            b.min, b.max, self.origin, hi
                        ),
                    );
                }
            }
        }
        if !self.initial_velocity.iter().all(|&x| fin(x)) {
            return err("initial_velocity", "must be finite".into());
        }
        let t = &self.time;
        if !(t.end > 0.0 && fin(t.end)) {
            return err("time.end", format!("must be > 0 s, got {}", t.end));
        }
        if let Some(dt) = t.dt {
            if !(dt > 0.0 && fin(dt)) {
                return err("time.dt", format!("must be > 0 s, got {dt}"));
            }
            let lim = self.start_dt_limit();
            if dt > lim * (1.0 + 1e-9) {
                return err(
                    "time.dt",
                    format!(
                        "{dt} s is above the stable step {lim:.4e} s (CFL {} with the initial, inflow and lid \
                         speeds, and the viscous limit unless solver.viscous is implicit): use time.dt ≤ {lim:.4e} s or remove it for the \
                         adaptive rule",
                        t.cfl
                    ),
                );
            }
        }
        if !(t.cfl > 0.0 && t.cfl <= 0.5) {
            return err("time.cfl", format!("must be in (0, 0.5], got {}", t.cfl));
        }
        if let Some(m) = t.max_dt {
            if !(m > 0.0 && fin(m)) {
                return err("time.max_dt", format!("must be > 0 s, got {m}"));
            }
        }
        let s = &self.solver;
        if !(s.tolerance > 0.0 && s.tolerance < 1.0) {
            return err("solver.tolerance", format!("must be in (0, 1), got {}", s.tolerance));
        }
        if s.max_iterations == 0 {
            return err("solver.max_iterations", "must be ≥ 1".into());
        }
        if s.check_every == 0 {
            return err("solver.check_every", "must be ≥ 1".into());
        }
        if s.smoothing == 0 || s.smoothing > 16 {
            return err("solver.smoothing", format!("must be in 1..=16, got {}", s.smoothing));
        }
        if !(s.viscous_tolerance > 0.0 && s.viscous_tolerance < 1.0) {
            return err(
                "solver.viscous_tolerance",
                format!("must be in (0, 1), got {} (default 1e-10)", s.viscous_tolerance),
            );
        }
        let b = self.advection.thinc_beta;
        if !(b > 0.0 && b <= 20.0) {
            return err("advection.thinc_beta", format!("must be in (0, 20], got {b}"));
        }
        if let Some(c) = self.smagorinsky {
            if !(0.0..=1.0).contains(&c) {
                return err("smagorinsky", format!("must be in [0, 1], got {c}"));
            }
        }
        if let Some(e) = self.output.every {
            if !(e > 0.0 && fin(e)) {
                return err("output.every", format!("must be > 0 s, got {e}"));
            }
        }
        Ok(())
    }
}
