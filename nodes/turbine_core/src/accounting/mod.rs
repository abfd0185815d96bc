//! The energy accountant's ledger: energy per regime, every sample exactly once.

use thiserror::Error;

use crate::model::regime::Regime;

/// A sample was lost or counted twice.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum LedgerError {
    /// Samples were skipped.
    #[error(
        "sample {expected} was never accounted: the next one seen was {got} ({} sample(s) lost)",
        got - expected
    )]
    Lost {
        /// The sample expected next.
        expected: u64,
        /// The sample that came.
        got: u64,
    },
    /// A sample came again.
    #[error("sample {got} counted twice (next expected: {expected})")]
    Duplicate {
        /// The sample expected next.
        expected: u64,
        /// The sample that came again.
        got: u64,
    },
    /// The run ended before all samples were accounted.
    #[error("only {seen} of {total} samples were accounted")]
    Incomplete {
        /// Samples seen.
        seen: u64,
        /// Samples expected.
        total: u64,
    },
}

/// Energy per regime \[Wh\] with a check that sample sequence numbers arrive 0, 1, 2, … once each.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EnergyLedger {
    by_regime_wh: [f64; 4],
    next: u64,
    valid: u64,
    missing: u64,
}

impl EnergyLedger {
    /// An empty ledger expecting sample 0.
    pub fn new() -> Self {
        Self::default()
    }

    fn check(&mut self, sequence: u64) -> Result<(), LedgerError> {
        use std::cmp::Ordering::*;
        match sequence.cmp(&self.next) {
            Equal => {
                self.next += 1;
                Ok(())
            }
            Greater => Err(LedgerError::Lost {
                expected: self.next,
                got: sequence,
            }),
            Less => Err(LedgerError::Duplicate {
                expected: self.next,
                got: sequence,
            }),
        }
    }

    /// Books the energy of a valid sample in its regime.
    pub fn record(
        &mut self,
        sequence: u64,
        regime: Regime,
        energy_wh: f64,
    ) -> Result<(), LedgerError> {
        self.check(sequence)?;
        self.by_regime_wh[regime.index()] += energy_wh;
        self.valid += 1;
        Ok(())
    }

    /// Books a missing sample: no energy, but counted.
    pub fn record_missing(&mut self, sequence: u64) -> Result<(), LedgerError> {
        self.check(sequence)?;
        self.missing += 1;
        Ok(())
    }

    /// Checks that exactly `total` samples were booked.
    pub fn finish(&self, total: u64) -> Result<(), LedgerError> {
        if self.next == total {
            Ok(())
        } else {
            Err(LedgerError::Incomplete {
                seen: self.next,
                total,
            })
        }
    }

    /// Energy per regime I–IV \[Wh\].
    pub fn by_regime_wh(&self) -> [f64; 4] {
        self.by_regime_wh
    }

    /// Total energy \[Wh\].
    pub fn total_wh(&self) -> f64 {
        self.by_regime_wh.iter().sum()
    }

    /// Samples booked (valid + missing).
    pub fn samples(&self) -> u64 {
        self.next
    }

    /// Valid samples booked.
    pub fn valid(&self) -> u64 {
        self.valid
    }

    /// Missing samples booked.
    pub fn missing(&self) -> u64 {
        self.missing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn once_each() {
        let mut l = EnergyLedger::new();
        l.record(0, Regime::II, 10.0).unwrap();
        l.record_missing(1).unwrap();
        l.record(2, Regime::III, 5.0).unwrap();
        assert_eq!(l.total_wh(), 15.0);
        assert_eq!(l.by_regime_wh(), [0.0, 10.0, 5.0, 0.0]);
        assert_eq!((l.samples(), l.valid(), l.missing()), (3, 2, 1));
        let e = l.record(2, Regime::II, 1.0).unwrap_err();
        assert_eq!(e.to_string(), "sample 2 counted twice (next expected: 3)");
        let e = l.record(7, Regime::II, 1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "sample 3 was never accounted: the next one seen was 7 (4 sample(s) lost)"
        );
        assert_eq!(l.total_wh(), 15.0);
        assert!(l.finish(3).is_ok());
        assert_eq!(
            l.finish(4).unwrap_err().to_string(),
            "only 3 of 4 samples were accounted"
        );
    }
}
