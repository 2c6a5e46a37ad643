//! The bus: every message type, service name and quality-of-service setting of
//! the lsmdp processes, and one `open_*` function per service, so two
//! processes can never disagree on how a service is opened.
//!
//! Hot-path payloads are fixed-size `#[repr(C)]` types with an explicit
//! `#[type_name]`; a batch of solve requests travels as a slice of them. Every
//! run uses its own prefix ([`Bus::join`]), so parallel runs never meet.
//! [`SCHEMA_VERSION`] travels in every [`Hello`]: a process built from another
//! schema is refused by name and version.

// The ZeroCopySend derive implements an unsafe marker trait.
#![allow(unsafe_code)]

pub mod endpoint;
pub mod frame;
pub mod introspect;
pub mod messages;
pub mod names;
pub mod offer;
pub mod process;
mod qos;
mod services;
mod shm;

pub use messages::*;
pub use qos::Qos;
pub use services::*;
pub use shm::run_files;
