//! What the fuzz targets share: file text from fuzzer bytes, the checks every
//! file parser's error must pass, and bus messages built field by field from
//! fuzzer bytes (every field of these `#[repr(C)]` messages is a plain
//! integer or float, so any bytes make a message a peer could send).

use arbitrary::{Arbitrary, Result, Unstructured};
use bus_schemas::{
    ActionMsg, Command, Hello, MAX_MIXTURE, MAX_QUERY, SCHEMA_VERSION, SolveRequestMsg, SolveResultMsg, Telemetry,
    WorldState,
};
use world::InputError;

/// The fuzzer's bytes as file text, if they are UTF-8 (files are read with
/// `read_to_string`, which refuses anything else before a parser sees it).
pub fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

/// What every refusal of a file parser must be: about `origin`, on a line the
/// file has, with a one-line problem.
pub fn check_error(e: &InputError, origin: &str, text: &str) {
    assert_eq!(e.origin, origin);
    if let Some(line) = e.line {
        let lines = text.bytes().filter(|&b| b == b'\n').count() + 1;
        assert!((1..=lines).contains(&line), "line {line} of a {lines}-line file: {e}");
    }
    assert!(!e.problem.contains('\n'), "a problem on more than one line: {e:?}");
    let _ = e.to_string();
}

/// A schema number: this build's most of the time (so the fuzzer gets past
/// that check), any other now and then.
pub fn schema(u: &mut Unstructured) -> Result<u32> {
    Ok(if u.ratio(7, 8)? { SCHEMA_VERSION } else { u.arbitrary()? })
}

/// Mostly (`p` in `q`) a value in `range`, where a decoder's checks are
/// decided; otherwise any value at all.
pub fn mostly_in<'a, T>(u: &mut Unstructured<'a>, (p, q): (u8, u8), range: std::ops::RangeInclusive<T>) -> Result<T>
where
    T: arbitrary::unstructured::Int + Arbitrary<'a>,
{
    if u.ratio(p, q)? {
        u.int_in_range(range)
    } else {
        u.arbitrary()
    }
}

/// A float: any bits now and then, mostly a modest number.
pub fn float(u: &mut Unstructured) -> Result<f32> {
    Ok(if u.ratio(1, 4)? {
        f32::from_bits(u.arbitrary()?)
    } else {
        f32::from(u.arbitrary::<i16>()?) / 256.0
    })
}

/// Six floats of [`float`].
pub fn floats6(u: &mut Unstructured) -> Result<[f32; 6]> {
    let mut out = [0.0; 6];
    for x in &mut out {
        *x = float(u)?;
    }
    Ok(out)
}

/// A solve request as a robot (or a rogue client) might send it.
pub fn solve_request_msg(u: &mut Unstructured) -> Result<SolveRequestMsg> {
    let mut m = SolveRequestMsg {
        schema: schema(u)?,
        robot: mostly_in(u, (7, 8), 0..=1)?,
        reward: floats6(u)?,
        move_cost: float(u)?,
        tol: float(u)?,
        max_sweeps: mostly_in(u, (3, 4), 0..=10_001)?,
        has_warm_start: u.arbitrary()?,
        warm_start: u.arbitrary()?,
        mixture_len: mostly_in(u, (7, 8), 0..=MAX_MIXTURE as u32 + 1)?,
        query_len: mostly_in(u, (7, 8), 0..=MAX_QUERY as u32 + 1)?,
        mixture_weights: [0.0; MAX_MIXTURE],
        mixture_tables: [0; MAX_MIXTURE],
        query: u.arbitrary()?,
    };
    for i in 0..MAX_MIXTURE {
        m.mixture_weights[i] = float(u)?;
        // Table ids from a small set, so "held" and "not held" both occur.
        m.mixture_tables[i] = mostly_in(u, (3, 4), 0..=7)?;
    }
    Ok(m)
}

/// A solver's answer, raw.
pub fn solve_result_msg(u: &mut Unstructured) -> Result<SolveResultMsg> {
    let mut m = SolveResultMsg {
        schema: schema(u)?,
        status: if u.ratio(3, 4)? {
            SolveResultMsg::OK
        } else {
            u.arbitrary()?
        },
        table: u.arbitrary()?,
        sweeps: u.arbitrary()?,
        residual: float(u)?,
        cached: u.arbitrary()?,
        query_len: mostly_in(u, (7, 8), 0..=MAX_QUERY as u32 + 1)?,
        q: [[0.0; 5]; MAX_QUERY],
        policy: [[0.0; 5]; MAX_QUERY],
        retry_after_ms: u.arbitrary()?,
        reserved: u.arbitrary()?,
    };
    for i in 0..MAX_QUERY {
        for a in 0..5 {
            m.q[i][a] = float(u)?;
        }
        if u.ratio(1, 2)? {
            // A normalised row, as a working solver sends.
            let w: [u8; 5] = u.arbitrary()?;
            let sum: f32 = w.iter().map(|&x| f32::from(x) + 1.0).sum();
            m.policy[i] = w.map(|x| (f32::from(x) + 1.0) / sum);
        } else {
            for a in 0..5 {
                m.policy[i][a] = float(u)?;
            }
        }
    }
    Ok(m)
}

