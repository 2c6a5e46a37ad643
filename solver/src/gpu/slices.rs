//! Tables larger than one binding: the valid positions cut into [`Slice`]s,
//! each binding its range of every table and a window of the dense `U` that
//! holds all its states' successors.

use crate::bellman::Model;

/// A run of valid positions whose every binding fits the binding limit: the
/// tables indexed by position are bound from `start`, and the dense `U` from
/// `u_base`, low enough to hold every successor of the run's states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Slice {
    pub start: u32,
    pub len: u32,
    pub u_base: u32,
    pub u_len: u32,
}

/// Why a layout's tables cannot be cut into slices the adapter can bind: the
/// wgpu backend refuses the layout with this line.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub(super) enum SliceError {
    /// Even one state's window of `U` is larger than a binding.
    #[error(
        "U's window of ±{reach} states needs {need_kib} KiB bindings; this adapter binds at most {binding_kib} KiB"
    )]
    Window {
        /// How far a successor's index may lie from its state's.
        reach: u64,
        /// The binding the window needs.
        need_kib: u64,
        /// The largest binding the adapter allows.
        binding_kib: u64,
    },
    /// No whole granule of positions fits a binding.
    #[error("this adapter's {binding_kib} KiB bindings cannot hold a slice of the world's tables")]
    Slice {
        /// The largest binding the adapter allows.
        binding_kib: u64,
    },
}

/// Cuts the valid positions into [`Slice`]s whose bindings fit `binding`
/// bytes, with offsets on `align`. A state's successors lie within `reach`
/// dense indices of it (each entity moves at most one cell), so a slice's U
/// window is its own span of states widened by `reach` on both sides.
pub(super) fn slices(model: &Model, neighbours: &[i32], binding: u64, align: u64) -> Result<Vec<Slice>, SliceError> {
    let c = model.layout().cells() as u64;
    let dense = u64::from(model.layout().num_states());
    let step = (0..neighbours.len())
        .filter(|&i| neighbours[i] >= 0)
        .map(|i| (i64::from(neighbours[i]) - (i / 5) as i64).unsigned_abs())
        .max()
        .unwrap_or(0);
    let reach = step * (c * c * c + c * c + c + 1);
    let align_rows = (align / 4).max(1);
    // Positions per slice come in multiples of this, so every offset is aligned.
    let granule = align_rows.max(64);
    let window = binding / 4;
    let Some(span) = window.checked_sub(2 * reach + align_rows + 1) else {
        return Err(SliceError::Window {
            reach,
            need_kib: ((2 * reach + align_rows + 1) * 4).div_ceil(1 << 10),
            binding_kib: binding >> 10,
        });
    };
    let per_slice = (binding / 20).min(u64::from(u32::MAX));
    let valid = model.valid();
    let mut out = Vec::new();
    let mut start = 0usize;
    while start < valid.len() {
        let first = u64::from(valid[start]);
        let fits = valid[start..].partition_point(|&s| u64::from(s) - first <= span) as u64;
        let mut len = fits.min(per_slice);
        if start as u64 + len < valid.len() as u64 {
            len -= len % granule;
        }
        if len == 0 {
            return Err(SliceError::Slice {
                binding_kib: binding >> 10,
            });
        }
        let last = u64::from(valid[start + len as usize - 1]);
        let u_base = first.saturating_sub(reach) / align_rows * align_rows;
        let u_end = (last + reach + 1).min(dense);
        out.push(Slice {
            start: start as u32,
            len: len as u32,
            u_base: u_base as u32,
            u_len: (u_end - u_base) as u32,
        });
        start += len as usize;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use world::Layout;

    use super::*;
    use crate::gpu::neighbour_table;

    #[test]
    fn slices_cover_every_state_once_with_every_successor_in_their_window() {
        let layout = Layout::builtin("tiny").unwrap();
        let model = Model::new(&layout);
        let binding = 192 << 10;
        let cut = slices(&model, &neighbour_table(&layout), binding, 256).unwrap();
        assert!(cut.len() > 4, "{cut:?}");
        let mut next = 0;
        for slice in &cut {
            assert_eq!(slice.start, next);
            assert!(slice.len <= (binding / 20) as u32 && u64::from(slice.u_len) * 4 <= binding);
            assert_eq!((slice.start % 64, slice.u_base % 64), (0, 0), "aligned offsets");
            let window = slice.u_base..slice.u_base + slice.u_len;
            for &s in &model.valid()[slice.start as usize..(slice.start + slice.len) as usize] {
                for s2 in model.successors(s).into_iter().flatten() {
                    assert!(window.contains(&s2), "{s2} outside {window:?}");
                }
            }
            next += slice.len;
        }
        assert_eq!(next as usize, model.valid().len());
        // A binding too small for U's window is refused with the sizes.
        let refused = slices(&model, &neighbour_table(&layout), 64 << 10, 256).unwrap_err();
        assert!(
            refused
                .to_string()
                .contains("U's window of ±17476 states needs 137 KiB"),
            "{refused}"
        );
    }
}
