//! Host side of `shaders/fluid/mg.wgsl` ([`MgKernel`]): the multigrid V-cycle preconditioner
//! (red-black Gauss–Seidel smoothing, residual, restriction, prolongation) and, per level, the
//! diagonal and the coarse level's face weights; the twin of [`crate::fluid::mg::Multigrid`]
//! with the same loops in the same order of passes. Every level's pipelines bind the solver's
//! buffers ([`SolverBuffers`]: `mg_w`, `mg_diag`, `mg_x`, `mg_b`, `mg_r` of all levels at their
//! offsets, `pcg_scal`) with that level's uniform `level{k}`.

use super::buffers::SolverBuffers;
use super::groups;
use crate::error::Result;
use crate::gpu::util::Entry;

/// `mg.wgsl` entry points of one level (the coarsest has no transfer passes).
pub struct MgLevel {
    pub coarse_weights: Option<Entry>,
    pub diagonal: Entry,
    pub zero: Entry,
    pub smooth_red: Entry,
    pub smooth_black: Entry,
    pub residual: Option<Entry>,
    pub restrict: Option<Entry>,
    pub prolong: Option<Entry>,
}

/// The pipelines of `mg.wgsl` for every level of one hierarchy.
pub struct MgKernel {
    pub levels: Vec<MgLevel>,
    /// Per level: cells, coarse cells, coarse faces (dispatch sizes).
    sizes: Vec<[u64; 3]>,
    nu: u32,
    coarse_sweeps: u32,
    max_dim: u32,
}

impl MgKernel {
    pub fn new(device: &wgpu::Device, s: &SolverBuffers) -> Result<MgKernel> {
        let m = crate::shaders::compile(device, "fluid/mg.wgsl")?;
        let nl = s.levels.len();
        let mut levels = Vec::new();
        for k in 0..nl {
            let look = |name: &str| s.get(&SolverBuffers::global(name, k));
            let e = |name: &str| Entry::new(device, &m, name, &look);
            let last = k + 1 == nl;
            levels.push(MgLevel {
                coarse_weights: if last { None } else { Some(e("coarse_weights")?) },
                diagonal: e("diagonal")?,
                zero: e("zero")?,
                smooth_red: e("smooth_red")?,
                smooth_black: e("smooth_black")?,
                residual: if last { None } else { Some(e("residual")?) },
                restrict: if last { None } else { Some(e("restrict_residual")?) },
                prolong: if last { None } else { Some(e("prolong")?) },
            });
        }
        Ok(MgKernel { levels, sizes: s.levels.clone(), nu: s.nu, coarse_sweeps: s.coarse_sweeps, max_dim: s.max_dim })
    }

    fn g(&self, n: u64) -> [u32; 3] {
        groups(n, self.max_dim)
    }

    /// Record every level's diagonal and the coarse levels' weights from the level-0 weights
    /// already in place.
    pub fn dispatch_levels(&self, pass: &mut wgpu::ComputePass<'_>) {
        for (l, sz) in self.levels.iter().zip(&self.sizes) {
            l.diagonal.dispatch(pass, self.g(sz[0]));
            if let Some(cw) = &l.coarse_weights {
                cw.dispatch(pass, self.g(sz[2]));
            }
        }
    }

    /// Record one V-cycle from level `k` (z = M⁻¹ r at level 0).
    pub fn vcycle(&self, pass: &mut wgpu::ComputePass<'_>, k: usize) {
        let l = &self.levels[k];
        let g = self.g(self.sizes[k][0]);
        l.zero.dispatch(pass, g);
        if k + 1 == self.levels.len() {
            for _ in 0..self.coarse_sweeps {
                l.smooth_red.dispatch(pass, g);
                l.smooth_black.dispatch(pass, g);
            }
            for _ in 0..self.coarse_sweeps {
                l.smooth_black.dispatch(pass, g);
                l.smooth_red.dispatch(pass, g);
            }
            return;
        }
        for _ in 0..self.nu {
            l.smooth_red.dispatch(pass, g);
            l.smooth_black.dispatch(pass, g);
        }
        if let (Some(res), Some(rs)) = (&l.residual, &l.restrict) {
            res.dispatch(pass, g);
            rs.dispatch(pass, self.g(self.sizes[k][1]));
        }
        self.vcycle(pass, k + 1);
        if let Some(p) = &l.prolong {
            p.dispatch(pass, g);
        }
        for _ in 0..self.nu {
            l.smooth_black.dispatch(pass, g);
            l.smooth_red.dispatch(pass, g);
        }
    }
}
