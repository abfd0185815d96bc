//! Noticing, within seconds, that a part of a running study is gone — a crashed process on
//! another machine, a host whose link was cut — instead of waiting forever for its data.
//!
//! DDS would say it too, but late: RustDDS announces a participant lease of 50 s (five of its
//! 10-s SPDP periods, `discovery.rs` `spdp_publish`) and never raises a reader's
//! `LivelinessChanged`, so a lost peer surfaces after about a minute. The study watches itself
//! instead, with two clocks:
//! - every node hears `/study_progress` from the energy accountant, which republishes it at
//!   least once a second ([`HEARTBEAT`]); a node that hears nothing for `peer_timeout` seconds
//!   fails, naming the accountant ([`ProgressWatch`]);
//! - the accountant hears every turbine's sample energies; once the study runs, a turbine that
//!   books nothing for `peer_timeout` plus twice the recent gap between bookings fails the study,
//!   named, and the accountant's last progress carries that failure to every node
//!   ([`BookingWatch`]).

use std::collections::VecDeque;
use std::time::Duration;

use tokio::time::Instant;
use turbine_interfaces::StudyProgress;

/// How often the accountant republishes its progress while the study runs.
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// Waits until `deadline`; never returns without one (a watch that is off or not yet armed).
pub async fn until(deadline: Option<Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}

/// A node's watch on the accountant's progress: armed by the first progress message.
#[derive(Debug, Clone)]
pub struct ProgressWatch {
    timeout: Option<Duration>,
    last: Option<Instant>,
}

impl ProgressWatch {
    /// A watch that gives up after `peer_timeout_s` seconds of silence (0: never).
    pub fn new(peer_timeout_s: f64) -> Self {
        ProgressWatch {
            timeout: (peer_timeout_s > 0.0).then(|| Duration::from_secs_f64(peer_timeout_s)),
            last: None,
        }
    }

    /// A progress message arrived at `now`: the study's failure, if it carries one.
    pub fn heard(&mut self, progress: &StudyProgress, now: Instant) -> anyhow::Result<()> {
        self.last = Some(now);
        if progress.failure.is_empty() {
            Ok(())
        } else {
            anyhow::bail!(
                "the study failed (the energy accountant's word): {}",
                progress.failure
            )
        }
    }

    /// The node could not listen until `now` (it waited for a bag recorder): silence before then
    /// does not count, the accountant gets a full `peer_timeout` from now.
    pub fn held_up(&mut self, now: Instant) {
        if let Some(last) = &mut self.last {
            *last = (*last).max(now);
        }
    }

    /// When the silence becomes a failure; `None` before the first message or when off.
    pub fn deadline(&self) -> Option<Instant> {
        Some(self.last? + self.timeout?)
    }

    /// The failure once [`Self::deadline`] has passed.
    pub fn lost(&self) -> anyhow::Error {
        anyhow::anyhow!(
            "no study progress from the energy accountant for {:.1} s (it republishes it every \
             second while the study runs): the accountant, its host or the link to it is gone \
             (parameter `peer_timeout`)",
            self.timeout.unwrap_or_default().as_secs_f64()
        )
    }
}

/// The accountant's watch on the turbines' bookings.
#[derive(Debug, Clone)]
pub struct BookingWatch {
    startup: Option<Duration>,
    peer: Option<Duration>,
    started: Instant,
    last: Option<Instant>,
    /// The latest gaps between bookings: a slow study (many turbines, the dynamic method) is
    /// not mistaken for a lost turbine.
    gaps: VecDeque<Duration>,
}

/// Gaps remembered by [`BookingWatch`].
const GAPS: usize = 32;

impl BookingWatch {
    /// Until the first booking the study may take `startup_s` (discovery, late nodes); then
    /// `peer_s` plus twice the longest recent gap between bookings, but never more than
    /// `startup_s` between two bookings (a pace that keeps slowing down would otherwise
    /// stretch the allowance without end). 0 switches either off.
    pub fn new(startup_s: f64, peer_s: f64, now: Instant) -> Self {
        let d = |s: f64| (s > 0.0).then(|| Duration::from_secs_f64(s));
        BookingWatch {
            startup: d(startup_s),
            peer: d(peer_s),
            started: now,
            last: None,
            gaps: VecDeque::with_capacity(GAPS),
        }
    }

    /// A sample was booked by every turbine at `now`.
    pub fn booked(&mut self, now: Instant) {
        if let Some(last) = self.last {
            if self.gaps.len() == GAPS {
                self.gaps.pop_front();
            }
            self.gaps.push_back(now.saturating_duration_since(last));
        }
        self.last = Some(now);
    }

    /// When a study that books nothing more has failed; `None` when the watch is off.
    pub fn deadline(&self) -> Option<Instant> {
        match self.last {
            None => Some(self.started + self.startup?),
            Some(last) => {
                let gap = self.gaps.iter().max().copied().unwrap_or_default();
                let allowed = self.peer? + 2 * gap;
                Some(last + self.startup.map_or(allowed, |cap| allowed.min(cap)))
            }
        }
    }

