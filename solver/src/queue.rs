//! The solver process's waiting line: batches from many clients, bounded,
//! and served round-robin by client, so a client that sends often cannot
//! starve one that sends rarely.

use std::collections::VecDeque;

/// Items queued per client key `K`, taken one client at a time in turn.
pub struct FairQueue<K, T> {
    /// Clients with something waiting, in serving order.
    clients: VecDeque<(K, VecDeque<T>)>,
    len: usize,
    capacity: usize,
}

impl<K: PartialEq, T> FairQueue<K, T> {
    /// A queue holding at most `capacity` items in all.
    pub fn new(capacity: usize) -> FairQueue<K, T> {
        FairQueue {
            clients: VecDeque::new(),
            len: 0,
            capacity,
        }
    }

    /// Items waiting.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing waits.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Queues `item` behind `client`'s earlier ones; gives it back when full.
    pub fn push(&mut self, client: K, item: T) -> Result<(), T> {
        if self.len >= self.capacity {
            return Err(item);
        }
        match self.clients.iter_mut().find(|(k, _)| *k == client) {
            Some((_, items)) => items.push_back(item),
            None => self.clients.push_back((client, VecDeque::from([item]))),
        }
        self.len += 1;
        Ok(())
    }

    /// The next client's oldest item; that client then goes to the back.
    pub fn pop(&mut self) -> Option<T> {
        let (client, mut items) = self.clients.pop_front()?;
        let item = items.pop_front();
        if !items.is_empty() {
            self.clients.push_back((client, items));
        }
        self.len -= 1;
        item
    }
}

/// A batch waiting in the solver process's queue, as its round schedule sees it.
pub trait Queued {
    /// The client that sent it, whose turn it takes.
    type Client: PartialEq;
    /// Its client.
    fn client(&self) -> Self::Client;
    /// Whether its client is still there to take the answer.
    fn connected(&self) -> bool;
    /// How many of its requests are not answered yet.
    fn pending(&self) -> usize;
    /// Whether its solves paused in an earlier round, to go on in this one.
    fn resumed(&self) -> bool;
}

/// One round taken from the queue.
pub struct Round<T> {
    /// The batches to solve together now.
    pub batches: Vec<T>,
    /// Batches whose clients left while they waited: their solves are abandoned.
    pub gone: Vec<T>,
}

/// Takes the next round from `queue`: one batch per client in turn until
/// the round holds `max_requests` requests (a batch counts at least one).
/// Paused solves go on only in a round of their own, so a new batch is
/// never held behind them for longer than the round in progress: when both
/// kinds come out, the paused go back in line (into the room their taking
/// made; were there none, among the `gone`).
pub fn next_round<T: Queued>(queue: &mut FairQueue<T::Client, T>, max_requests: usize) -> Round<T> {
    let (mut batches, mut gone) = (Vec::new(), Vec::new());
    let mut requests = 0;
    while requests < max_requests
        && let Some(batch) = queue.pop()
    {
        if !batch.connected() {
            gone.push(batch);
            continue;
        }
        requests += batch.pending().max(1);
        batches.push(batch);
    }
    if batches.iter().any(|b| !b.resumed()) && batches.iter().any(Queued::resumed) {
        let (fresh, resumed): (Vec<T>, Vec<T>) = batches.into_iter().partition(|b| !b.resumed());
        for batch in resumed {
            if let Err(batch) = queue.push(batch.client(), batch) {
                gone.push(batch);
            }
        }
        batches = fresh;
    }
    Round { batches, gone }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A batch of `requests` from `client`.
    #[derive(Debug, PartialEq)]
    struct Batch {
        client: char,
        requests: usize,
        connected: bool,
        resumed: bool,
    }

    impl Queued for Batch {
        type Client = char;
        fn client(&self) -> char {
            self.client
        }
        fn connected(&self) -> bool {
            self.connected
        }
        fn pending(&self) -> usize {
            self.requests
        }
        fn resumed(&self) -> bool {
            self.resumed
        }
    }

    fn batch(client: char, requests: usize) -> Batch {
        Batch {
            client,
            requests,
            connected: true,
            resumed: false,
        }
    }

    fn queue(batches: Vec<Batch>) -> FairQueue<char, Batch> {
        let mut q = FairQueue::new(16);
        for b in batches {
            q.push(b.client, b).unwrap();
        }
        q
    }

    #[test]
    fn a_round_takes_clients_in_turn_up_to_its_size() {
        let mut q = queue(vec![batch('a', 3), batch('a', 3), batch('b', 1), batch('c', 0)]);
        let round = next_round(&mut q, 5);
        let clients: Vec<char> = round.batches.iter().map(|b| b.client).collect();
        assert_eq!(
            clients,
            ['a', 'b', 'c'],
            "one batch per client, an empty one counting one"
        );
        assert_eq!(q.len(), 1, "a's second batch waits for the next round");
        let round = next_round(&mut q, 2);
        assert_eq!(
            round.batches,
            [batch('a', 3)],
            "a batch larger than the round still goes"
        );
    }

    #[test]
    fn batches_of_clients_that_left_are_given_up() {
        let left = Batch {
            connected: false,
            ..batch('a', 2)
        };
        let mut q = queue(vec![left, batch('b', 1)]);
        let round = next_round(&mut q, 10);
        assert_eq!(round.batches, [batch('b', 1)]);
        assert_eq!(round.gone.len(), 1);
    }

    #[test]
    fn paused_solves_go_on_only_in_a_round_of_their_own() {
        let paused = |c| Batch {
            resumed: true,
            ..batch(c, 4)
        };
        let mut q = queue(vec![paused('a'), batch('b', 1)]);
        let round = next_round(&mut q, 10);
        assert_eq!(
            round.batches,
            [batch('b', 1)],
            "the new batch is not held behind a paused one"
        );
        assert_eq!(q.len(), 1, "the paused one is back in line");
        let round = next_round(&mut q, 10);
        assert_eq!(round.batches, [paused('a')]);
    }

    #[test]
    fn clients_take_turns_and_a_full_queue_refuses() {
        let mut q = FairQueue::new(5);
        for item in ["a1", "a2", "a3"] {
            q.push('a', item).unwrap();
        }
        q.push('b', "b1").unwrap();
        q.push('c', "c1").unwrap();
        assert_eq!(q.push('c', "c2"), Err("c2"));
        let order: Vec<_> = std::iter::from_fn(|| q.pop()).collect();
        assert_eq!(order, ["a1", "b1", "c1", "a2", "a3"]);
        assert!(q.is_empty());
    }
}
