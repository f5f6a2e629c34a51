//! Prioritized sweeping's queue: pairs by priority, highest first, ties to the
//! lower pair index, so that the order of updates is a function of the
//! priorities alone (and a checkpoint need only store them).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A heap entry; entries whose priority is no longer the pair's are stale and skipped.
#[derive(Clone, Copy, Debug)]
struct Entry {
    priority: f64,
    pair: u32,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Entry) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Entry) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Entry) -> Ordering {
        self.priority
            .total_cmp(&other.priority)
            .then_with(|| other.pair.cmp(&self.pair))
    }
}

/// Pairs waiting for an update, each at most once, with its priority.
#[derive(Clone, Debug, Default)]
pub(crate) struct Queue {
    heap: BinaryHeap<Entry>,
    /// Per pair: its priority while queued, else NaN.
    queued: Vec<f64>,
    len: usize,
}

impl PartialEq for Queue {
    fn eq(&self, other: &Queue) -> bool {
        self.entries() == other.entries()
    }
}

impl Queue {
    /// An empty queue over `n_pairs` pairs.
    pub(crate) fn new(n_pairs: usize) -> Queue {
        Queue {
            heap: BinaryHeap::new(),
            queued: vec![f64::NAN; n_pairs],
            len: 0,
        }
    }

    /// Queue `pair` with `priority`, or raise its priority to it if it waits
    /// with a lower one (a higher one stays).
    pub(crate) fn raise(&mut self, pair: usize, priority: f64) {
        let old = self.queued[pair];
        if old >= priority {
            return;
        }
        if old.is_nan() {
            self.len += 1;
        }
        self.queued[pair] = priority;
        self.heap.push(Entry {
            priority,
            pair: pair as u32,
        });
        // Stale entries are harmless but take memory: drop them now and then.
        if self.heap.len() > 4 * self.len + 64 {
            self.heap
                .retain(|e| self.queued[e.pair as usize] == e.priority);
        }
    }

    /// The pair of highest priority (lowest index on ties), taken off the queue.
    pub(crate) fn pop(&mut self) -> Option<usize> {
        while let Some(e) = self.heap.pop() {
            let pair = e.pair as usize;
            if self.queued[pair] == e.priority {
                self.queued[pair] = f64::NAN;
                self.len -= 1;
                return Some(pair);
            }
        }
        None
    }

    /// Queued pairs and their priorities, by ascending pair.
    pub(crate) fn entries(&self) -> Vec<(usize, f64)> {
        self.queued
            .iter()
            .enumerate()
            .filter(|(_, p)| !p.is_nan())
            .map(|(i, &p)| (i, p))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn highest_first_ties_to_the_lower_pair_and_raises_keep_the_maximum() {
        let mut q = Queue::new(10);
        q.raise(7, 1.0);
        q.raise(3, 1.0);
        q.raise(5, 2.0);
        q.raise(5, 0.5); // lower: stays at 2
        q.raise(9, 0.1);
        q.raise(9, 3.0); // higher: raised
        assert_eq!(q.entries(), vec![(3, 1.0), (5, 2.0), (7, 1.0), (9, 3.0)]);
        let order: Vec<usize> = std::iter::from_fn(|| q.pop()).collect();
        assert_eq!(order, vec![9, 5, 3, 7]);
        assert!(q.entries().is_empty());
    }

    #[test]
    fn the_order_depends_only_on_the_entries() {
        // Many raises leave stale entries; a queue rebuilt from the entries pops the same.
        let mut q = Queue::new(50);
        for k in 0..2000u32 {
            let pair = (k * 7919 % 50) as usize;
            q.raise(pair, f64::from(k % 13) * 0.25);
            if k % 5 == 0 {
                q.pop();
            }
        }
        let mut fresh = Queue::new(50);
        for (pair, p) in q.entries() {
            fresh.raise(pair, p);
        }
        let a: Vec<usize> = std::iter::from_fn(|| q.pop()).collect();
        let b: Vec<usize> = std::iter::from_fn(|| fresh.pop()).collect();
        assert_eq!(a, b);
        assert!(!a.is_empty());
    }
}
