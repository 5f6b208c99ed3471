//! `summary.json`: what a run did, written at the end (status "ok") or when it stops on an
//! error (status "failed", with the error's message). Pretty-printed JSON, SI units in the key
//! names.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};

#[derive(Clone, Debug, Serialize)]
pub struct CaseInfo {
    pub name: String,
    /// The case file as given.
    pub path: String,
}

/// Energies at the last step reached, J.
#[derive(Clone, Debug, Default, Serialize)]
pub struct EnergySummary {
    pub kinetic: f64,
    pub potential: f64,
    pub elastic: f64,
    pub dissipated: f64,
    pub contact_work: f64,
    pub walls: f64,
    /// E_total(0) = kinetic + potential + elastic + dissipated at step 0.
    pub initial_total: f64,
    /// E_total(t) − E_total(0).
    pub balance_error: f64,
    /// balance_error / energy scale (`dem::energy::energy_scale` at step 0).
    pub balance_relative: f64,
    /// The energy scale, J.
    pub scale: f64,
    /// Work of the external loads on the bodies since t = 0, J: in a coupled run the
    /// hydrodynamic force and torque (`backend::ExternalForces::external_work`). When present,
    /// `balance_error` = E_total(t) − E_total(0) − external_work. Absent in DEM-only runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub external_work: Option<f64>,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct Counts {
    pub spheres: u64,
    pub bodies: u64,
    pub walls: u64,
    /// Contacts (sphere–sphere once, plus sphere–wall) at the last step reached.
    pub contacts_final: u64,
    /// Largest contact total seen at an output step.
    pub contacts_max: u64,
    /// Largest contact count of one sphere seen (backend's running maximum).
    pub contacts_max_per_sphere: u32,
    pub rebuilds: u64,
    /// Largest neighbour-list length of one sphere seen.
    pub max_neighbors: u32,
    pub series_rows: u64,
    pub frames: u64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct TimeStepSummary {
    pub dt_s: f64,
    pub auto: bool,
    pub contact_time_min_s: f64,
    pub dt_stable_s: f64,
    pub steps_per_contact: f64,
}

/// Which physical parts a run steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Parts {
    pub dem: bool,
    pub fluid: bool,
}

/// summary.json: the driver's header, the same for every kind of run (`crate::sim`), then one
/// section per part: the DEM's keys at the top level (`dem`, flattened: they were there before
/// the water joined) and the water's under `"water"`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub case: CaseInfo,
    /// "cpu" or "gpu".
    pub backend: String,
    pub adapter: String,
    /// "ok", "failed" or "interrupted" (a signal stopped it after a whole step: a checkpoint
    /// was written, `cdema run --resume` continues it).
    pub status: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Step named by a blow-up or capacity error (when failed with one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed_at_step: Option<u64>,
    pub parts: Parts,
    /// Steps completed (the last state the driver looked at).
    pub steps: u64,
    /// Steps the run was asked for (DEM runs always, water runs with `--steps`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps_requested: Option<u64>,
    /// Simulated time of that state, s.
    pub sim_time_s: f64,
    /// Wall time of the whole run (set-up of the outputs, steps, outputs), s.
    pub wall_time_s: f64,
    pub steps_per_s: f64,
    /// Rows written to the series file(s) and frames written (one count for every part's
    /// frames: a frame stop writes each part's frame).
    pub series_rows: u64,
    pub frames: u64,
    /// The last checkpoint written (runs that stopped early: "interrupted" or "failed"; absent
    /// otherwise or when none was written).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<String>,
    /// The DEM part (DEM and coupled runs).
    #[serde(flatten)]
    pub dem: Option<DemSummary>,
    /// The water part (water and coupled runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub water: Option<WaterSummary>,
    /// The coupling of the two (coupled runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupling: Option<CouplingSummary>,
}

/// The DEM's part of summary.json (its keys sit at the top level).
#[derive(Clone, Debug, Serialize)]
pub struct DemSummary {
    /// The DEM time step, s.
    pub dt_s: f64,
    pub sphere_steps_per_s: f64,
    pub energy_j: EnergySummary,
    pub counts: Counts,
    /// Backend wall time per pass, s.
    pub timings_s: BTreeMap<String, f64>,
    /// Gravel flow (feeds, outflows, passage volumes also × β); only for scenes that count it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gravel: Option<crate::dem::flow::Flow>,
    /// Concrete wear (abraded volume Σ γ_f V + plucked, Σ ΔE_nm, broken bonds, plucked
    /// spheres); only for scenes with concrete.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub abrasion: Option<AbrasionSummary>,
    /// The paper's Fig. 7 at the last stop: depth / (β × volume through `passages[0]`) along
    /// the centre line (`output::abrasion_rate`); only for scenes with concrete and a passage.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub abrasion_rate: Option<crate::output::abrasion_rate::RateSummary>,
    pub time_step: TimeStepSummary,
}