    /// The time allowed at the deadline, for the failure's message.
    pub fn allowed(&self) -> Duration {
        match self.deadline() {
            Some(d) => d.saturating_duration_since(self.last.unwrap_or(self.started)),
            None => Duration::ZERO,
        }
    }

    /// Whether the study has booked its first sample (the failure is then a lost peer, not a
    /// study that never started).
    pub fn running(&self) -> bool {
        self.last.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn progress(failure: &str) -> StudyProgress {
        StudyProgress {
            failure: failure.into(),
            ..Default::default()
        }
    }

    #[test]
    fn the_progress_watch_arms_on_the_first_message() {
        let t0 = Instant::now();
        let mut w = ProgressWatch::new(5.0);
        assert_eq!(w.deadline(), None, "not before the study speaks");
        w.heard(&progress(""), t0).unwrap();
        assert_eq!(w.deadline(), Some(t0 + Duration::from_secs(5)));
        w.heard(&progress(""), t0 + Duration::from_secs(3)).unwrap();
        assert_eq!(w.deadline(), Some(t0 + Duration::from_secs(8)));
        assert!(w.lost().to_string().contains("5.0 s"), "{}", w.lost());
        let mut off = ProgressWatch::new(0.0);
        off.heard(&progress(""), t0).unwrap();
        assert_eq!(off.deadline(), None);
    }

    #[test]
    fn a_node_held_up_gets_a_full_timeout_after_it_listens_again() {
        let t0 = Instant::now();
        let s = Duration::from_secs;
        let mut w = ProgressWatch::new(5.0);
        w.held_up(t0 + s(10));
        assert_eq!(
            w.deadline(),
            None,
            "still not armed before the study speaks"
        );
        w.heard(&progress(""), t0).unwrap();
        // Ten seconds waiting for a silent recorder: the accountant's progress is unread.
        w.held_up(t0 + s(10));
        assert_eq!(w.deadline(), Some(t0 + s(15)));
        // A later word counts as usual; an earlier hold-up changes nothing.
        w.heard(&progress(""), t0 + s(12)).unwrap();
        w.held_up(t0 + s(11));
        assert_eq!(w.deadline(), Some(t0 + s(17)));
    }

    #[test]
    fn a_failure_in_the_progress_is_the_nodes_failure() {
        let mut w = ProgressWatch::new(5.0);
        let e = w
            .heard(&progress("/turbine_1 booked nothing"), Instant::now())
            .unwrap_err();
        assert!(e.to_string().contains("/turbine_1 booked nothing"), "{e}");
    }

    #[test]
    fn the_booking_watch_allows_startup_then_the_study_s_own_pace() {
        let t0 = Instant::now();
        let s = Duration::from_secs;
        let mut w = BookingWatch::new(120.0, 5.0, t0);
        assert_eq!(w.deadline(), Some(t0 + s(120)));
        assert!(!w.running());
        w.booked(t0 + s(30));
        assert_eq!(w.deadline(), Some(t0 + s(35)), "no gap known yet");
        w.booked(t0 + s(32));
        // A 2-s gap between bookings: 5 s + 2 × 2 s.
        assert_eq!(w.deadline(), Some(t0 + s(41)));
        assert_eq!(w.allowed(), s(9));
        // Old gaps are forgotten after GAPS bookings.
        for i in 0..GAPS as u64 {
            w.booked(t0 + s(32) + Duration::from_millis(10 * (i + 1)));
        }
        let last = t0 + s(32) + Duration::from_millis(10 * GAPS as u64);
        assert_eq!(w.deadline(), Some(last + s(5) + Duration::from_millis(20)));
    }

    #[test]
    fn a_pace_that_keeps_slowing_down_is_allowed_the_startup_time_at_most() {
        let t0 = Instant::now();
        let s = Duration::from_secs;
        let mut w = BookingWatch::new(120.0, 5.0, t0);
        // Each gap as long as the last allowance: without a cap, 5 + 2 × gap grows for ever.
        let mut t = t0;
        w.booked(t);
        for _ in 0..10 {
            t = w.deadline().unwrap() - Duration::from_millis(1);
            w.booked(t);
        }
        assert_eq!(w.allowed(), s(120));
        assert_eq!(w.deadline(), Some(t + s(120)));
        // Without a start-up limit the pace alone sets it.
        let mut w = BookingWatch::new(0.0, 5.0, t0);
        w.booked(t0);
        w.booked(t0 + s(100));
        assert_eq!(w.allowed(), s(205));
    }

    #[test]
    fn a_booking_watch_of_zero_is_off() {
        let t0 = Instant::now();
        let mut w = BookingWatch::new(0.0, 0.0, t0);
        assert_eq!(w.deadline(), None);
        w.booked(t0);
        assert_eq!(w.deadline(), None);
        assert_eq!(w.allowed(), Duration::ZERO);
    }
}
