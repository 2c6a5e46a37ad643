//! The robot's side of `lsmdp/solver/solve`: the planner's [`SolveService`]
//! over the bus, resending when the solver process is gone and back.

use std::time::{Duration, Instant};

use agents::SolveService;
use bus_schemas::{
    Bus, MAX_BATCH, MAX_MIXTURE, MAX_QUERY, SCHEMA_VERSION, SolveClient, SolveRequestMsg, SolveResultMsg,
};
use solver::{Opponent, SolveError, SolveRequest, SolveResult, TableId};

/// A [`SolveService`] that asks the solver process.
pub struct BusSolver<'a> {
    bus: &'a Bus,
    client: SolveClient,
    /// How long one batch may wait for its answer before it is sent again.
    pub timeout: Duration,
}

impl<'a> BusSolver<'a> {
    /// A client of the run's solver.
    pub fn new(bus: &'a Bus, timeout: Duration) -> Result<BusSolver<'a>, bus_schemas::BusError> {
        Ok(BusSolver {
            bus,
            client: bus.solve_client()?,
            timeout,
        })
    }

    /// Sends one batch and waits for its answer; `None` if the solver went away.
    fn exchange(&self, batch: &[SolveRequestMsg]) -> Result<Option<Vec<SolveResultMsg>>, SolveError> {
        let unavailable = |e: &dyn std::fmt::Debug| SolveError::Unavailable(format!("{e:?}"));
        let request = self
            .client
            .loan_slice_uninit(batch.len())
            .map_err(|e| unavailable(&e))?;
        let pending = request.write_from_slice(batch).send().map_err(|e| unavailable(&e))?;
        let sent = Instant::now();
        while self.bus.wait(Duration::from_millis(1)) {
            if let Some(response) = pending.receive().map_err(|e| unavailable(&e))? {
                return Ok(Some(response.payload().to_vec()));
            }
            let gone = pending.number_of_server_connections() == 0 || !pending.is_connected();
            if gone || sent.elapsed() > self.timeout {
                return Ok(None);
            }
        }
        Err(SolveError::Unavailable("terminated by signal".into()))
    }
}

impl SolveService for BusSolver<'_> {
    fn solve_batch(&mut self, requests: &[SolveRequest]) -> Result<Vec<SolveResult>, SolveError> {
        let mut results = Vec::with_capacity(requests.len());
        for chunk in requests.chunks(MAX_BATCH) {
            let batch = chunk.iter().map(encode).collect::<Result<Vec<_>, _>>()?;
            let answers = loop {
                match self.exchange(&batch)? {
                    Some(answers) => break answers,
                    None => {
                        eprintln!("lsmdp-agent: the solver did not answer; waiting for it and sending again");
                        self.bus.cleanup_dead_nodes();
                        if !self.bus.wait(Duration::from_millis(200)) {
                            return Err(SolveError::Unavailable("terminated by signal".into()));
                        }
                    }
                }
            };
            for (request, answer) in chunk.iter().zip(answers) {
                results.push(decode(request, &answer)?);
            }
        }
        Ok(results)
    }
}

fn encode(r: &SolveRequest) -> Result<SolveRequestMsg, SolveError> {
    let parts = match &r.opponent {
        Opponent::Uniform => &[][..],
        Opponent::Mixture(parts) => parts.as_slice(),
    };
    if parts.len() > MAX_MIXTURE || r.query_states.len() > MAX_QUERY {
        return Err(SolveError::Invalid(format!(
            "a mixture of {} or {} query states does not fit a message",
            parts.len(),
            r.query_states.len()
        )));
    }
    let mut msg = SolveRequestMsg {
        schema: SCHEMA_VERSION,
        robot: u32::from(r.robot),
        reward: r.reward,
        move_cost: r.move_cost,
        tol: r.tol,
        max_sweeps: r.max_sweeps,
        has_warm_start: u32::from(r.warm_start.is_some()),
        warm_start: r.warm_start.map_or(0, |t| t.0),
        mixture_len: parts.len() as u32,
        query_len: r.query_states.len() as u32,
        mixture_weights: [0.0; MAX_MIXTURE],
        mixture_tables: [0; MAX_MIXTURE],
        query: [0; MAX_QUERY],
    };
    for (i, (w, id)) in parts.iter().enumerate() {
        msg.mixture_weights[i] = *w;
        msg.mixture_tables[i] = id.0;
    }
    msg.query[..r.query_states.len()].copy_from_slice(&r.query_states);
    Ok(msg)
}

fn decode(request: &SolveRequest, m: &SolveResultMsg) -> Result<SolveResult, SolveError> {
    match m.status {
        SolveResultMsg::OK => {}
        SolveResultMsg::UNKNOWN_TABLE => return Err(SolveError::UnknownTable(m.table)),
        SolveResultMsg::OUT_OF_MEMORY => {
            return Err(SolveError::OutOfMemory(
                "the solver refused the request (its log says how much it needed)".into(),
            ));
        }
        other => {
            return Err(SolveError::Invalid(format!(
                "the solver refused the request (status {other})"
            )));
        }
    }
    let n = (m.query_len as usize).min(MAX_QUERY);
    if n != request.query_states.len() {
        return Err(SolveError::Invalid(format!(
            "{n} answers for {} query states",
            request.query_states.len()
        )));
    }
    Ok(SolveResult {
        table: TableId(m.table),
        q: m.q[..n].to_vec(),
        policy: m.policy[..n].to_vec(),
        sweeps: m.sweeps,
        residual: m.residual,
        cached: m.cached != 0,
    })
}
