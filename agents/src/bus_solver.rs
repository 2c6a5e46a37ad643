//! A client's side of `lsmdp/solver/solve`: the planner's [`SolveService`]
//! over the bus, resending when the solver process is gone and back, and
//! after the wait a busy solver asks for. Robots and load-test clients use it.

use std::time::{Duration, Instant};

use crate::SolveService;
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
    /// What came of the batches sent so far.
    pub counts: ExchangeCounts,
}

/// Batches delivered to the solver and what came back: `sent` is always the
/// sum of the other four. (A batch no server took in, before the solver is up
/// or while it restarts, is sent again and not counted.)
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ExchangeCounts {
    /// Batches a solver took in (each resend counts again).
    pub sent: u64,
    /// Answered with results.
    pub answered: u64,
    /// Answered busy (then sent again after the wait asked for).
    pub busy: u64,
    /// Answered with an error.
    pub errors: u64,
    /// Not answered in time, or the solver went away (then sent again).
    pub unanswered: u64,
}

/// One exchange with the solver.
enum Answer {
    Results(Vec<SolveResultMsg>),
    /// Busy: send again after this long.
    Busy(Duration),
    /// No server took it in (none yet, or none any more): send again.
    NotDelivered,
    /// No answer: the solver is gone, or took longer than the timeout.
    None,
}

