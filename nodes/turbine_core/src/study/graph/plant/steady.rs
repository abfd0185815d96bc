//! The steady-state method's side of the plant: the state a sample starts from, the settled
//! state of the commanded law (the paper's closed form, or the equilibrium with the scenario's
//! faults and the compensation) and the sample's energy.

use super::{Active, PlantCore, Readings};
use crate::model::plant::PlantState;
use crate::model::regime::Regime;
use crate::model::signals::{Measurement, PitchMode, TorqueCommand};
use crate::study::Method;
use crate::study::graph::{EnergyOut, GraphError, PlantStep, SettledSample, StateOut, WindInput};

impl PlantCore {
    /// Steady-state: the state a valid sample starts from, and the sample waiting for its
    /// command.
    pub(super) fn steady_start(&mut self, w: &WindInput) -> (StateOut, Active) {
        let state = self.provisional_state(w);
        let key = (w.sequence, 0);
        let idle = (0.0, 0.0, PitchMode::Optimal);
        let out = self.state_out(key, w.time, false, key, &state, idle, w.true_speed, false);
        let active = Active::new(w, state, self.settings);
        (out, active)
    }

    /// Steady-state, all of one sample in one call — what [`PlantCore::start`] and
    /// [`PlantCore::command`] compute for it, with `answer` giving the command (and the
    /// compensation's scale) for what the sensors read of the starting state: the settled
    /// state's readings (none for a missing sample) and the sample's energy. The in-process
    /// study's path: no messages are built, and no queue lets samples arrive ahead of their
    /// commands; the numbers are the same to the last bit (tested).
    #[inline]
    pub fn steady_sample(
        &mut self,
        w: &WindInput,
        answer: impl FnOnce(&Measurement) -> (TorqueCommand, f64),
    ) -> Result<(Option<SettledSample>, EnergyOut), GraphError> {
        if self.method != Method::SteadyState {
            return Err(GraphError::NotSteadyState("a whole sample in one call"));
        }
        self.nothing_waiting(w)?;
        self.instantiate_faults(w);
        if !w.valid {
            return Ok((None, self.missing(w)));
        }
        let start = self.provisional_state(w);
        // The starting state is a function of the sample alone (its readings take no noise):
        // the node's samples arrive ahead of their commands, and each noise stream must be
        // drawn in one order however far ahead they arrive.
        let r = self.readings(&start, 0.0, w.true_speed, w.time, false);
        let (sent, scale) = answer(&Measurement {
            wind_speed: r.wind,
            generator_speed: r.speed,
        });
        let settled = self.settle_core(w, start, &sent, scale);
        let energy = steady_energy(w, sent.regime, &settled);
        let sample = SettledSample {
            time: w.time + w.duration,
            generator_speed: settled.readings.speed,
            torque_setpoint: settled.m_ref,
            measured_power: settled.readings.power_meas,
        };
        Ok((Some(sample), energy))
    }

    /// Steady-state: the settled state of the commanded law, its energy.
    pub(super) fn settle(
        &mut self,
        sent: &TorqueCommand,
        scale: f64,
    ) -> Result<PlantStep, GraphError> {
        let Some(a) = self.active.pop_front() else {
            return Err(GraphError::NoSample(0, 0));
        };
        let (settled, energy) = self.settle_active(a, sent, scale);
        Ok(PlantStep::Energy(Some(settled), energy))
    }

    /// The settled state of sample `a` under the command `sent`, and its energy.
    fn settle_active(
        &mut self,
        a: Active,
        sent: &TorqueCommand,
        scale: f64,
    ) -> (StateOut, EnergyOut) {
        let w = a.wind;
        let settled = self.settle_core(&w, a.start, sent, scale);
        let r = settled.readings;
        let out = StateOut {
            key: (w.sequence, 1),
            time: w.time + w.duration,
            commanded: true,
            period: (w.sequence, 0),
            generator_speed: r.speed,
            true_generator_speed: settled.state.generator_speed,
            measured_wind_speed: r.wind,
            rotor_wind_speed: w.true_speed,
            machine_torque: settled.m_m,
            torque_setpoint: settled.m_ref,
            pitch_mode: sent.pitch,
            power: r.power,
            measured_power: r.power_meas,
        };
        (out, steady_energy(&w, sent.regime, &settled))
    }

