//! Discrete elements: bodies made of member spheres, contact detection by cell lists and
//! Verlet neighbour lists, contact laws, integration, and the per-sphere energy accounts.
//!
//! | file | role |
//! |---|---|
//! | `types` | shared host ↔ shader layout (Pod structs, constants) |
//! | `setup` | initial device-layout state and contact grid from a scene |
//! | `law`, `walls` | contact laws and sphere–wall geometry (CPU reference) |
//! | `lanes` | four linear-law pair contacts per SSE register, the bits of the scalar CPU code |
//! | `restitution` | Hertz dashpot coefficient from restitution (dimensionless impact, f64) |
//! | `cpu` | the CPU reference backend (std threads, deterministic for any thread count) |
//! | `gpu` | the wgpu backend: one kernel struct per `shaders/dem/*.wgsl` file |
//! | `energy` | energies of a snapshot, in f64 |
//! | `entry` | a due feed body enters only onto a free spot (the test both backends run) |
//! | `flow` | gravel inserted, removed and through passage planes (exact, from per-body counters) |
//! | `clump` | union mass properties, templates, free rigid rotation |
//! | `grading` | grading curves and the size sampler |
//! | `wear` | concrete fracture ratios, plucked spheres, broken bonds, abraded volume |

pub mod clump;
pub mod cpu;
pub mod energy;
pub mod entry;
pub mod flow;
pub mod gpu;
pub mod grading;
pub mod lanes;
pub mod law;
pub mod order;
pub mod restitution;
pub mod setup;
pub mod types;
pub mod walls;
pub mod wear;
