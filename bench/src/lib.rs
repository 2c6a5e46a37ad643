//! Measuring lsmdp, every figure a command anyone can rerun: one plan's cost
//! (`solver_bench`), plan times and memory across worlds and levels
//! (`scaling`), round trips over the bus and the bridge (`bus_bench`), the
//! shared solver under load (`loadtest`, its reports and mix files in
//! `loadtest_report`, its client in bin `lsmdp-loadclient`), runs killed at
//! random moments against play's record (`soak`), and what a benchmark reads
//! of the machine (`measure`).

pub mod bus_bench;
pub mod loadtest;
pub mod loadtest_report;
pub mod measure;
pub mod scaling;
pub mod soak;
pub mod solver_bench;
