//! Decided or noise? Per (s, a), how far Q(s, a) could be from where its
//! targets point, and per state whether the greedy action's lead over the
//! runner-up is larger than that. Bookkeeping beside the learner: nothing here
//! changes a value or draws a random number. The formulas are on [`PairStats`].

use serde::{Deserialize, Serialize};

/// The running moments of one pair's targets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    /// Mean of the targets so far.
    pub mean: f64,
    /// Sum of squared deviations from the mean (Welford's M₂).
    pub m2: f64,
    /// Σ wᵢ² of the weights the step sizes gave the targets.
    pub w2: f64,
}

impl Moments {
    /// Add the `n`-th target `y` (n ≥ 1), given the squares ((1 − α)², α²) of
    /// its step size's complement and of the step size.
    #[inline(always)]
    pub(crate) fn push(&mut self, n: u32, y: f64, (keep2, alpha2): (f64, f64)) {
        let d = y - self.mean;
        self.mean += d / f64::from(n);
        self.m2 += d * (y - self.mean);
        self.w2 = keep2 * self.w2 + alpha2;
    }
}

/// ((1 − α)², α²), what [`Moments::push`] takes of a step size.
#[inline(always)]
pub(crate) fn squares(alpha: f64) -> (f64, f64) {
    let keep = 1.0 - alpha;
    (keep * keep, alpha * alpha)
}

/// What is known of one Q(s, a): from its targets (model-free learners) or from
/// the model's one-step backed-up value (model-based learners, formula on
/// [`crate::Model`]).
///
/// A model-free update Q ← (1 − αₙ) Q + αₙ yₙ makes Q, after n updates, a
/// weighted sum Σᵢ wᵢ yᵢ of its targets (plus what is left of q_init), with
/// wᵢ = αᵢ Πₖ₌ᵢ₊₁..ₙ (1 − αₖ). Were the targets independent with variance σ²,
/// Q would vary by σ² Σᵢ wᵢ². So the standard error of Q(s, a) is taken as
/// `se = sd × √(Σ wᵢ²)`, with sd the sample standard deviation of the pair's
/// targets (Welford's running variance, n − 1 in the denominator) and Σ wᵢ²
/// kept by the recursion Sₙ = (1 − αₙ)² Sₙ₋₁ + αₙ² (S₀ = 0). For constant α,
/// Sₙ → α / (2 − α); for αₙ = 1/n, Sₙ = 1/n and se is the textbook sd / √n.
/// The targets are not independent (they bootstrap from a Q that is itself
/// moving), so this is the noise the pair's own sampling leaves, not a bound
/// on every error.
///
/// Which targets: the one-step target of the pair updated by each real step
/// (Q-learning, Dyna-Q's and prioritized sweeping's real step: r + γ maxₐ′ Q(s′, a′);
/// SARSA: r + γ Q(s′, a′) with the next action; Expected SARSA: the policy's
/// expectation; Double Q: the target of the table updated; Q(λ): r + γ maxₐ′ Q(s′, a′),
/// though its traces move the pair by later errors too; Monte Carlo: the
/// return that followed the step, bootstrapped past the time limit). For Double Q the se
/// is √2 too large at most: each table is a weighted sum of about half the
/// targets, and the table read is their mean.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairStats {
    /// Targets seen (real updates of the pair).
    pub n: u32,
    /// Model-free: the mean of the targets. Model-based: the backed-up value
    /// B(s, a) = r̄ + γ Σₛ′ p̂(s′) maxₐ′ Q(s′, a′). 0 when n = 0.
    pub mean: f64,
    /// The sample standard deviation of the targets (model-based: of
    /// rᵢ + γ maxₐ′ Q(s′ᵢ, a′) over the stored transitions, with today's Q);
    /// infinite when n < 2.
    pub sd: f64,
    /// Σ wᵢ² of the targets' weights (model-based: 1/n, the weights of a mean).
    pub sum_w2: f64,
    /// The standard error of Q(s, a): model-free, sd × √(Σ wᵢ²); model-based,
    /// √(sd² / n + (Q(s, a) − B(s, a))²) (see [`crate::Model`]). Infinite when n < 2.
    pub se: f64,
}

impl PairStats {
    /// From a pair's count and moments.
    pub(crate) fn of(n: u32, m: &Moments) -> PairStats {
        let sd = if n >= 2 {
            (m.m2.max(0.0) / f64::from(n - 1)).sqrt()
        } else {
            f64::INFINITY
        };
        PairStats {
            n,
            mean: m.mean,
            sd,
            sum_w2: m.w2,
            // Not ∞ × 0 for a pair never updated.
            se: if n >= 2 {
                sd * m.w2.sqrt()
            } else {
                f64::INFINITY
            },
        }
    }
}

/// Whether a state's greedy choice is decided: its lead over the runner-up
/// exceeds twice the standard error of their difference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// The greedy action (lowest index on ties).
    pub greedy: usize,
    /// The best other action (lowest index on ties).
    pub runner_up: usize,
    /// Q(s, greedy) − Q(s, runner-up) ≥ 0.
    pub margin: f64,
    /// The standard error of Q(s, greedy).
    pub se_greedy: f64,
    /// The standard error of Q(s, runner-up).
    pub se_runner_up: f64,
    /// margin > 2 √(se_greedy² + se_runner_up²). Never when either se is
    /// infinite (a pair with fewer than two targets).
    pub decided: bool,
}

impl Decision {
    /// The decision between `greedy` and `runner_up` given their values and stats.
    pub(crate) fn of(
        (greedy, q_best, se_best): (usize, f64, f64),
        (runner_up, q_next, se_next): (usize, f64, f64),
    ) -> Decision {
        let margin = q_best - q_next;
        let bar = 2.0 * (se_best * se_best + se_next * se_next).sqrt();
        Decision {
            greedy,
            runner_up,
            margin,
            se_greedy: se_best,
            se_runner_up: se_next,
            decided: bar.is_finite() && margin > bar,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welford_matches_the_two_pass_moments() {
        let ys = [3.0, -1.5, 2.25, 8.0, 0.0, 4.5, -2.0];
        let mut m = Moments::default();
        for (i, &y) in ys.iter().enumerate() {
            m.push(i as u32 + 1, y, squares(0.3));
        }
        let n = ys.len() as f64;
        let mean = ys.iter().sum::<f64>() / n;
        let var = ys.iter().map(|y| (y - mean) * (y - mean)).sum::<f64>() / (n - 1.0);
        let st = PairStats::of(ys.len() as u32, &m);
        assert!((st.mean - mean).abs() < 1e-12);
        assert!((st.sd - var.sqrt()).abs() < 1e-12);
        assert!((st.se - st.sd * st.sum_w2.sqrt()).abs() < 1e-15);
        assert_eq!(PairStats::of(1, &m).se, f64::INFINITY);
        assert_eq!(PairStats::of(0, &Moments::default()).se, f64::INFINITY);
    }

    #[test]
    fn a_tie_or_an_unknown_error_is_not_decided() {
        assert!(!Decision::of((0, 1.0, 0.0), (1, 1.0, 0.0)).decided);
        assert!(!Decision::of((0, 5.0, f64::INFINITY), (1, 0.0, 0.1)).decided);
        assert!(Decision::of((0, 1.0, 0.3), (1, 0.0, 0.3)).decided);
        // 2 √(0.36 + 0.36) ≈ 1.697
        assert!(!Decision::of((0, 1.0, 0.6), (1, 0.0, 0.6)).decided);
    }
}
