//! A dense table of action values with visit counts.

/// Q(s, a) for `n_states × n_actions`, with how often each pair was updated.
#[derive(Clone, Debug, PartialEq)]
pub struct QTable {
    n_states: usize,
    n_actions: usize,
    values: Vec<f64>,
    visits: Vec<u32>,
}

impl QTable {
    /// All values zero, no visits.
    pub fn new(n_states: usize, n_actions: usize) -> QTable {
        QTable {
            n_states,
            n_actions,
            values: vec![0.0; n_states * n_actions],
            visits: vec![0; n_states * n_actions],
        }
    }

    /// A table from stored values and visits (row-major by state); `None` when
    /// the lengths do not match the shape.
    pub fn from_parts(n_states: usize, n_actions: usize, values: Vec<f64>, visits: Vec<u32>) -> Option<QTable> {
        let n = n_states.checked_mul(n_actions)?;
        (values.len() == n && visits.len() == n).then_some(QTable {
            n_states,
            n_actions,
            values,
            visits,
        })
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

    /// Q(s, a), to change.
    #[inline]
    pub fn get_mut(&mut self, s: usize, a: usize) -> &mut f64 {
        &mut self.values[s * self.n_actions + a]
    }

    /// Count one update of (s, a).
    #[inline]
    pub fn visit(&mut self, s: usize, a: usize) {
        let v = &mut self.visits[s * self.n_actions + a];
        *v = v.saturating_add(1);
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
        let row = self.row(s);
        let mut m = row[0];
        for &v in &row[1..] {
            if v > m {
                m = v;
            }
        }
        m
    }

    /// The greedy action, ties broken toward the lowest index (evaluation and
    /// rule read-out, SPEC §6).
    pub fn greedy(&self, s: usize) -> usize {
        let row = self.row(s);
        let mut best = 0;
        for (i, &v) in row.iter().enumerate().skip(1) {
            if v > row[best] {
                best = i;
            }
        }
        best
    }

    /// True when no value is NaN or infinite.
    pub fn all_finite(&self) -> bool {
        self.values.iter().all(|v| v.is_finite())
    }
}
