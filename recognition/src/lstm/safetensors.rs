//! The safetensors file format, f32 tensors only, by hand: an 8-byte
//! little-endian header length N, N bytes of JSON
//! `{"name": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, ..}`
//! (perhaps with `"__metadata__"`), then the little-endian data, the offsets
//! counted from its start.

use std::path::Path;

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

/// The tensors of the file at `path`, by name. Any departure from the
/// format is an error naming the file.
pub fn read(path: &Path) -> Result<Vec<Tensor>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse(&bytes).map_err(|e| format!("{}: not a safetensors file of f32 tensors: {e}", path.display()))
}

/// The tensors of a file's `bytes`.
fn parse(bytes: &[u8]) -> Result<Vec<Tensor>, String> {
    let (length, rest) = bytes
        .split_first_chunk::<8>()
        .ok_or_else(|| format!("{} bytes, shorter than the header length", bytes.len()))?;
    let length = u64::from_le_bytes(*length);
    if length > rest.len() as u64 {
        return Err(format!("a header of {length} bytes in a file of {}", bytes.len()));
    }
    let (header, data) = rest.split_at(length as usize);
    let header: Map<String, Value> =
        serde_json::from_slice(header).map_err(|e| format!("the header is not a JSON object: {e}"))?;
    header
        .into_iter()
        .filter(|(name, _)| name != "__metadata__")
        .map(|(name, info)| {
            let (shape, data) = tensor(&info, data).map_err(|e| format!("tensor {name}: {e}"))?;
            Ok(Tensor { name, shape, data })
        })
        .collect()
}

/// The shape and values of the tensor that the header describes by `info`,
/// read out of `data`.
fn tensor(info: &Value, data: &[u8]) -> Result<(Vec<usize>, Vec<f32>), String> {
    let dtype = info.get("dtype").and_then(Value::as_str);
    if dtype != Some("F32") {
        return Err(format!("dtype {}, not F32", info.get("dtype").unwrap_or(&Value::Null)));
    }
    let numbers = |key: &str| -> Result<Vec<usize>, String> {
        info.get(key)
            .and_then(Value::as_array)
            .and_then(|a| a.iter().map(|v| v.as_u64().map(|n| n as usize)).collect())
            .ok_or_else(|| format!("no {key} list of whole numbers"))
    };
    let shape = numbers("shape")?;
    let offsets = numbers("data_offsets")?;
    let &[begin, end] = offsets.as_slice() else {
        return Err(format!("data_offsets {offsets:?}, not two numbers"));
    };
    let len = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
    if begin > end || len.and_then(|n| n.checked_mul(4)) != Some(end - begin) {
        return Err(format!("data_offsets [{begin}, {end}] do not fit shape {shape:?}"));
    }
    let bytes = data.get(begin..end).ok_or_else(|| {
        format!(
            "data_offsets [{begin}, {end}] past the end of the data ({} bytes): truncated",
            data.len()
        )
    })?;
    let values = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().expect("chunks of 4")))
        .collect();
    Ok((shape, values))
}