/// The `water` section of summary.json.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct WaterSummary {
    /// Cells per axis and cell edge, m.
    pub cells: [usize; 3],
    pub cell_size_m: f64,
    /// The end time the run was asked for, s (absent when it ran a number of steps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end_time_s: Option<f64>,
    /// Cells × steps per wall-clock second (the run's wall time).
    pub cell_steps_per_s: f64,
    pub volume_m3: WaterVolume,
    pub pressure_solver: PressureSolverSummary,
    /// Largest max |∇·u| after a step, 1/s.
    pub max_divergence_1_s: f64,
    /// Largest CFL number Δt Σ_c max|u_c| / h of a step (speeds at the step's start).
    pub max_cfl: f64,
}

/// The `coupling` section of summary.json (coupled runs: water and DEM bodies in one step,
/// `coupling::CpuCoupled`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CouplingSummary {
    /// Coupled steps done (each one fluid step of Δt = n_sub · dt_DEM).
    pub steps: u64,
    /// DEM sub-steps per coupled step: total, mean, smallest and largest n_sub.
    pub dem_substeps: SubstepSummary,
    /// Coupled step Δt, s: smallest and largest (0 before the first step).
    pub dt_min_s: f64,
    pub dt_max_s: f64,
    /// Work of the hydrodynamic force and torque on all bodies since t = 0, J (the DEM's
    /// external-work account; in the DEM energy balance).
    pub hydro_work_j: f64,
    /// Water volume Σ φ h³ after the bodies displaced it at t = 0 and at the last state, m³.
    pub water_volume_m3: WaterVolume,
    /// Bodies the water sees (active at the last state) and all bodies of the case.
    pub bodies_active: u64,
    pub bodies: u64,
    /// Sub-points per cell edge of the solid fraction (`coupling.subsamples`).
    pub subsamples: u32,
    /// Smallest sphere diameter over the cell edge, d_min / h (below 1 only with
    /// `coupling.allow_coarse_cells`).
    pub cells_per_diameter_min: f64,
    /// Largest body speed |U| seen at an output stop, m/s.
    pub max_body_speed_m_s: f64,
    /// Water through the grid's sides against the water stored (open grids: inflow and
    /// outflow sides; a closed grid has inflow and outflow 0 and the residual is the change of
    /// the stored volume), both backends.
    pub water_balance: WaterBalance,
}

/// Water volume balance of an open grid since t = 0, m³: what the VOF moved in and out through
/// the sides, the change of the stored volume Σ φ h³, and the residual in − out − stored (the
/// divergence correction and clamps of the VOF, ≈ 0 for a projected field); `relative` =
/// |residual| / max(in, out, stored volume at t = 0).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct WaterBalance {
    pub inflow_m3: f64,
    pub outflow_m3: f64,
    pub stored_change_m3: f64,
    pub residual_m3: f64,
    pub relative: f64,
}

impl WaterBalance {
    /// The balance from the boundary totals `inflow`, `outflow` and the stored volume at t = 0
    /// (`start`) and now (`now`), m³.
    pub fn new(inflow: f64, outflow: f64, start: f64, now: f64) -> WaterBalance {
        let stored = now - start;
        let residual = inflow - outflow - stored;
        let scale = inflow.max(outflow).max(start);
        WaterBalance {
            inflow_m3: inflow,
            outflow_m3: outflow,
            stored_change_m3: stored,
            residual_m3: residual,
            relative: if scale > 0.0 { residual.abs() / scale } else { 0.0 },
        }
    }
}

/// DEM sub-steps of the coupled steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SubstepSummary {
    pub total: u64,
    pub mean: f64,
    pub min: u64,
    pub max: u64,
}

/// Water volume at the start and at the last state, m³, and |end − start| / start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct WaterVolume {
    pub start: f64,
    pub end: f64,
    pub relative_error: f64,
}

/// The pressure solves (two per step): mean and largest PCG iteration count, largest final
/// relative residual, solves that stopped at `solver.max_iterations`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PressureSolverSummary {
    pub mean_iterations: f64,
    pub max_iterations: u32,
    pub max_residual: f64,
    pub unconverged_solves: u64,
}

/// The `abrasion` section of summary.json.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct AbrasionSummary {
    pub volume_m3: f64,
    /// Largest cell depth of the map and the area-weighted mean depth over the area the
    /// concrete covers (= abraded volume / that area), m; depth = abraded volume per lattice
    /// column area (MODEL.md §2, `output::abrasion`).
    pub max_depth_m: f64,
    pub mean_depth_m: f64,
    pub energy_j: f64,
    pub bonds_broken: u64,
    pub spheres_plucked: u64,
}

/// Write `summary` as pretty JSON to `path`.
pub fn write(path: &Path, summary: &Summary) -> Result<()> {
    let mut text = serde_json::to_string_pretty(summary)
        .map_err(|e| Error::Other(format!("summary.json: {e}")))?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}
