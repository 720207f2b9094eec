//! Criterion benchmarks of `usv-dyn`, in `benches/` (`cargo bench -p usv-bench --bench engine`,
//! `--bench plant`; figures in BENCHMARKS.md). A crate of their own so that criterion and its
//! dependencies are not built by `cargo test`, which builds every dev-dependency of the crate it
//! tests. This library is empty.
