//! A dense table of action values with visit counts, which keeps every
//! state's maximum, first greedy action and number of ties up to date as
//! values change, so that neither the greedy choice nor the bootstrap target
//! has to scan a row.

use rand::{Rng, RngExt};

/// The maximum of a row of Q, the first action reaching it, and how many actions tie at it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scan {
    pub best: f64,
    pub first: usize,
    pub ties: u32,
}

impl Scan {
    /// Scan `row` (which must not be empty and holds no NaN).
    #[inline]
    pub fn of(row: &[f64]) -> Scan {
        // Four independent running maxima, then one pass that counts ties:
        // no data-dependent branches, so the loops vectorise.
        let mut lanes = [f64::NEG_INFINITY; 4];
        let chunks = row.chunks_exact(4);
        let rest = chunks.remainder();
        for c in chunks {
            for k in 0..4 {
                lanes[k] = if c[k] > lanes[k] { c[k] } else { lanes[k] };
            }
        }
        let mut best = lanes[0].max(lanes[1]).max(lanes[2].max(lanes[3]));
        for &v in rest {
            best = if v > best { v } else { best };
        }
        let ties = row.iter().map(|&v| (v == best) as u32).sum();
        let first = row.iter().position(|&v| v == best).unwrap_or(0);
        Scan { best, first, ties }
    }

    /// The greedy action of the scanned row, ties broken uniformly at random
    /// (a random draw only when there is a tie).
    #[inline]
    pub fn pick<R: Rng>(&self, row: &[f64], rng: &mut R) -> usize {
        if self.ties == 1 {
            return self.first;
        }
        let mut k = rng.random_range(0..self.ties);
        for (i, &v) in row.iter().enumerate().skip(self.first) {
            if v == self.best {
                if k == 0 {
                    return i;
                }
                k -= 1;
            }
        }
        self.first
    }
}

/// Q(s, a) for `n_states × n_actions`, with how often each pair was updated.
#[derive(Clone, Debug)]
pub struct QTable {
    n_states: usize,
    n_actions: usize,
    values: Vec<f64>,
    visits: Vec<u32>,
    /// Per state: max_a Q(s, a).
    best: Vec<f64>,
    /// Per state: the lowest action index reaching the maximum.
    first: Vec<u32>,
    /// Per state: how many actions reach the maximum.
    ties: Vec<u32>,
    /// Per state: an upper bound of the values of every action but `first`
    /// (equal to the maximum when there are ties). While the greedy action's
    /// value stays above it, the greedy action stays the unique maximum and no
    /// row needs scanning.
    bound: Vec<f64>,
}

impl PartialEq for QTable {
    /// Tables are equal when their shapes, values and visits are (the caches follow from them).
    fn eq(&self, other: &QTable) -> bool {
        self.n_states == other.n_states
            && self.n_actions == other.n_actions
            && self.values == other.values
            && self.visits == other.visits
    }
}

impl QTable {
    /// All values zero, no visits.
    pub fn new(n_states: usize, n_actions: usize) -> QTable {
        QTable::filled(n_states, n_actions, 0.0)
    }

    /// All values `v`, no visits.
    pub fn filled(n_states: usize, n_actions: usize, v: f64) -> QTable {
        QTable::from_parts(
            n_states,
            n_actions,
            vec![v; n_states * n_actions],
            vec![0; n_states * n_actions],
        )
        .unwrap_or_else(|| QTable::empty(n_actions))
    }

    fn empty(n_actions: usize) -> QTable {
        QTable {
            n_states: 0,
            n_actions,
            values: vec![],
            visits: vec![],
            best: vec![],
            first: vec![],
            ties: vec![],
            bound: vec![],
        }
    }

    /// A table from stored values and visits (row-major by state); `None` when
    /// the lengths do not match the shape or there are no actions.
    pub fn from_parts(
        n_states: usize,
        n_actions: usize,
        values: Vec<f64>,
        visits: Vec<u32>,
    ) -> Option<QTable> {
        let n = n_states.checked_mul(n_actions)?;
        if n_actions == 0 || values.len() != n || visits.len() != n {
            return None;
        }
        let mut q = QTable {
            n_states,
            n_actions,
            values,
            visits,
            best: vec![0.0; n_states],
            first: vec![0; n_states],
            ties: vec![0; n_states],
            bound: vec![0.0; n_states],
        };
        for s in 0..n_states {
            q.rescan(s);
        }
        Some(q)
    }

