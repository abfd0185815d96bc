//! Criterion benchmarks of the pure core: `cargo bench -p turbine_bench --bench study`.
//!
//! They live in their own package, which `scripts/test` leaves out (`--exclude turbine_bench`),
//! because criterion as a dev-dependency of a tested package turns on features of serde and
//! zerocopy that the plain binaries do not have: the node binaries the integration tests run
//! would then be a second build of rustdds, ros2-client and everything above them. This
//! library is empty on purpose: cargo needs one target besides the benches.
