//! What the recorder checks to lose nothing: the order of each topic's messages, the study's
//! last samples, the plants' states of every sample with data, and when a state may be
//! acknowledged.

use super::Recorded;

/// A set of sample sequences, a bit each.
#[derive(Default)]
pub(super) struct Samples(Vec<u64>);

/// Sequences at and above this are not tracked (2 MB of bits; 300 years of 10-min samples), so
/// that a foreign message's sequence cannot make the set grow without bound.
const TRACKED_SAMPLES: u64 = 1 << 24;

impl Samples {
    pub(super) fn insert(&mut self, sequence: u64) {
        if sequence >= TRACKED_SAMPLES {
            return;
        }
        let word = (sequence / 64) as usize;
        if word >= self.0.len() {
            self.0.resize(word + 1, 0);
        }
        self.0[word] |= 1 << (sequence % 64);
    }

    pub(super) fn contains(&self, sequence: u64) -> bool {
        self.0
            .get((sequence / 64) as usize)
            .is_some_and(|w| w & (1 << (sequence % 64)) != 0)
    }
}

/// The valid samples below `total` without a starting state in `starts`.
pub(super) fn missing_starts(valid: &Samples, starts: &Samples, total: u64) -> Vec<u64> {
    (0..total.min(TRACKED_SAMPLES))
        .filter(|&s| valid.contains(s) && !starts.contains(s))
        .collect()
}

/// The plants' states that never arrived, for a recorder that recorded the study from its first
/// sample: each valid sample begins with a state (step 0). The sequence check of each message
/// cannot see these: a state may follow one of an earlier sample whose successors had no data.
pub(super) fn states_missing(
    recorded: &[Recorded],
    valid: &Samples,
    total: Option<u64>,
) -> Vec<String> {
    let Some(total) = total else {
        return Vec::new();
    };
    recorded
        .iter()
        .filter(|r| r.plant.is_some())
        .filter_map(|r| {
            let missing = missing_starts(valid, &r.starts, total);
            let first = *missing.first()?;
            Some(format!(
                "{}: the states of {} sample(s) with data never arrived, the first of sample \
                 {first} (the study completed)",
                r.name,
                missing.len()
            ))
        })
        .collect()
}

/// Whether a state at `pos` has what it goes with in the bag: the wind through its sample, and
/// (`commands`: `Some` when the turbine's commands are recorded) a command at or after it.
pub(super) fn state_complete(
    pos: (u64, u32),
    wind_last: Option<u64>,
    commands: Option<Option<(u64, u32)>>,
) -> bool {
    wind_last.is_some_and(|w| pos.0 <= w)
        && commands.is_none_or(|last| last.is_some_and(|c| pos <= c))
}

/// The per-sample topics that lack the study's last samples (of `total`), as loss messages.
pub(super) fn tail_missing(recorded: &[Recorded], total: Option<u64>) -> Vec<String> {
    let Some(total) = total else {
        return Vec::new();
    };
    recorded
        .iter()
        .filter(|r| r.per_sample)
        .filter_map(|r| {
            let got = r.last.map_or(0, |(sequence, _)| sequence + 1);
            (got < total).then(|| {
                format!(
                    "{}: samples {got}..{total} never arrived (the study completed)",
                    r.name
                )
            })
        })
        .collect()
}

/// A lost or repeated message on a sequenced study topic.
pub(super) fn sequence_problem(r: &Recorded, pos: (u64, u32)) -> Option<String> {
    let (seq, step) = pos;
    let ok = match r.last {
        // A recorder that joins late starts wherever the study is.
        None => true,
        // The steady-state method's settled states (step 1) come after their command, while
        // later samples' starting states (step 0) are already out: they may lag behind.
        Some((ls, _)) if r.stepped && step == 1 && seq <= ls => true,
        Some((ls, lst)) if r.stepped => (seq == ls && step == lst + 1) || (seq > ls && step == 0),
        Some((ls, _)) => seq == ls + 1,
    };
    (!ok).then(|| format!("{}: message {}/{} after {:?}", r.name, seq, step, r.last))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(seqs: &[u64]) -> Samples {
        let mut s = Samples::default();
        for &q in seqs {
            s.insert(q);
        }
        s
    }

    #[test]
    fn a_valid_sample_without_its_starting_state_is_missing() {
        let valid = samples(&[0, 1, 2, 4, 5, 64, 130]);
        let starts = samples(&[0, 1, 4, 64, 99]);
        assert_eq!(missing_starts(&valid, &starts, 131), [2, 5, 130]);
        // Samples without data need no state; nothing past the study's end counts.
        assert_eq!(missing_starts(&valid, &starts, 5), [2]);
        assert!(missing_starts(&valid, &valid, 131).is_empty());
    }

    #[test]
    fn a_state_is_complete_with_its_wind_and_a_command_at_or_after_it() {
        // The wind alone, when the commands are not recorded.
        assert!(state_complete((5, 0), Some(5), None));
        assert!(!state_complete((5, 0), Some(4), None));
        assert!(!state_complete((5, 0), None, None));
        // With them: a command of the same step or later (a settled state (5, 1) has none of
        // its own; the next sample's first command completes it).
        assert!(!state_complete((5, 0), Some(9), Some(None)));
        assert!(!state_complete((5, 3), Some(9), Some(Some((5, 2)))));
        assert!(state_complete((5, 3), Some(9), Some(Some((5, 3)))));
        assert!(!state_complete((5, 1), Some(9), Some(Some((5, 0)))));
        assert!(state_complete((5, 1), Some(9), Some(Some((6, 0)))));
        assert!(!state_complete((5, 1), Some(4), Some(Some((6, 0)))));
    }

    #[test]
    fn a_foreign_sequence_does_not_grow_the_set() {
        let mut s = samples(&[3]);
        s.insert(u64::MAX);
        s.insert(TRACKED_SAMPLES);
        assert_eq!(s.0.len(), 1);
        assert!(s.contains(3) && !s.contains(u64::MAX) && !s.contains(4));
    }
}