    /// Recompute the state's maximum, first greedy action, ties and bound in
    /// one pass over its row (the bound exact: the largest value of the others).
    fn rescan(&mut self, s: usize) {
        let row = &self.values[s * self.n_actions..(s + 1) * self.n_actions];
        let (mut best, mut first, mut ties, mut second) =
            (f64::NEG_INFINITY, 0usize, 0u32, f64::NEG_INFINITY);
        for (j, &v) in row.iter().enumerate() {
            if v > best {
                second = best;
                best = v;
                first = j;
                ties = 1;
            } else if v == best {
                ties += 1;
            } else if v > second {
                second = v;
            }
        }
        self.best[s] = best;
        self.first[s] = first as u32;
        self.ties[s] = ties;
        self.bound[s] = if ties > 1 { best } else { second };
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The values of state `s`, by action.
    #[inline]
    pub fn row(&self, s: usize) -> &[f64] {
        &self.values[s * self.n_actions..(s + 1) * self.n_actions]
    }

    /// Q(s, a).
    #[inline]
    pub fn get(&self, s: usize, a: usize) -> f64 {
        self.values[s * self.n_actions + a]
    }

    /// Set Q(s, a), keeping the state's maximum, first greedy action and ties current.
    #[inline(always)]
    pub fn set(&mut self, s: usize, a: usize, v: f64) {
        let i = s * self.n_actions + a;
        let old = self.values[i];
        self.values[i] = v;
        let best = self.best[s];
        let unique_max = self.ties[s] == 1 && self.first[s] as usize == a;
        if v > best {
            if !unique_max {
                // The old maximum is now among the others.
                self.bound[s] = best;
            }
            self.best[s] = v;
            self.first[s] = a as u32;
            self.ties[s] = 1;
        } else if old == best {
            // `a` was one of the maxima and did not rise.
            if v == best {
                return;
            }
            if unique_max {
                if v > self.bound[s] {
                    self.best[s] = v;
                } else {
                    self.rescan(s);
                }
            } else {
                // Another action still holds the maximum; the bound (the maximum) stays valid.
                self.ties[s] -= 1;
                if self.first[s] as usize == a {
                    let row = self.row(s);
                    let next = (a + 1..self.n_actions)
                        .find(|&j| row[j] == best)
                        .unwrap_or(a);
                    self.first[s] = next as u32;
                }
            }
        } else if v == best {
            self.ties[s] += 1;
            if (a as u32) < self.first[s] {
                self.first[s] = a as u32;
            }
            self.bound[s] = best;
        } else if v > self.bound[s] {
            self.bound[s] = v;
        }
    }

    /// Count one update of (s, a); returns the new count.
    #[inline]
    pub fn visit(&mut self, s: usize, a: usize) -> u32 {
        let v = &mut self.visits[s * self.n_actions + a];
        *v = v.saturating_add(1);
        *v
    }

    /// How often (s, a) was updated.
    pub fn visits(&self, s: usize, a: usize) -> u32 {
        self.visits[s * self.n_actions + a]
    }

    /// How often any action was updated in state `s`.
    pub fn state_visits(&self, s: usize) -> u64 {
        self.visits[s * self.n_actions..(s + 1) * self.n_actions]
            .iter()
            .map(|v| *v as u64)
            .sum()
    }

    /// max_a Q(s, a).
    #[inline]
    pub fn max(&self, s: usize) -> f64 {
        self.best[s]
    }

    /// The greedy action, ties broken toward the lowest index (evaluation and
    /// rule read-out, SPEC §6).
    #[inline]
    pub fn greedy(&self, s: usize) -> usize {
        self.first[s] as usize
    }

    /// The maximum, first greedy action and ties of state `s`.
    #[inline]
    pub fn scan(&self, s: usize) -> Scan {
        Scan {
            best: self.best[s],
            first: self.first[s] as usize,
            ties: self.ties[s],
        }
    }

    /// Every value, row-major by state.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Every visit count, row-major by state.
    pub fn all_visits(&self) -> &[u32] {
        &self.visits
    }

    /// True when no value is NaN or infinite.
    pub fn all_finite(&self) -> bool {
        self.values.iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The kept maximum, first action and ties always equal a fresh scan.
    #[test]
    fn caches_follow_every_update() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        let mut q = QTable::new(3, 5);
        for _ in 0..20_000 {
            let s = rng.random_range(0..3);
            let a = rng.random_range(0..5);
            // Few distinct values, so that ties come and go; sometimes fractions.
            let v = rng.random_range(0..4) as f64
                + if rng.random_bool(0.3) {
                    rng.random::<f64>()
                } else {
                    0.0
                };
            q.set(s, a, v);
            let fresh = Scan::of(q.row(s));
            assert_eq!(q.scan(s), fresh, "row {:?}", q.row(s));
            let mut others = q
                .row(s)
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != fresh.first);
            assert!(
                others.all(|(_, &x)| x <= q.bound[s]),
                "bound {} of row {:?}",
                q.bound[s],
                q.row(s)
            );
        }
    }
}
