//! DEM validation benchmarks (see the module docs of [`crate::validate`]).

use super::Benchmark;

/// The DEM benchmarks, in table order.
pub fn benchmarks() -> Vec<Benchmark> {
    Vec::new()
}
