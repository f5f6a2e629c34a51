//! Action selection: ε-greedy and softmax (Boltzmann), with their schedules.

use rand::{Rng, RngExt};

use crate::QTable;

/// How an exploration parameter changes over the episodes of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Schedule {
    /// The same value in every episode.
    Constant(f64),
    /// From `start` to `end` linearly per episode over the first `fraction` of
    /// the episodes, then `end`.
    Linear { start: f64, end: f64, fraction: f64 },
}

impl Schedule {
    /// The value in episode `episode` (0-based) of `episodes`.
    pub fn value(&self, episode: usize, episodes: usize) -> f64 {
        match *self {
            Schedule::Constant(v) => v,
            Schedule::Linear {
                start,
                end,
                fraction,
            } => {
                let span = fraction * episodes as f64;
                if span <= 0.0 {
                    return end;
                }
                let x = episode as f64 / span;
                if x >= 1.0 {
                    end
                } else {
                    start + (end - start) * x
                }
            }
        }
    }
}

/// The exploration policy π(s, a) derived from Q (SPEC §6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Policy {
    /// With probability ε a uniformly random action, else the greedy one (ties at random).
    EpsilonGreedy(Schedule),
    /// Softmax over Q / τ, with the exponential from a portable implementation.
    Softmax(Schedule),
}

impl Policy {
    /// The schedule of ε or τ.
    pub fn schedule(&self) -> &Schedule {
        match self {
            Policy::EpsilonGreedy(s) | Policy::Softmax(s) => s,
        }
    }

    /// Choose an action in state `s` with parameter `param` (ε or τ).
    #[inline(always)]
    pub fn select<R: Rng>(&self, q: &QTable, s: usize, param: f64, rng: &mut R) -> usize {
        match self {
            Policy::EpsilonGreedy(_) => {
                if param > 0.0 && rng.random::<f64>() < param {
                    rng.random_range(0..q.n_actions())
                } else {
                    q.scan(s).pick(q.row(s), rng)
                }
            }
            Policy::Softmax(_) => softmax(q.row(s), param, rng),
        }
    }
}

/// Sample from softmax(row / τ), shifted by the maximum for stability. Two passes
/// (the total, then the draw) so that rows of any length need no buffer.
fn softmax<R: Rng>(row: &[f64], tau: f64, rng: &mut R) -> usize {
    let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let weight = |v: f64| libm::exp((v - max) / tau);
    let total: f64 = row.iter().map(|&v| weight(v)).sum();
    let mut u = rng.random::<f64>() * total;
    for (i, &v) in row.iter().enumerate() {
        let w = weight(v);
        if u < w {
            return i;
        }
        u -= w;
    }
    row.len() - 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn linear_schedule_reaches_end_at_fraction() {
        let s = Schedule::Linear {
            start: 1.0,
            end: 0.02,
            fraction: 0.8,
        };
        assert_eq!(s.value(0, 2000), 1.0);
        assert!((s.value(800, 2000) - 0.51).abs() < 1e-12);
        assert_eq!(s.value(1600, 2000), 0.02);
        assert_eq!(s.value(1999, 2000), 0.02);
    }

    #[test]
    fn ties_are_broken_at_random_and_only_among_ties() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let row = [0.0, 1.0, 0.5, 1.0, 1.0];
        let mut seen = [0u32; 5];
        for _ in 0..3000 {
            seen[crate::Scan::of(&row).pick(&row, &mut rng)] += 1;
        }
        assert_eq!(seen[0] + seen[2], 0);
        for i in [1, 3, 4] {
            assert!(seen[i] > 800, "{seen:?}");
        }
    }

    #[test]
    fn softmax_prefers_higher_values_and_low_temperature_is_greedy() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let row = [0.0, 1.0];
        let high = (0..4000)
            .filter(|_| softmax(&row, 1.0, &mut rng) == 1)
            .count();
        // e / (1 + e) ≈ 0.731
        assert!((high as f64 / 4000.0 - 0.731).abs() < 0.03, "{high}");
        assert!((0..100).all(|_| softmax(&row, 0.01, &mut rng) == 1));
    }

    #[test]
    fn softmax_draws_from_every_action_of_a_long_row() {
        // The bottleneck's k = 6 has 256 actions: the last must be reachable.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let mut row = vec![0.0; 256];
        row[255] = 5.0;
        let last = (0..1000)
            .filter(|_| softmax(&row, 1.0, &mut rng) == 255)
            .count();
        // e⁵ / (255 + e⁵) ≈ 0.368
        assert!((last as f64 / 1000.0 - 0.368).abs() < 0.05, "{last}");
    }
}
