//! The torque reference's way from the controller to the converter: delay and loss.

use std::collections::VecDeque;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::faults::CommandFaults;
use crate::model::signals::TorqueCommand;

/// The communication link of the torque commands, with its own random stream.
#[derive(Clone, Debug)]
pub struct CommandChannel {
    delay_steps: usize,
    loss_probability: f64,
    /// The last `delay_steps + 1` commands sent, oldest first.
    in_flight: VecDeque<TorqueCommand>,
    /// What the converter applies now.
    applied: Option<TorqueCommand>,
    lost: u64,
    delivered: u64,
    rng: ChaCha8Rng,
}

impl CommandChannel {
    /// A channel with the faults `f`, drawing its losses from `rng`.
    pub fn new(f: &CommandFaults, rng: ChaCha8Rng) -> Self {
        CommandChannel {
            delay_steps: f.delay_steps,
            loss_probability: f.loss_probability,
            in_flight: VecDeque::with_capacity(f.delay_steps + 1),
            applied: None,
            lost: 0,
            delivered: 0,
            rng,
        }
    }

    /// Sends the controller's command of this control step and returns the one the converter
    /// applies during it.
    ///
    /// With `delay_steps` d the command arriving now is the one sent d steps ago (until d
    /// commands have been sent, the oldest one sent). It is lost with probability p (one draw
    /// per call when p > 0); the converter then keeps applying the last command it applied. The
    /// very first arriving command is never lost, as there is nothing to hold yet (its draw is
    /// still taken, so the numbers depend only on the number of calls).
    #[inline(always)]
    pub fn deliver(&mut self, cmd: TorqueCommand) -> TorqueCommand {
        if self.delay_steps == 0 && self.loss_probability == 0.0 {
            self.delivered += 1;
            return cmd;
        }
        self.deliver_faulty(cmd)
    }

    /// [`CommandChannel::deliver`] with a delay or losses (out of line: the ideal channel's
    /// test is all that the per-period path carries).
    #[inline(never)]
    fn deliver_faulty(&mut self, cmd: TorqueCommand) -> TorqueCommand {
        self.in_flight.push_back(cmd);
        if self.in_flight.len() > self.delay_steps + 1 {
            self.in_flight.pop_front();
        }
        let arriving = self.in_flight[0];
        let lost = self.loss_probability > 0.0 && self.rng.random::<f64>() < self.loss_probability;
        let applied = match self.applied {
            Some(held) if lost => {
                self.lost += 1;
                held
            }
            _ => {
                self.delivered += 1;
                arriving
            }
        };
        self.applied = Some(applied);
        applied
    }

    /// Commands lost so far.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Commands that reached the converter so far.
    pub fn delivered(&self) -> u64 {
        self.delivered
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::{Stream, stream_rng};
    use crate::model::regime::Regime;
    use crate::model::signals::PitchMode;

    fn cmd(torque_ref: f64) -> TorqueCommand {
        TorqueCommand {
            regime: Regime::II,
            torque_ref,
            pitch: PitchMode::Optimal,
        }
    }

    fn channel(delay_steps: usize, loss_probability: f64) -> CommandChannel {
        CommandChannel::new(
            &CommandFaults {
                delay_steps,
                loss_probability,
            },
            stream_rng(3, Stream::CommandLoss),
        )
    }

    #[test]
    fn delay() {
        let mut c = channel(2, 0.0);
        let out: Vec<f64> = (1..=6)
            .map(|i| c.deliver(cmd(i as f64)).torque_ref)
            .collect();
        assert_eq!(out, vec![1.0, 1.0, 1.0, 2.0, 3.0, 4.0]);
        let mut c = channel(0, 0.0);
        assert_eq!(c.deliver(cmd(5.0)), cmd(5.0));
    }

    #[test]
    fn loss_fraction_and_hold() {
        let mut c = channel(0, 0.2);
        let n = 20_000;
        let mut prev = None;
        for i in 0..n {
            let out = c.deliver(cmd(i as f64)).torque_ref;
            // Either the new command or the one applied before.
            assert!(out == i as f64 || Some(out) == prev, "{i} {out} {prev:?}");
            prev = Some(out);
        }
        let frac = c.lost() as f64 / n as f64;
        // σ of the fraction: √(0.2·0.8/2·10⁴) ≈ 0.0028.
        assert!((frac - 0.2).abs() < 0.012, "{frac}");
        assert_eq!(c.lost() + c.delivered(), n);
    }

    #[test]
    fn deterministic() {
        let mut a = channel(1, 0.3);
        let mut b = channel(1, 0.3);
        for i in 0..1000 {
            assert_eq!(a.deliver(cmd(i as f64)), b.deliver(cmd(i as f64)));
        }
    }
}
