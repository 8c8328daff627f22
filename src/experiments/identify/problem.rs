//! The least-squares problem as argmin sees it: optimiser coordinates x (see `fit_param`)
//! → residuals r(x), every included axis of every session at every row after the first,
//! simulated − recorded angle in encoder counts of that axis (so both axes weigh alike, and
//! σ reads in counts); the cost for Nelder–Mead is Σ r²; the Jacobian for Gauss–Newton and
//! the covariance is by central differences (each column two simulations of every session,
//! columns in parallel, results in column order: deterministic).
//!
//! Must not: print, or keep state beyond its evaluation counters and the [`Watch`]'s best cost.

use super::fit_param::FitParam;
use super::matrix::Matrix;
use super::open_loop::simulate;
use super::recording::Recording;
use super::IdentifyError;
use crate::model::ParamSet;
use argmin::core::{CostFunction, Jacobian, Operator};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;

/// What a running fit reports after each residual evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct FitProgress {
    /// Residual evaluations so far, over every phase (each simulates every session).
    pub evaluations: usize,
    /// Smallest Σ r² seen so far [counts²].
    pub best_ssr: f64,
    /// Number of parameters being fitted now (it falls when one is left out).
    pub parameters: usize,
}

/// A running fit's observer: its progress callback, its cancel flag and the totals it reports.
pub struct Watch<'a> {
    progress: &'a (dyn Fn(&FitProgress) + Sync),
    cancel: &'a AtomicBool,
    total: AtomicUsize,
    /// Bits of the best Σ r² (an f64; +∞ before the first evaluation).
    best: AtomicU64,
}

impl<'a> Watch<'a> {
    /// Watch with `progress` called after every evaluation and `cancel` checked before each.
    pub fn new(progress: &'a (dyn Fn(&FitProgress) + Sync), cancel: &'a AtomicBool) -> Self {
        Self {
            progress,
            cancel,
            total: AtomicUsize::new(0),
            best: AtomicU64::new(f64::INFINITY.to_bits()),
        }
    }

    /// Whether the cancel flag is set.
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    fn report(&self, ssr: f64, parameters: usize) {
        let evaluations = self.total.fetch_add(1, Ordering::Relaxed) + 1;
        let mut best = f64::from_bits(self.best.load(Ordering::Relaxed));
        // Columns of the Jacobian evaluate in parallel: keep the minimum however they race.
        while ssr < best {
            match self.best.compare_exchange_weak(
                best.to_bits(),
                ssr.to_bits(),
                Ordering::Relaxed,
                Ordering::Relaxed,
            ) {
                Ok(_) => best = ssr,
                Err(now) => best = f64::from_bits(now),
            }
        }
        (self.progress)(&FitProgress {
            evaluations,
            best_ssr: best,
            parameters,
        });
    }
}

/// Central-difference step in optimiser coordinates (0.01 % of a positive parameter).
pub const FD_STEP: f64 = 1e-4;

/// The fit problem: recordings, the start set, the fitted parameters, the axes per recording.
pub struct Problem<'a> {
    /// Recordings fitted.
    pub recs: &'a [Recording],
    /// Start parameter set (everything not fitted keeps its value).
    pub base: &'a ParamSet,
    /// Fitted parameters.
    pub fit: Vec<FitParam>,
    /// Which axes (pitch, yaw) of each recording enter the residual.
    pub axes: &'a [[bool; 2]],
    /// Residual evaluations so far (each simulates every recording).
    pub evaluations: Arc<AtomicUsize>,
    /// Progress and cancel of the fit this problem belongs to.
    pub watch: &'a Watch<'a>,
}

