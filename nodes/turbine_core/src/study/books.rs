//! One turbine's books as the energy accountant keeps them from the per-sample energy messages,
//! and the study assembled from them. The same objects serve the live accountant (over DDS) and
//! the analysis of a recorded bag, so both give the same report.

use thiserror::Error;

use crate::accounting::{EnergyLedger, LedgerError};
use crate::model::regime::Regime;
use crate::model::turbine::{ModelError, Turbine};
use crate::monitor::{Alarm, Estimate};
use crate::study::graph::SampleSummary;
use crate::study::{DynamicStats, GammaRun, Method, Study, StudyError, run_gamma};
use crate::wind::Series;

/// What a plant reports for one wind sample (a `turbine_msgs/msg/SampleEnergy`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleRecord {
    /// Wind sample, 0-based.
    pub sequence: u64,
    /// False for a missing sample.
    pub valid: bool,
    /// Regime of a valid sample.
    pub regime: Option<Regime>,
    /// ∫ −ω_M m_M dt over the sample \[J\].
    pub energy_j: f64,
    /// γ of the plant.
    pub gamma: f64,
    /// Control periods integrated (dynamic method).
    pub control_steps: u64,
    /// Simulated time skipped by fast-forward \[s\].
    pub fast_forwarded_s: f64,
    /// Whether the loop had settled at the end of the sample.
    pub settled: bool,
}

/// Why a turbine's records do not add up.
#[derive(Debug, Error, PartialEq)]
pub enum BooksError {
    /// Lost, repeated or missing samples.
    #[error("turbine {turbine}: {source}")]
    Ledger {
        /// Namespace of the turbine.
        turbine: String,
        /// The ledger's finding.
        source: LedgerError,
    },
    /// A valid sample without a regime.
    #[error("turbine {turbine}: sample {sequence} has no regime")]
    NoRegime {
        /// Namespace of the turbine.
        turbine: String,
        /// The sample.
        sequence: u64,
    },
    /// The energy is not a finite number.
    #[error("turbine {turbine}: sample {sequence} has energy {energy_j} J")]
    BadEnergy {
        /// Namespace of the turbine.
        turbine: String,
        /// The sample.
        sequence: u64,
        /// The value.
        energy_j: f64,
    },
    /// γ changed during the run.
    #[error("turbine {turbine}: gamma changed from {from} to {to} at sample {sequence}")]
    GammaChanged {
        /// Namespace of the turbine.
        turbine: String,
        /// γ so far.
        from: f64,
        /// The new γ.
        to: f64,
        /// The sample.
        sequence: u64,
    },
    /// No valid sample, so no γ.
    #[error("turbine {0}: no valid sample")]
    NoValidSample(String),
    /// The model rejected the γ.
    #[error("turbine {turbine}: {source}")]
    Model {
        /// Namespace of the turbine.
        turbine: String,
        /// The model's error.
        source: ModelError,
    },
    /// The in-process γ = 1 reference failed.
    #[error("the gamma = 1 reference: {0}")]
    Reference(#[from] StudyError),
    /// No turbine at all.
    #[error("no turbine to account")]
    NoTurbine,
}

/// One turbine's books: energy by regime, exactly once per sample, and the dynamic counters.
#[derive(Clone, Debug)]
pub struct TurbineBooks {
    name: String,
    method: Method,
    ledger: EnergyLedger,
    gamma: Option<f64>,
    stats: DynamicStats,
    previous_valid: bool,
}

impl TurbineBooks {
    /// Empty books of turbine `name` (its namespace) for a study by `method`.
    pub fn new(name: &str, method: Method) -> Self {
        TurbineBooks {
            name: name.to_string(),
            method,
            ledger: EnergyLedger::new(),
            gamma: None,
            stats: DynamicStats::default(),
            previous_valid: false,
        }
    }

