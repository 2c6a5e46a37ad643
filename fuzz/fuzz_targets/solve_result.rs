//! The robot's side of `lsmdp/solver/solve`: `agents::bus_solver::check` of
//! raw answer messages against the requests they answer. Answers taken are
//! one per request, each of that request's table, with finite Q and
//! normalised policies for exactly its query states; a refusal is final only
//! when the solver said no or answered a warm request cold.

#![no_main]

use agents::bus_solver::{Bad, check};
use arbitrary::{Result, Unstructured};
use bus_schemas::{MAX_MIXTURE, MAX_QUERY, SolveResultMsg};
use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{float, floats6, solve_result_msg};
use solver::{Opponent, SolveRequest, TableId};

/// A request as a robot makes it (the robot is trusted: it fits a message).
fn request(u: &mut Unstructured) -> Result<SolveRequest> {
    let parts = u.int_in_range(0..=MAX_MIXTURE)?;
    let opponent = match parts {
        0 => Opponent::Uniform,
        n => Opponent::Mixture(
            (0..n)
                .map(|_| Ok((float(u)?, TableId(u.arbitrary()?))))
                .collect::<Result<_>>()?,
        ),
    };
    let queries = u.int_in_range(0..=MAX_QUERY)?;
    Ok(SolveRequest {
        robot: u.int_in_range(0..=1)?,
        reward: floats6(u)?,
        move_cost: float(u)?,
        opponent,
        warm_start: if u.arbitrary()? {
            Some(TableId(u.arbitrary()?))
        } else {
            None
        },
        tol: float(u)?,
        max_sweeps: u.arbitrary()?,
        query_states: (0..queries).map(|_| u.arbitrary()).collect::<Result<_>>()?,
    })
}

fn inputs(u: &mut Unstructured) -> Result<(Vec<SolveRequest>, Vec<SolveResultMsg>)> {
    let n = u.int_in_range(1..=3)?;
    let chunk = (0..n).map(|_| request(u)).collect::<Result<Vec<_>>>()?;
    // Mostly one answer per request; now and then one more or one less.
    let answers = if u.ratio(7, 8)? { n } else { u.int_in_range(0..=4)? };
    let mut out = Vec::new();
    for i in 0..answers {
        let mut m = solve_result_msg(u)?;
        if let Some(r) = chunk.get(i) {
            // The table a working solver names, its cold twin, or any.
            match u.int_in_range(0..=3)? {
                0 | 1 => m.table = r.table_id().0,
                2 => m.table = r.cold().table_id().0,
                _ => {}
            }
            if u.ratio(3, 4)? {
                m.query_len = r.query_states.len() as u32;
            }
        }
        out.push(m);
    }
    Ok((chunk, out))
}

fuzz_target!(|data: &[u8]| {
    let Ok((chunk, answers)) = inputs(&mut Unstructured::new(data)) else {
        return;
    };
    match check(&chunk, &answers) {
        Ok(results) => {
            assert_eq!(results.len(), chunk.len());
            assert_eq!(answers.len(), chunk.len());
            for ((r, m), res) in chunk.iter().zip(&answers).zip(&results) {
                assert_eq!(m.status, SolveResultMsg::OK);
                assert_eq!(res.table, r.table_id(), "an answer of another table taken");
                assert_eq!(res.q.len(), r.query_states.len());
                assert_eq!(res.policy.len(), r.query_states.len());
                assert!(res.q.iter().flatten().all(|q| q.is_finite()));
                for row in &res.policy {
                    assert!(row.iter().all(|p| p.is_finite() && *p >= 0.0));
                    assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-3);
                }
                assert_eq!(res.q[..], m.q[..res.q.len()]);
                assert_eq!(res.cached, m.cached != 0);
            }
        }
        Err(Bad::Refused(_)) => {
            let said_no = answers.iter().any(|m| m.status != SolveResultMsg::OK);
            let cold = chunk
                .iter()
                .zip(&answers)
                .any(|(r, m)| r.warm_start.is_some() && m.table != r.table_id().0 && m.table == r.cold().table_id().0);
            assert!(
                answers.len() == chunk.len() && (said_no || cold),
                "a final refusal of answers that said yes"
            );
        }
        Err(Bad::Corrupt(_)) => {}
    }
});