impl Problem<'_> {
    /// The same problem with its own evaluation counter (an argmin run takes its problem).
    pub fn fresh(&self) -> Self {
        Self {
            recs: self.recs,
            base: self.base,
            fit: self.fit.clone(),
            axes: self.axes,
            evaluations: Arc::new(AtomicUsize::new(0)),
            watch: self.watch,
        }
    }

    /// A handle on the evaluation counter that outlives a run that takes the problem.
    pub fn evaluations_handle(&self) -> Arc<AtomicUsize> {
        Arc::clone(&self.evaluations)
    }

    /// The parameter set at coordinates `x`.
    pub fn params_at(&self, x: &[f64]) -> ParamSet {
        let mut set = self.base.clone();
        for (f, xi) in self.fit.iter().zip(x) {
            f.apply(&mut set, f.value_at(*xi));
        }
        set
    }

    /// Every recording's simulated angles at `x` (an invalid set is an error naming the field).
    pub fn responses(&self, x: &[f64]) -> Result<Vec<Vec<[f64; 2]>>, IdentifyError> {
        if self.watch.cancelled() {
            return Err(IdentifyError::Cancelled);
        }
        let set = self.params_at(x);
        set.validate().map_err(IdentifyError::Setting)?;
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let sims: Vec<Vec<[f64; 2]>> = self
            .recs
            .par_iter()
            .map(|r| simulate(r, &set))
            .collect::<Result<_, _>>()?;
        self.watch.report(self.ssr_of(&sims), self.fit.len());
        Ok(sims)
    }

    /// The residual vector at `x` [counts].
    pub fn residuals(&self, x: &[f64]) -> Result<Vec<f64>, IdentifyError> {
        let sims = self.responses(x)?;
        Ok(self.stack(&sims))
    }

    /// Σ r² of [`Problem::stack`]'s vector, in its order (so equal to `ssr(&stack)`).
    fn ssr_of(&self, sims: &[Vec<[f64; 2]>]) -> f64 {
        self.residual_iter(sims).map(|v| v * v).sum()
    }

    /// Stack simulated − recorded of the included axes, rows 1.., in counts.
    pub fn stack(&self, sims: &[Vec<[f64; 2]>]) -> Vec<f64> {
        self.residual_iter(sims).collect()
    }

    /// The elements of [`Problem::stack`], in its order, without building it.
    fn residual_iter<'s>(&'s self, sims: &'s [Vec<[f64; 2]>]) -> impl Iterator<Item = f64> + 's {
        self.recs
            .iter()
            .zip(sims)
            .zip(self.axes)
            .flat_map(|((rec, sim), axes)| {
                (0..2).filter(|a| axes[*a]).flat_map(move |a| {
                    let q = rec.count_rad[a];
                    sim.iter()
                        .zip(&rec.measured_rad)
                        .skip(1)
                        .map(move |(s, m)| (s[a] - m[a]) / q)
                })
            })
    }

    /// Row ranges of the residual vector per session and included axis (each one series of
    /// residuals in time), in [`Problem::stack`] order.
    pub fn series(&self) -> Vec<std::ops::Range<usize>> {
        let mut out = Vec::new();
        let mut at = 0;
        for (rec, axes) in self.recs.iter().zip(self.axes) {
            for used in axes {
                if *used {
                    let n = rec.len().saturating_sub(1);
                    out.push(at..at + n);
                    at += n;
                }
            }
        }
        out
    }

    /// Jacobian ∂r/∂x at `x` by central differences (N × p).
    pub fn jacobian_at(&self, x: &[f64]) -> Result<Matrix, IdentifyError> {
        let cols: Vec<Vec<f64>> = (0..x.len())
            .into_par_iter()
            .map(|j| {
                let mut hi = x.to_vec();
                let mut lo = x.to_vec();
                hi[j] += FD_STEP;
                lo[j] -= FD_STEP;
                let (rh, rl) = (self.residuals(&hi)?, self.residuals(&lo)?);
                Ok(rh
                    .iter()
                    .zip(&rl)
                    .map(|(a, b)| (a - b) / (2.0 * FD_STEP))
                    .collect())
            })
            .collect::<Result<_, IdentifyError>>()?;
        Ok(Matrix::from_columns(&cols))
    }
}

/// Sum of squares of `r`.
pub fn ssr(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    /// Σ r² at x; a candidate that cannot be simulated (invalid, diverged) costs +∞, so
    /// Nelder–Mead moves away from it. Once cancelled every cost is f64::MAX with no
    /// simulation, so the search ends at once (argmin's Nelder–Mead panics on an error from
    /// its first costs), and `fit::optimise` reports the cancel.
    fn cost(&self, x: &Self::Param) -> Result<f64, argmin::core::Error> {
        match self.residuals(x) {
            Ok(r) => Ok(ssr(&r)),
            Err(IdentifyError::Cancelled) => Ok(f64::MAX),
            Err(_) => Ok(f64::INFINITY),
        }
    }
}

impl Operator for Problem<'_> {
    type Param = Vec<f64>;
    type Output = Vec<f64>;

    fn apply(&self, x: &Self::Param) -> Result<Vec<f64>, argmin::core::Error> {
        self.residuals(x)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))
    }
}

impl Jacobian for Problem<'_> {
    type Param = Vec<f64>;
    type Jacobian = Matrix;

    fn jacobian(&self, x: &Self::Param) -> Result<Matrix, argmin::core::Error> {
        self.jacobian_at(x)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))
    }
}
