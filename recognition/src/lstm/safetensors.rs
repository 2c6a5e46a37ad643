//! The safetensors file format, f32 tensors only, by hand: an 8-byte
//! little-endian header length N, N bytes of JSON
//! `{"name": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, ..}`
//! (perhaps with `"__metadata__"`), then the little-endian data, the offsets
//! counted from its start.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value, json};

/// One named tensor.
pub struct Tensor {
    /// Its name in the header.
    pub name: String,
    /// Its dimensions.
    pub shape: Vec<usize>,
    /// Its values, row-major.
    pub data: Vec<f32>,
}

/// Writes `tensors` (name, shape, values) to `path`, data in that order.
pub fn write(path: &Path, tensors: &[(&str, &[usize], &[f32])]) -> std::io::Result<()> {
    let mut header = Map::new();
    let mut offset = 0usize;
    for &(name, shape, data) in tensors {
        let end = offset + 4 * data.len();
        header.insert(
            name.to_string(),
            json!({"dtype": "F32", "shape": shape, "data_offsets": [offset, end]}),
        );
        offset = end;
    }
    let mut text = Value::Object(header).to_string().into_bytes();
    // Readers that map the file want the data 8-byte aligned; spaces are JSON whitespace.
    text.resize(text.len().next_multiple_of(8), b' ');
    let mut bytes = Vec::with_capacity(8 + text.len() + offset);
    bytes.extend_from_slice(&(text.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&text);
    for &(_, _, data) in tensors {
        bytes.extend(data.iter().flat_map(|x| x.to_le_bytes()));
    }
    std::fs::write(path, bytes)
}

/// Why a weights file could not be read: the file, and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum SafetensorsError {
    /// The file cannot be read at all.
    #[error("{}: {error}", .path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// Its bytes depart from the format.
    #[error("{}: not a safetensors file of f32 tensors: {problem}", .path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// How.
        problem: FormatProblem,
    },
}

/// How a file's bytes depart from the safetensors format (of f32 tensors).
#[derive(Debug, thiserror::Error)]
pub enum FormatProblem {
    /// Not even the eight bytes of the header's length.
    #[error("{len} bytes, shorter than the header length")]
    Short {
        /// The file's length.
        len: usize,
    },
    /// A header longer than the file.
    #[error("a header of {header} bytes in a file of {len}")]
    LongHeader {
        /// The header length the file gives.
        header: u64,
        /// The file's length.
        len: usize,
    },
    /// A header that is not a JSON object.
    #[error("the header is not a JSON object: {0}")]
    Header(serde_json::Error),
    /// A tensor of another type than f32.
    #[error("tensor {name}: dtype {dtype}, not F32")]
    Dtype {
        /// The tensor.
        name: String,
        /// Its `dtype` (null when there is none).
        dtype: Value,
    },
    /// A tensor without a list of whole numbers under `key`.
    #[error("tensor {name}: no {key} list of whole numbers")]
    Numbers {
        /// The tensor.
        name: String,
        /// `shape` or `data_offsets`.
        key: &'static str,
    },
    /// `data_offsets` that are not a begin and an end.
    #[error("tensor {name}: data_offsets {offsets:?}, not two numbers")]
    Offsets {
        /// The tensor.
        name: String,
        /// The offsets given.
        offsets: Vec<usize>,
    },
    /// Offsets that do not span the shape's values.
    #[error("tensor {name}: data_offsets [{begin}, {end}] do not fit shape {shape:?}")]
    Misfit {
        /// The tensor.
        name: String,
        /// Where its data begins.
        begin: usize,
        /// Where it ends.
        end: usize,
        /// Its shape.
        shape: Vec<usize>,
    },
    /// Offsets past the end of the data: a file cut short.
    #[error("tensor {name}: data_offsets [{begin}, {end}] past the end of the data ({len} bytes): truncated")]
    Truncated {
        /// The tensor.
        name: String,
        /// Where its data begins.
        begin: usize,
        /// Where it ends.
        end: usize,
        /// The bytes of data the file has.
        len: usize,
    },
}

/// The tensors of the file at `path`, by name. Any departure from the
/// format is an error naming the file.
pub fn read(path: &Path) -> Result<Vec<Tensor>, SafetensorsError> {
    let bytes = std::fs::read(path).map_err(|error| SafetensorsError::Unreadable {
        path: path.to_path_buf(),
        error,
    })?;
    parse(&bytes).map_err(|problem| SafetensorsError::Malformed {
        path: path.to_path_buf(),
        problem,
    })
}

/// The tensors of a file's `bytes`.
fn parse(bytes: &[u8]) -> Result<Vec<Tensor>, FormatProblem> {
    let (length, rest) = bytes
        .split_first_chunk::<8>()
        .ok_or(FormatProblem::Short { len: bytes.len() })?;
    let length = u64::from_le_bytes(*length);
    if length > rest.len() as u64 {
        return Err(FormatProblem::LongHeader {
            header: length,
            len: bytes.len(),
        });
    }
    let (header, data) = rest.split_at(length as usize);
    let header: Map<String, Value> = serde_json::from_slice(header).map_err(FormatProblem::Header)?;
    header
        .into_iter()
        .filter(|(name, _)| name != "__metadata__")
        .map(|(name, info)| {
            let (shape, data) = tensor(&name, &info, data)?;
            Ok(Tensor { name, shape, data })
        })
        .collect()
}

/// The shape and values of the tensor `name` that the header describes by
/// `info`, read out of `data`.
fn tensor(name: &str, info: &Value, data: &[u8]) -> Result<(Vec<usize>, Vec<f32>), FormatProblem> {
    let name = || name.to_string();
    let dtype = info.get("dtype").and_then(Value::as_str);
    if dtype != Some("F32") {
        return Err(FormatProblem::Dtype {
            name: name(),
            dtype: info.get("dtype").cloned().unwrap_or(Value::Null),
        });
    }
    let numbers = |key: &'static str| -> Result<Vec<usize>, FormatProblem> {
        info.get(key)
            .and_then(Value::as_array)
            .and_then(|a| a.iter().map(|v| v.as_u64().map(|n| n as usize)).collect())
            .ok_or_else(|| FormatProblem::Numbers { name: name(), key })
    };
    let shape = numbers("shape")?;
    let offsets = numbers("data_offsets")?;
    let &[begin, end] = offsets.as_slice() else {
        return Err(FormatProblem::Offsets { name: name(), offsets });
    };
    let len = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
    if begin > end || len.and_then(|n| n.checked_mul(4)) != Some(end - begin) {
        return Err(FormatProblem::Misfit {
            name: name(),
            begin,
            end,
            shape,
        });
    }
    let bytes = data.get(begin..end).ok_or_else(|| FormatProblem::Truncated {
        name: name(),
        begin,
        end,
        len: data.len(),
    })?;
    let values = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().expect("chunks of 4")))
        .collect();
    Ok((shape, values))
}
