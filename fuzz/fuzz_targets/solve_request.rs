//! The solver's side of `lsmdp/solver/solve`: `solver::request::decode` of a
//! batch of raw request messages, then `solver::request::check_request` of each
//! decoded request against the tiny layout's model (what every backend runs
//! before solving). A decoded request is what its message says, and the
//! robot's encoder (`agents::bus_solver::encode`) writes it back to a message
//! that decodes to the same request; a checked request is one a backend can
//! solve: finite numbers, a sweep cap in range, held tables, valid states.

#![no_main]

use std::sync::LazyLock;

use arbitrary::Unstructured;
use bus_schemas::{MAX_QUERY, SolveRequestMsg};
use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::solve_request_msg;
use solver::backend::MAX_SWEEPS;
use solver::bellman::Model;
use solver::request::{check_request, decode};
use solver::{Opponent, SolveError, SolveRequest, TableId};
use world::Layout;

static MODEL: LazyLock<Model> = LazyLock::new(|| Model::new(&Layout::builtin("tiny").unwrap()));

/// The tables the pretend backend holds.
fn held(id: TableId) -> bool {
    !id.0.is_multiple_of(3)
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let Ok(n) = u.int_in_range(1..=4usize) else { return };
    let mut batch = Vec::new();
    for _ in 0..n {
        let Ok(mut m) = solve_request_msg(&mut u) else { return };
        // Now and then a query state the layout has, so the check passes too.
        for q in &mut m.query {
            if u.ratio(1, 2).unwrap_or(false) {
                let valid = MODEL.valid();
                *q = valid[*q as usize % valid.len()];
            }
        }
        batch.push(m);
    }
    let decoded = match decode(&batch) {
        Ok(d) => d,
        Err(_) => {
            assert!(batch.iter().any(|m| !well_formed(m)), "a well-formed batch refused");
            return;
        }
    };
    assert_eq!(decoded.len(), batch.len());
    for (m, r) in batch.iter().zip(&decoded) {
        assert!(well_formed(m));
        assert_eq!(u32::from(r.robot), m.robot);
        assert_eq!(r.query_states, m.query[..m.query_len as usize]);
        assert_eq!(r.warm_start.is_some(), m.has_warm_start != 0);
        match &r.opponent {
            Opponent::Uniform => assert_eq!(m.mixture_len, 0),
            Opponent::Mixture(parts) => assert_eq!(parts.len(), m.mixture_len as usize),
        }
        let again = agents::bus_solver::encode(r).expect("a decoded request fits a message");
        let back = decode(&[again]).expect("a re-encoded request decodes");
        assert_eq!(back[0].table_id(), r.table_id(), "re-encoding changed the request");
        assert_eq!(back[0].query_states, r.query_states);

        match check_request(r, &MODEL, held) {
            Ok(()) => solvable(r),
            Err(SolveError::Invalid(_) | SolveError::UnknownTable(_)) => {}
            Err(e) => panic!("check_request answered {e:?}"),
        }
    }
});

/// What decode asks of a message.
fn well_formed(m: &SolveRequestMsg) -> bool {
    m.schema == bus_schemas::SCHEMA_VERSION
        && m.robot <= 1
        && m.mixture_len as usize <= bus_schemas::MAX_MIXTURE
        && m.query_len as usize <= MAX_QUERY
}

/// What a backend may take for granted of a checked request.
fn solvable(r: &SolveRequest) {
    assert!(r.robot <= 1);
    assert!(r.tol >= 0.0 && r.tol.is_finite());
    assert!((1..=MAX_SWEEPS).contains(&r.max_sweeps));
    assert!(r.reward.iter().all(|c| c.is_finite()) && r.move_cost.is_finite());
    if let Opponent::Mixture(parts) = &r.opponent {
        assert!(!parts.is_empty());
        assert!(parts.iter().all(|(w, id)| *w >= 0.0 && w.is_finite() && held(*id)));
    }
    assert!(r.warm_start.is_none_or(held));
    assert!(r.query_states.iter().all(|&s| MODEL.position(s).is_some()));
}