impl<'a> BusSolver<'a> {
    /// A client of the run's solver.
    pub fn new(bus: &'a Bus, timeout: Duration) -> Result<BusSolver<'a>, bus_schemas::BusError> {
        Ok(BusSolver {
            bus,
            client: bus.solve_client()?,
            timeout,
            counts: ExchangeCounts::default(),
        })
    }

    /// Sends one batch and waits for its answer.
    fn exchange(&self, batch: &[SolveRequestMsg]) -> Result<Answer, SolveError> {
        let unavailable = |e: &dyn std::fmt::Debug| SolveError::Unavailable(format!("{e:?}"));
        let request = self
            .client
            .loan_slice_uninit(batch.len())
            .map_err(|e| unavailable(&e))?;
        let pending = request.write_from_slice(batch).send().map_err(|e| unavailable(&e))?;
        self.bus.wake();
        if pending.number_of_server_connections() == 0 {
            return Ok(Answer::NotDelivered);
        }
        let sent = Instant::now();
        while self.bus.wait(bus_schemas::FALLBACK_POLL) {
            // Checked before receiving: a server answers, then lets go of the
            // request, so an answer may be waiting once it has let go.
            let gone = !pending.is_connected();
            if let Some(response) = pending.receive().map_err(|e| unavailable(&e))? {
                let answers = response.payload();
                if let Some(busy) = answers.iter().find(|a| a.status == SolveResultMsg::BUSY) {
                    return Ok(Answer::Busy(Duration::from_millis(u64::from(busy.retry_after_ms))));
                }
                return Ok(Answer::Results(answers.to_vec()));
            }
            if gone || sent.elapsed() > self.timeout {
                return Ok(Answer::None);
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
            let mut bad_answers = 0;
            let unserved = Instant::now();
            let answers = loop {
                let answer = self.exchange(&batch).inspect_err(|_| {
                    self.counts.sent += 1;
                    self.counts.errors += 1;
                })?;
                if !matches!(answer, Answer::NotDelivered) {
                    self.counts.sent += 1;
                }
                let pause = match answer {
                    Answer::Results(answers) => match check(chunk, &answers) {
                        Ok(decoded) => break decoded,
                        Err(Bad::Refused(e)) => {
                            self.counts.errors += 1;
                            return Err(e);
                        }
                        Err(Bad::Corrupt(e)) => {
                            // A corrupt answer: said once, counted, and asked again a few times.
                            self.counts.errors += 1;
                            bad_answers += 1;
                            eprintln!("a bad answer from the solver ({e}); sending again");
                            if bad_answers >= MAX_BAD_ANSWERS {
                                return Err(e);
                            }
                            Duration::from_millis(20)
                        }
                    },
                    Answer::NotDelivered if unserved.elapsed() > self.timeout => {
                        // No solver on the bus for as long as an answer may take: none is coming.
                        return Err(SolveError::Unavailable(format!(
                            "no solver has served bus {} for {} s",
                            self.bus.prefix(),
                            self.timeout.as_secs()
                        )));
                    }
                    Answer::NotDelivered => {
                        self.bus.cleanup_dead_nodes();
                        Duration::from_millis(20)
                    }
                    Answer::Busy(retry) => {
                        self.counts.busy += 1;
                        retry
                    }
                    Answer::None => {
                        self.counts.unanswered += 1;
                        eprintln!("the solver did not answer; waiting for it and sending again");
                        self.bus.cleanup_dead_nodes();
                        Duration::from_millis(200)
                    }
                };
                if !self.bus.sleep(pause) {
                    return Err(SolveError::Unavailable("terminated by signal".into()));
                }
            };
            self.counts.answered += 1;
            results.extend(answers);
        }
        Ok(results)
    }
}

/// Answers to one batch that are not what was asked are sent for again this
/// many times, then the solve fails.
const MAX_BAD_ANSWERS: u32 = 3;

/// Why answers were not taken.
pub enum Bad {
    /// The solver said no (an unknown table, out of memory): final.
    Refused(SolveError),
    /// The answers are not what was asked (a count, a table, numbers): asked again.
    Corrupt(SolveError),
}

/// The answers to `chunk`, checked: one per request, each what it asked for
/// (public for the fuzz targets in `fuzz/`).
pub fn check(chunk: &[SolveRequest], answers: &[SolveResultMsg]) -> Result<Vec<SolveResult>, Bad> {
    if answers.len() != chunk.len() {
        return Err(Bad::Corrupt(SolveError::Invalid(format!(
            "the solver sent {} answers for a batch of {}",
            answers.len(),
            chunk.len()
        ))));
    }
    if let Some(e) = answers.iter().find_map(refusal) {
        return Err(Bad::Refused(e));
    }
    // A solver that lost a warm start solves cold (its answer names the cold
    // table): to the robot that is a lost table, as a restarted solver's are.
    for (request, answer) in chunk.iter().zip(answers) {
        if let Some(warm) = request.warm_start
            && answer.table != request.table_id().0
            && answer.table == request.cold().table_id().0
        {
            return Err(Bad::Refused(SolveError::UnknownTable(warm.0)));
        }
    }
    chunk
        .iter()
        .zip(answers)
        .map(|(request, answer)| decode(request, answer).map_err(Bad::Corrupt))
        .collect()
}

/// A request as the wire message the solver decodes (public for the fuzz
/// targets in `fuzz/`, which decode it again).
pub fn encode(r: &SolveRequest) -> Result<SolveRequestMsg, SolveError> {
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

/// The solver's refusal an answer carries, if it is one.
fn refusal(m: &SolveResultMsg) -> Option<SolveError> {
    match m.status {
        SolveResultMsg::OK => None,
        SolveResultMsg::UNKNOWN_TABLE => Some(SolveError::UnknownTable(m.table)),
        SolveResultMsg::OUT_OF_MEMORY => Some(SolveError::OutOfMemory(
            "the solver refused the request (its log says how much it needed)".into(),
        )),
        other => Some(SolveError::Invalid(format!(
            "the solver refused the request (status {other})"
        ))),
    }
}

/// An answer the solver gave (status OK), checked against its request.
fn decode(request: &SolveRequest, m: &SolveResultMsg) -> Result<SolveResult, SolveError> {
    // A request has at most MAX_QUERY states, so an equal count is in bounds.
    let n = m.query_len as usize;
    if n != request.query_states.len() {
        return Err(SolveError::Invalid(format!(
            "{n} answers for {} query states",
            request.query_states.len()
        )));
    }
    // (A cold answer to a warm request was told apart in `check`.)
    if m.table != request.table_id().0 {
        return Err(SolveError::Invalid(format!(
            "the solver answered with table {:016x} for a request of table {:016x}",
            m.table,
            request.table_id().0
        )));
    }
    let finite = m.q[..n].iter().flatten().all(|q| q.is_finite());
    let normalised = m.policy[..n]
        .iter()
        .all(|row| row.iter().all(|p| p.is_finite() && *p >= 0.0) && (row.iter().sum::<f32>() - 1.0).abs() < 1e-3);
    if !finite || !normalised {
        return Err(SolveError::Invalid(
            "the solver's answer is not finite Q and normalised policies".into(),
        ));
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

#[cfg(test)]
mod tests {
    use super::*;

    fn request(warm_start: Option<TableId>) -> SolveRequest {
        SolveRequest {
            robot: 0,
            reward: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            move_cost: 0.1,
            opponent: Opponent::Uniform,
            warm_start,
            tol: 1e-4,
            max_sweeps: 200,
            query_states: vec![7],
        }
    }

    fn answer(r: &SolveRequest) -> SolveResultMsg {
        let mut q = [[0.0; 5]; MAX_QUERY];
        let mut policy = [[0.0; 5]; MAX_QUERY];
        q[0] = [1.0, 2.0, 3.0, 4.0, 5.0];
        policy[0] = [0.2; 5];
        SolveResultMsg {
            schema: SCHEMA_VERSION,
            status: SolveResultMsg::OK,
            table: r.table_id().0,
            sweeps: 3,
            residual: 1e-5,
            cached: 0,
            query_len: 1,
            q,
            policy,
            retry_after_ms: 0,
            reserved: 0,
        }
    }

    fn corrupt(result: Result<Vec<SolveResult>, Bad>) -> bool {
        matches!(result, Err(Bad::Corrupt(_)))
    }

    #[test]
    fn answers_that_are_not_what_was_asked_are_corrupt() {
        let r = request(None);
        assert!(check(std::slice::from_ref(&r), &[answer(&r)]).is_ok());
        // Too few answers, another table, a NaN, a policy that is not a distribution.
        assert!(corrupt(check(std::slice::from_ref(&r), &[])));
        let mut other = answer(&r);
        other.table ^= 1;
        assert!(corrupt(check(std::slice::from_ref(&r), &[other])));
        let mut nan = answer(&r);
        nan.q[0][2] = f32::NAN;
        assert!(corrupt(check(std::slice::from_ref(&r), &[nan])));
        let mut unnormalised = answer(&r);
        unnormalised.policy[0] = [0.5; 5];
        assert!(corrupt(check(std::slice::from_ref(&r), &[unnormalised])));
        let mut count = answer(&r);
        count.query_len = 2;
        assert!(corrupt(check(std::slice::from_ref(&r), &[count])));
        // More than a message can hold is no match either, even for a full
        // request (the count was once clamped to MAX_QUERY first).
        let full = SolveRequest {
            query_states: vec![7; MAX_QUERY],
            ..r.clone()
        };
        let mut over = answer(&full);
        (over.q, over.policy) = ([[1.0; 5]; MAX_QUERY], [[0.2; 5]; MAX_QUERY]);
        over.query_len = MAX_QUERY as u32;
        assert!(check(std::slice::from_ref(&full), &[over]).is_ok());
        over.query_len = 7;
        assert!(corrupt(check(std::slice::from_ref(&full), &[over])));
    }

    #[test]
    fn a_cold_answer_to_a_warm_request_is_a_lost_table_and_refusals_are_final() {
        let warm = request(Some(TableId(42)));
        let cold = answer(&warm.cold());
        assert!(matches!(
            check(std::slice::from_ref(&warm), &[cold]),
            Err(Bad::Refused(SolveError::UnknownTable(42)))
        ));
        let mut refused = answer(&warm);
        refused.status = SolveResultMsg::OUT_OF_MEMORY;
        assert!(matches!(
            check(std::slice::from_ref(&warm), &[refused]),
            Err(Bad::Refused(SolveError::OutOfMemory(_)))
        ));
    }
}
