//! Seeing a run: a record drawn as frames, an animated GIF or PNGs
//! (`frame`, `animation`, over `canvas` and its `font`), the web viewer that
//! replays a record or follows a live run (`viewer`, fed from the bus by
//! `live`), records as MCAP for Foxglove and the `mcap` tools
//! (`mcap_record`), a live run's topics echoed or timed (`topic`), and a
//! record played onto a bus as if live (`playback`). Everything here only
//! reads: records, or the bus as a subscriber; a playback publishes only
//! what a record already holds.

pub mod animation;
pub mod canvas;
pub mod font;
pub mod frame;
#[cfg(feature = "bus")]
pub mod live;
pub mod mcap_record;
#[cfg(feature = "bus")]
pub mod playback;
pub mod recording;
#[cfg(feature = "bus")]
pub mod topic;
#[cfg(feature = "viewer")]
pub mod viewer;

pub use recording::Recording;
