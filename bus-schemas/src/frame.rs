//! What crosses the Zenoh network (the `bridge` crate): a frame of fixed-layout bus messages, the
//! same bytes they have in iceoryx2's shared memory, behind a 16-byte header
//! naming the schema version and the message type. Every frame is checked
//! on arrival: a frame of another schema is refused by both versions.

use crate::{
    ActionMsg, Command, Hello, HostReport, SolveRequestMsg, SolveResultMsg, SolverStatsMsg, Telemetry, WorldState,
};

/// Marks a frame as ours: "LSMZ".
const MAGIC: u32 = 0x4c53_4d5a;

/// The header's size: magic, schema, kind, count.
const HEADER: usize = 16;

/// A bus message that may cross in a frame, with the number that names its type.
pub trait Payload: bytemuck::Pod {
    /// Its type's number in the header.
    const KIND: u32;
    /// What errors call it.
    const NAME: &'static str;
}

/// Implements [`Payload`] for a message type: its number and its name.
macro_rules! payload {
    ($($t:ty = $kind:literal, $name:literal;)*) => {$(
        impl Payload for $t {
            const KIND: u32 = $kind;
            const NAME: &'static str = $name;
        }
    )*};
}

payload! {
    SolveRequestMsg = 1, "solve requests";
    SolveResultMsg = 2, "solve answers";
    SolverStatsMsg = 3, "solver counters";
    HostReport = 4, "host reports";
    WorldState = 5, "world states";
    ActionMsg = 6, "actions";
    Telemetry = 7, "telemetry";
    Hello = 8, "hellos";
    Command = 9, "commands";
}

/// Why a frame was not taken.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrameError {
    /// It is ours, from another schema version: the peer is refused.
    Schema(u32),
    /// It is not a frame of the expected type.
    Malformed(String),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Schema(theirs) => write!(
                f,
                "it speaks bus schema version {theirs}, this build speaks version {}",
                crate::SCHEMA_VERSION
            ),
            FrameError::Malformed(why) => f.write_str(why),
        }
    }
}

/// The frame of `items`, announcing `schema` (this build's but in tests of the refusal).
pub fn encode<T: Payload>(items: &[T], schema: u32) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(HEADER + std::mem::size_of_val(items));
    for word in [MAGIC, schema, T::KIND, items.len() as u32] {
        bytes.extend_from_slice(&word.to_le_bytes());
    }
    bytes.extend_from_slice(bytemuck::cast_slice(items));
    bytes
}

/// The messages of a frame of `T`s of this build's schema, at most `max` of them.
pub fn decode<T: Payload>(bytes: &[u8], max: usize) -> Result<Vec<T>, FrameError> {
    let word = |i: usize| {
        bytes
            .get(4 * i..4 * i + 4)
            .map(|w| u32::from_le_bytes(w.try_into().expect("four bytes")))
    };
    let (Some(magic), Some(schema), Some(kind), Some(count)) = (word(0), word(1), word(2), word(3)) else {
        return Err(FrameError::Malformed(format!(
            "a frame of {} bytes has no header",
            bytes.len()
        )));
    };
    if magic != MAGIC {
        return Err(FrameError::Malformed("not an lsmdp frame".into()));
    }
    if schema != crate::SCHEMA_VERSION {
        return Err(FrameError::Schema(schema));
    }
    if kind != T::KIND {
        return Err(FrameError::Malformed(format!(
            "a frame of type {kind} where {} were expected",
            T::NAME
        )));
    }
    let size = std::mem::size_of::<T>();
    let body = &bytes[HEADER..];
    if count as usize > max || body.len() != count as usize * size {
        return Err(FrameError::Malformed(format!(
            "a frame of {count} {} (at most {max}) has {} bytes of them",
            T::NAME,
            body.len()
        )));
    }
    // Frames arrive in Zenoh's buffers, which need not be aligned for T.
    Ok(body.chunks_exact(size).map(bytemuck::pod_read_unaligned).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SCHEMA_VERSION;

    fn report(n: u32) -> HostReport {
        HostReport::new(crate::HostEvent::Joined, "gpu-1 (zenoh id 1f)", n)
    }

    #[test]
    fn frames_carry_the_same_bytes_back_and_refuse_what_is_not_theirs() {
        let items = [report(1), report(2)];
        let bytes = encode(&items, SCHEMA_VERSION);
        assert_eq!(decode::<HostReport>(&bytes, 2), Ok(items.to_vec()));
        // Too many, another type, another schema, cut short, not ours.
        assert!(matches!(decode::<HostReport>(&bytes, 1), Err(FrameError::Malformed(_))));
        assert!(matches!(
            decode::<SolverStatsMsg>(&bytes, 2),
            Err(FrameError::Malformed(_))
        ));
        let other = encode(&items, SCHEMA_VERSION - 1);
        let refusal = decode::<HostReport>(&other, 2).unwrap_err();
        assert_eq!(refusal, FrameError::Schema(SCHEMA_VERSION - 1));
        let line = refusal.to_string();
        assert!(
            line.contains(&format!("version {}", SCHEMA_VERSION - 1))
                && line.contains(&format!("version {SCHEMA_VERSION}"))
        );
        assert!(matches!(
            decode::<HostReport>(&bytes[..bytes.len() - 1], 2),
            Err(FrameError::Malformed(_))
        ));
        assert!(matches!(
            decode::<HostReport>(&bytes[..7], 2),
            Err(FrameError::Malformed(_))
        ));
        let mut foreign = bytes.clone();
        foreign[0] ^= 1;
        assert!(matches!(
            decode::<HostReport>(&foreign, 2),
            Err(FrameError::Malformed(_))
        ));
        // Any offset: Zenoh's buffers are not aligned.
        let mut shifted = vec![0u8];
        shifted.extend_from_slice(&bytes);
        assert_eq!(decode::<HostReport>(&shifted[1..], 2), Ok(items.to_vec()));
    }
}