    /// Steady-state: the settled state of the commanded law from the sample's starting state,
    /// its torques and readings (with their noise, drawn now); advances the thermal model.
    #[inline(always)]
    fn settle_core(
        &mut self,
        w: &WindInput,
        start: PlantState,
        sent: &TorqueCommand,
        scale: f64,
    ) -> Settled {
        let gamma = self.plant.gamma();
        let (state, m_ref) = if self.plain && scale == 1.0 {
            // The paper's closed form: the controller answered the equilibrium of (10).
            (start, sent.torque_ref)
        } else {
            self.equilibrium(w, start, sent, scale)
        };
        let m_m = self.faults().torque.machine_torque(gamma, m_ref, w.time);
        let energy_j = -state.generator_speed * m_m * w.duration;
        self.faults().torque.advance(m_m, w.duration);
        let readings = self.readings(&state, m_m, w.true_speed, w.time + w.duration, true);
        Settled {
            state,
            m_m,
            m_ref,
            energy_j,
            readings,
        }
    }

    /// The settled state of the law the command describes: in regime II the MPPT law (7)
    /// scaled by the compensation and limited, on the plant's torque with its faults and the
    /// speed sensor's systematic error; in III the command's torque at rated speed.
    fn equilibrium(
        &self,
        w: &WindInput,
        start: PlantState,
        sent: &TorqueCommand,
        scale: f64,
    ) -> (PlantState, f64) {
        let turbine = self.plant.turbine();
        if sent.regime != Regime::II || sent.torque_ref == 0.0 {
            return (start, sent.torque_ref);
        }
        let Some(faults) = self.faults.as_ref() else {
            return (start, sent.torque_ref);
        };
        let limit = turbine.params().max_torque_pu * turbine.rated_generator_torque();
        let k = turbine.k_opt() * scale;
        let gamma = self.plant.gamma();
        let law = |w_m: f64| {
            let meas = faults.generator_speed.expected(w_m, w.time);
            -(k * meas * meas).min(limit)
        };
        let g = turbine.params().gear_ratio;
        let net = |w_m: f64| {
            turbine.aero_torque(w_m / g, w.true_speed, turbine.mpp().beta_opt_deg) / g
                + faults.torque.machine_torque(gamma, law(w_m), w.time)
        };
        // The stable root: right of argmax c_P/λ³, where the net torque turns negative.
        let r = turbine.params().rotor_radius;
        let lo = turbine.stable_branch_start() * w.true_speed * g / r;
        let hi = turbine.surface().lambda_range().1 * w.true_speed * g / r;
        let speed = if net(lo) > 0.0 && net(hi) < 0.0 {
            crate::model::cp::bisect(net, lo, hi)
        } else {
            start.generator_speed
        };
        (
            PlantState {
                generator_speed: speed,
                energy_j: 0.0,
            },
            law(speed),
        )
    }
}

/// A steady-state sample settled under its command.
#[derive(Clone, Copy, Debug)]
struct Settled {
    state: PlantState,
    m_m: f64,
    m_ref: f64,
    energy_j: f64,
    readings: Readings,
}

/// The energy of a valid steady-state sample settled under a command of `regime`.
#[inline(always)]
fn steady_energy(w: &WindInput, regime: Regime, s: &Settled) -> EnergyOut {
    EnergyOut {
        sequence: w.sequence,
        end_time: w.time + w.duration,
        valid: true,
        regime: Some(regime),
        energy_j: s.energy_j,
        duration: w.duration,
        control_steps: 0,
        fast_forwarded_s: 0.0,
        settled: true,
        torque_factor: if s.m_ref != 0.0 { s.m_m / s.m_ref } else { 0.0 },
    }
}