    /// Books one sample's record (the next in sequence, or an error).
    #[inline]
    pub fn record(&mut self, r: &SampleRecord) -> Result<(), BooksError> {
        let ledger_err = |source| BooksError::Ledger {
            turbine: self.name.clone(),
            source,
        };
        if r.valid {
            let regime = r.regime.ok_or_else(|| BooksError::NoRegime {
                turbine: self.name.clone(),
                sequence: r.sequence,
            })?;
            if !r.energy_j.is_finite() {
                return Err(BooksError::BadEnergy {
                    turbine: self.name.clone(),
                    sequence: r.sequence,
                    energy_j: r.energy_j,
                });
            }
            match self.gamma {
                Some(g) if g != r.gamma => {
                    return Err(BooksError::GammaChanged {
                        turbine: self.name.clone(),
                        from: g,
                        to: r.gamma,
                        sequence: r.sequence,
                    });
                }
                _ => {}
            }
            self.ledger
                .record(r.sequence, regime, r.energy_j / 3600.0)
                .map_err(ledger_err)?;
            self.gamma = Some(r.gamma);
            if self.method == Method::Dynamic {
                self.stats.control_steps += r.control_steps;
                self.stats.fast_forwarded_s += r.fast_forwarded_s;
                self.stats.unsettled_samples += u64::from(!r.settled);
                self.stats.restarts += u64::from(!self.previous_valid);
            }
        } else {
            self.ledger.record_missing(r.sequence).map_err(ledger_err)?;
        }
        self.previous_valid = r.valid;
        Ok(())
    }

    /// The turbine's namespace.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The ledger so far.
    pub fn ledger(&self) -> &EnergyLedger {
        &self.ledger
    }

    /// γ, once a valid sample was booked.
    pub fn gamma(&self) -> Option<f64> {
        self.gamma
    }

    /// The dynamic counters so far.
    pub fn stats(&self) -> DynamicStats {
        self.stats
    }

    /// The finished run, checking that all `total` samples were booked.
    pub fn run(&self, turbine: &Turbine, total: u64) -> Result<GammaRun, BooksError> {
        self.ledger
            .finish(total)
            .map_err(|source| BooksError::Ledger {
                turbine: self.name.clone(),
                source,
            })?;
        let gamma = self
            .gamma
            .ok_or_else(|| BooksError::NoValidSample(self.name.clone()))?;
        Ok(GammaRun {
            operating_point: turbine.operating_point(gamma).map_err(|source| {
                BooksError::Model {
                    turbine: self.name.clone(),
                    source,
                }
            })?,
            energy_by_regime_wh: self.ledger.by_regime_wh(),
            dynamic: (self.method == Method::Dynamic).then_some(self.stats),
        })
    }
}

/// What the monitor's books need of a plant's sample energy: the true torque deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleTruth {
    /// Wind sample.
    pub sequence: u64,
    /// Simulated time at its end [Unix s].
    pub end_time: f64,
    /// False for a missing sample.
    pub valid: bool,
    /// Mean m_M / m_M,ref over its periods with torque (0: none).
    pub torque_factor: f64,
}

/// One sample of the monitor's books: the estimate after it against the truth.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MonitorPoint {
    /// Simulated time at the end of the sample [Unix s].
    pub time: f64,
    /// γ̂ after the sample.
    pub gamma_hat: f64,
    /// Its standard deviation.
    pub gamma_std: f64,
    /// The true mean m_M / m_M,ref of the sample (0: no torque).
    pub torque_factor: f64,
}

/// The torque monitor's findings over a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MonitorResult {
    /// The last estimate.
    pub gamma_hat: f64,
    /// Its standard deviation.
    pub gamma_std: f64,
    /// RMS of γ̂ (after each sample) − the sample's true torque factor, over the samples whose
    /// measurements updated the estimate; `None` without any.
    pub gamma_hat_rms_error: Option<f64>,
    /// Every alarm raised.
    pub alarms: Vec<Alarm>,
    /// Per valid sample: estimate and truth (for figures).
    pub series: Vec<MonitorPoint>,
}

/// The monitor's books, kept by the accountant from the monitor's per-sample summaries and the
/// plant's sample energies (and in-process from the same objects).
#[derive(Clone, Debug, Default)]
pub struct MonitorBooks {
    result: MonitorResult,
    squared_error: f64,
    counted: u64,
}

impl MonitorBooks {
    /// Books one sample: the plant's truth and the monitor's summary of the same sample.
    pub fn record(&mut self, truth: &SampleTruth, summary: &SampleSummary) {
        self.book(truth, &summary.estimate, summary.updates, &summary.alarms);
    }

    /// As [`MonitorBooks::record`], from the parts of the summary: the estimate after the
    /// sample, the measurements that updated it, the alarms raised during it.
    #[inline]
    pub fn book(&mut self, truth: &SampleTruth, e: &Estimate, updates: u32, alarms: &[Alarm]) {
        self.result.gamma_hat = e.gamma_hat;
        self.result.gamma_std = e.gamma_std;
        self.result.alarms.extend_from_slice(alarms);
        if truth.valid {
            self.result.series.push(MonitorPoint {
                time: truth.end_time,
                gamma_hat: e.gamma_hat,
                gamma_std: e.gamma_std,
                torque_factor: truth.torque_factor,
            });
        }
        if truth.valid && updates > 0 && truth.torque_factor > 0.0 {
            let d = e.gamma_hat - truth.torque_factor;
            self.squared_error += d * d;
            self.counted += 1;
        }
    }

