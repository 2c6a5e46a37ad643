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

#[cfg(test)]
mod tests {
    use super::*;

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