/// The world's state message, with coordinates mostly on a `width` x
/// `height` grid so that valid states are common.
pub fn world_state(u: &mut Unstructured, width: u8, height: u8) -> Result<WorldState> {
    let mut state = [0u8; 8];
    for (i, x) in state.iter_mut().enumerate() {
        let side = if i % 2 == 0 { width } else { height };
        *x = mostly_in(u, (7, 8), 0..=side - 1)?;
    }
    Ok(WorldState {
        schema: schema(u)?,
        tick: u.arbitrary()?,
        horizon: u.arbitrary()?,
        state,
        last_actions: u.arbitrary()?,
        defaulted: u.arbitrary()?,
        done: u.arbitrary()?,
        reserved: u.arbitrary()?,
    })
}

/// An action message, its fields near the values the world expects.
pub fn action_msg(u: &mut Unstructured, tick: u32) -> Result<ActionMsg> {
    Ok(ActionMsg {
        schema: schema(u)?,
        robot: mostly_in(u, (7, 8), 0..=1)?,
        tick: if u.ratio(3, 4)? {
            tick.wrapping_add(u.int_in_range(0..=2)?).wrapping_sub(1)
        } else {
            u.arbitrary()?
        },
        action: mostly_in(u, (7, 8), 0..=5)?,
    })
}

/// A robot's telemetry, its tick near `tick`.
pub fn telemetry(u: &mut Unstructured, tick: u32) -> Result<Telemetry> {
    let mut goals = [0.0f64; 3];
    let mut interactions = [[0.0f64; 6]; 3];
    for x in goals.iter_mut().chain(interactions.iter_mut().flatten()) {
        *x = if u.ratio(1, 4)? {
            f64::from_bits(u.arbitrary()?)
        } else {
            f64::from(u.arbitrary::<u16>()?) / 65535.0
        };
    }
    Ok(Telemetry {
        schema: schema(u)?,
        robot: mostly_in(u, (7, 8), 0..=1)?,
        tick: if u.ratio(3, 4)? {
            tick.wrapping_add(u.int_in_range(0..=2)?).wrapping_sub(2)
        } else {
            u.arbitrary()?
        },
        kind: u.arbitrary()?,
        level: u.arbitrary()?,
        has_belief: u.arbitrary::<u8>()?.into(),
        held: u.arbitrary()?,
        solves_asked: u.arbitrary()?,
        solves_cached: u.arbitrary()?,
        reserved: u.arbitrary()?,
        goals,
        interactions,
    })
}

/// A hello, raw.
pub fn hello(u: &mut Unstructured) -> Result<Hello> {
    Ok(Hello {
        magic: u.arbitrary()?,
        schema: schema(u)?,
        role: mostly_in(u, (3, 4), 0..=4)?,
        robot: u.arbitrary()?,
        pid: u.arbitrary()?,
        detail_len: u.arbitrary()?,
        detail: u.arbitrary()?,
    })
}

/// A command, raw.
pub fn command(u: &mut Unstructured) -> Result<Command> {
    Ok(Command {
        schema: schema(u)?,
        command: mostly_in(u, (3, 4), 0..=5)?,
        token: u.arbitrary()?,
    })
}

/// How far apart [`json_close`] lets two floats be, in units in the last place.
pub const ULPS: u64 = 4;

/// Whether two JSON values are equal but for floats a few units in the last
/// place apart: serde_json, built (as in this workspace) without its
/// `float_roundtrip` feature, parses floats to its best effort, and reads
/// some it wrote itself an ulp or two off (serde-rs/json#707).
pub fn json_close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            x == y || (x.signum() == y.signum() && x.to_bits().abs_diff(y.to_bits()) <= ULPS)
        }
        (Value::Array(x), Value::Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(x, y)| json_close(x, y)),
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|((kx, x), (ky, y))| kx == ky && json_close(x, y))
        }
        _ => a == b,
    }
}