    /// Books for a run of `samples` wind samples (the series' points are allocated once).
    pub fn with_capacity(samples: usize) -> Self {
        MonitorBooks {
            result: MonitorResult {
                series: Vec::with_capacity(samples),
                ..MonitorResult::default()
            },
            ..MonitorBooks::default()
        }
    }

    /// As [`MonitorBooks::result`], without copying the series.
    pub fn into_result(self) -> MonitorResult {
        MonitorResult {
            gamma_hat_rms_error: self.rms_error(),
            ..self.result
        }
    }

    fn rms_error(&self) -> Option<f64> {
        (self.counted > 0).then(|| (self.squared_error / self.counted as f64).sqrt())
    }

    /// The findings so far.
    pub fn result(&self) -> MonitorResult {
        MonitorResult {
            gamma_hat_rms_error: self.rms_error(),
            ..self.result.clone()
        }
    }
}

/// Where the γ = 1 reference of a study came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReferenceSource {
    /// One of the accounted turbines has γ = 1.
    Accounted,
    /// Computed in-process (same model, data and method).
    InProcess,
}

impl ReferenceSource {
    /// As the report's `execution.reference` says it (`graph` for an accounted turbine).
    pub fn as_str(self) -> &'static str {
        match self {
            ReferenceSource::Accounted => "graph",
            ReferenceSource::InProcess => "in-process",
        }
    }
}

/// The study of all turbines' books over `series` (every sample booked once per turbine); the
/// γ = 1 reference is the accounted turbine with γ = 1, or else computed in-process.
pub fn study_of_books(
    turbine: &Turbine,
    series: &Series,
    method: Method,
    books: &[TurbineBooks],
) -> Result<(Study, ReferenceSource), BooksError> {
    if books.is_empty() {
        return Err(BooksError::NoTurbine);
    }
    let total = series.len() as u64;
    let runs = books
        .iter()
        .map(|b| b.run(turbine, total))
        .collect::<Result<Vec<_>, _>>()?;
    let (reference, source) = match runs.iter().find(|r| r.operating_point.gamma == 1.0) {
        Some(r) => (r.clone(), ReferenceSource::Accounted),
        None => (
            run_gamma(turbine, series, 1.0, method)?,
            ReferenceSource::InProcess,
        ),
    };
    Ok((
        Study {
            method,
            runs,
            reference,
        },
        source,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TurbineParams;

    fn rec(sequence: u64, valid: bool, energy_j: f64) -> SampleRecord {
        SampleRecord {
            sequence,
            valid,
            regime: valid.then_some(Regime::II),
            energy_j,
            gamma: 0.9,
            control_steps: 10,
            fast_forwarded_s: 5.0,
            settled: true,
        }
    }

    #[test]
    fn books_each_sample_once() {
        let turbine = Turbine::new(TurbineParams::default()).unwrap();
        let mut b = TurbineBooks::new("/g", Method::Dynamic);
        b.record(&rec(0, true, 3600.0)).unwrap();
        b.record(&rec(1, false, 0.0)).unwrap();
        b.record(&rec(2, true, 7200.0)).unwrap();
        assert_eq!(b.ledger().total_wh(), 3.0);
        assert_eq!(b.stats().control_steps, 20);
        assert_eq!(b.stats().restarts, 2);
        let run = b.run(&turbine, 3).unwrap();
        assert_eq!(run.energy_by_regime_wh[1], 3.0);
        assert!(matches!(b.run(&turbine, 4), Err(BooksError::Ledger { .. })));
        assert!(matches!(
            b.record(&rec(2, true, 1.0)),
            Err(BooksError::Ledger {
                source: LedgerError::Duplicate { .. },
                ..
            })
        ));
        let mut other = rec(3, true, 1.0);
        other.gamma = 0.8;
        assert!(matches!(
            b.record(&other),
            Err(BooksError::GammaChanged { .. })
        ));
        assert!(matches!(
            b.record(&rec(3, true, f64::NAN)),
            Err(BooksError::BadEnergy { .. })
        ));
        let empty = TurbineBooks::new("/e", Method::SteadyState);
        assert_eq!(
            empty.run(&turbine, 0).unwrap_err(),
            BooksError::NoValidSample("/e".into())
        );
    }
}
