//! `generator_plant`: the drive train with the torque deviation factor γ (`m_M = γ m_M,ref`)
//! and the fault scenario's causes of non-ideal torque (torque scale, offset and thermal drift,
//! sensor and power-meter errors, a lossy or delayed command channel), the turbulent wind at the
//! rotor. γ exists only here. It publishes its state every control step (what the sensors
//! measure, and the metered electrical power) and, once per wind sample, the energy it
//! delivered. The logic is [`turbine_core::study::graph::PlantCore`], the same object the
//! in-process study runs.

use std::collections::VecDeque;
use std::time::Duration;

use crate::watch::{self, ProgressWatch};
use crate::{
    RECORDER_SILENCE, RecorderAcks, StudyParams, WRITER_LOOKUP, command_of, energy_msg, energy_qos,
    outlive_recorder, reader_qos, recorder_acks, state_msg, step_qos, topics, wind_input_of,
    wind_qos,
};
use anyhow::{Context as _, Result, anyhow, bail};
use futures::StreamExt;
use turbine_core::model::plant::PlantParams;
use turbine_core::model::signals::TorqueCommand;
use turbine_core::parameter_struct;
use turbine_core::study::Method;
use turbine_core::study::graph::{EnergyOut, PlantCore, PlantStep, StateOut, WindInput};
use turbine_core::{Turbine, TurbineParams};
use turbine_interfaces::{
    self as msg, GeneratorState, RecorderProgress, SampleEnergy, StudyProgress, WindSample,
};
use turbine_ros::node::{NodeHost, RosNode, latched_qos};

parameter_struct! {
    /// Recording: flow control with a bag recorder.
    pub struct RecordParams {
        /// Generator states the plant may publish ahead of the recorder's acknowledgements
        /// (`record_ack`; at least twice the recorder's `ack_every`, well below the 64-sample
        /// reader cache): from the start with `record` set, else once a recorder that joined
        /// later acknowledges, so that the bag loses nothing.
        record_window: i64 = 32,
    }
}

/// Flow control with a bag recorder: while one acknowledges (from the start with `record` set,
/// or from its first acknowledgement when it joins later), at most `window` states are
/// published ahead of the last one it has in the bag.
struct RecorderGate {
    acks: RecorderAcks,
    /// A recorder is acknowledging.
    active: bool,
    /// The recorder said it stopped (or fell silent): nothing to wait for at the end.
    stopped: bool,
    window: usize,
}

impl RecorderGate {
    fn take(&mut self, m: RecorderProgress, published: &std::cell::RefCell<VecDeque<(u64, u32)>>) {
        let mut p = published.borrow_mut();
        self.stopped = !m.recording;
        if m.recording {
            self.active = true;
            acknowledge_through(&mut p, (m.sequence, m.step));
        } else {
            self.active = false;
            p.clear();
        }
    }

    /// Waits until one more state may be published. Having waited, it tells `peers` so: the
    /// progress that came meanwhile is still unread.
    async fn admit(
        &mut self,
        published: &std::cell::RefCell<VecDeque<(u64, u32)>>,
        node: &RosNode,
        peers: &mut ProgressWatch,
    ) -> Result<()> {
        use futures::FutureExt;
        // Acknowledgements that have come meanwhile (a recorder may have joined).
        while let Some(m) = self.acks.next().now_or_never() {
            let m = m.context("the recorder's acknowledgements ended")??;
            self.take(m, published);
        }
        let mut waited = false;
        while self.active && published.borrow().len() >= self.window {
            waited = true;
            match tokio::time::timeout(RECORDER_SILENCE, self.acks.next()).await {
                Ok(m) => {
                    let m = m.context("the recorder's acknowledgements ended")??;
                    self.take(m, published);
                }
                Err(_) => {
                    node.info(&format!(
                        "no acknowledgement from the recorder for {RECORDER_SILENCE:?}: going on without it"
                    ));
                    self.active = false;
                    self.stopped = true;
                }
            }
        }
        if !self.active {
            // Nobody waits for these: keep only what a recorder joining now could acknowledge.
            let mut p = published.borrow_mut();
            while p.len() >= self.window {
                p.pop_front();
            }
        }
        if waited {
            peers.held_up(tokio::time::Instant::now());
        }
        Ok(())
    }
}

/// Drops the states published up to and including `acked`, the last one the recorder has, in the
/// order they were published (the order it receives them in). Not by comparing positions: with
/// the settled states, a sample's `(n, 1)` is published after the `(n + k, 0)` of the samples
/// already waiting, so the published positions are not in order, and dropping "everything ≤
/// `acked`" kept states the recorder had — the window filled and the plant waited for
/// acknowledgements that could not come. A position not among them (dropped while no recorder
/// waited) drops nothing.
fn acknowledge_through(published: &mut VecDeque<(u64, u32)>, acked: (u64, u32)) {
    if let Some(i) = published.iter().position(|&s| s == acked) {
        published.drain(..=i);
    }
}

/// The plant's outputs.
struct Outputs {
    /// Generator states published and not yet acknowledged by a recorder (flow control).
    published: std::cell::RefCell<VecDeque<(u64, u32)>>,
    state: turbine_ros::intra_process::Outbound<GeneratorState>,
    energy: turbine_ros::intra_process::Outbound<SampleEnergy>,
    gamma: f64,
    /// Publish the steady-state method's settled states (for the torque monitor).
    settled_states: bool,
}

impl Outputs {
    fn state(&self, core: &PlantCore, s: &StateOut) -> Result<()> {
        self.published.borrow_mut().push_back(s.key);
        self.state
            .publish(state_msg(s, core.display(s)))
            .map_err(|e| anyhow!("publishing generator state {}/{}: {e:?}", s.key.0, s.key.1))
    }

    /// Publishes what a step of the plant gives; true when a sample ended.
    fn step(&self, core: &PlantCore, step: &PlantStep) -> Result<bool> {
        match step {
            PlantStep::State(s) => {
                self.state(core, s)?;
                Ok(false)
            }
            PlantStep::Energy(settled, e) => {
                // The steady-state method's settled state is the monitor's measurement; without
                // a monitor nobody needs it (and it would double the states in flight).
                if let Some(s) = settled.as_ref().filter(|_| self.settled_states) {
                    self.state(core, s)?;
                }
                self.energy(e)?;
                Ok(true)
            }
            PlantStep::Held => Ok(false),
        }
    }

    fn energy(&self, e: &EnergyOut) -> Result<()> {
        self.energy
            .publish(energy_msg(e, self.gamma))
            .map_err(|err| anyhow!("publishing sample energy {}: {err:?}", e.sequence))
    }

    /// The missing samples' energies that waited for the samples before them.
    fn released(&self, core: &mut PlantCore) -> Result<()> {
        while let Some(e) = core.released() {
            self.energy(&e)?;
        }
        Ok(())
    }
}

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let (mut params, mut study, mut plant_params, mut recording) = (
        TurbineParams::default(),
        StudyParams::default(),
        PlantParams::default(),
        RecordParams::default(),
    );
    let mut node = host.start(
        "generator_plant",
        args,
        &mut [&mut params, &mut study, &mut plant_params, &mut recording],
    )?;
    if recording.record_window < 2 {
        bail!(
            "parameter `record_window` must be >= 2, got {}",
            recording.record_window
        );
    }
    study.validate()?;
    let method = study.method()?;
    let turbine = Turbine::new(params)?;
    let op = plant_params.validate(&turbine)?;
    let gamma = plant_params.gamma;
    let scenario = study.scenario()?;
    let delay_steps = scenario.commands.delay_steps;
    // What can be checked without the wind data (the accountant checks the times).
    scenario.validate_model(&turbine, &[gamma])?;
    let mut core = PlantCore::new(&turbine, gamma, method, &scenario)?;
    if study.paced() {
        // Paced, simulated time follows the wall clock: nothing to skip.
        core = core.without_fast_forward();
    }
    let out = Outputs {
        published: std::cell::RefCell::new(VecDeque::new()),
        state: node.publisher::<GeneratorState>(topics::GENERATOR_STATE, &step_qos())?,
        energy: node.publisher::<SampleEnergy>(topics::SAMPLE_ENERGY, &energy_qos())?,
        gamma,
        settled_states: study.monitor,
    };
    let wind_sub = node.subscription::<WindSample>(topics::WIND, &reader_qos(wind_qos()))?;
    let cmd_sub =
        node.subscription::<msg::TorqueCommand>(topics::TORQUE_COMMAND, &reader_qos(step_qos()))?;
    let progress_sub =
        node.subscription::<StudyProgress>(topics::STUDY_PROGRESS, &latched_qos())?;
    // Always listening: a recorder may join a running study (`turbine record`).
    let mut gate = RecorderGate {
        acks: recorder_acks(&mut node)?,
        active: !study.record.is_empty(),
        stopped: false,
        window: recording.record_window as usize,
    };
    if gate.active {
        node.info(&format!(
            "recorded into {}: keeping at most {} states ahead of the recorder",
            study.record, recording.record_window
        ));
    }
    node.info(&format!(
        "plant ready: gamma = {gamma}, lambda* = {:.4}, c*_P = {:.5}, method {}{}",
        op.lambda_star,
        op.cp_star,
        method.as_str(),
        if study.faults.is_empty() {
            String::new()
        } else {
            format!(", faults from {}", study.faults)
        }
    ));
    let (mut winds, mut cmds, mut progress) = (
        Box::pin(wind_sub.async_stream()),
        Box::pin(cmd_sub.async_stream()),
        Box::pin(progress_sub.async_stream()),
    );
    // Every node gives up on a study whose accountant has gone silent (crate::watch).
    let mut peers = ProgressWatch::new(study.peer_timeout);

    let mut expected_wind = 0u64;
    // Dynamic: samples waiting for the one under way to end.
    let mut queue: VecDeque<WindInput> = VecDeque::new();
    // Paced dynamic: the latest command (zero-order hold) and the step timer.
    let mut latest_cmd: Option<TorqueCommand> = None;
    // Paced dynamic: the state the latest command answered, and whether a standstill was said.
    let mut latest_key: Option<(u64, u32)> = None;
    let mut standstill_warned = false;
    let period = if study.paced() {
        Duration::try_from_secs_f64(turbine.params().control_period / study.speedup)
            .ok()
            .filter(|d| !d.is_zero())
            .ok_or_else(|| anyhow!("control_period / speedup is not a usable wall-clock period"))?
    } else {
        Duration::from_secs(3600)
    };
    let mut timer = tokio::time::interval(period);
    timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let paced_dynamic = study.paced() && method == Method::Dynamic;

    // Starts queued samples until one is under way (missing ones end at once).
    let start_next = |core: &mut PlantCore, queue: &mut VecDeque<WindInput>| -> Result<()> {
        while !core.busy() {
            let Some(w) = queue.pop_front() else { break };
            let step = core.start(&w)?;
            out.step(core, &step)?;
        }
        Ok(())
    };

    loop {
        tokio::select! {
            m = winds.next() => {
                let (w, info) = m.context("wind stream ended")?.map_err(|e| anyhow!("wind: {e:?}"))?;
                if w.sequence != expected_wind {
                    let from = node.describe_writer(info.publisher_gid(), WRITER_LOOKUP).await;
                    bail!("wind sample {} arrived where {} was expected: a sample was lost or repeated (from {from})", w.sequence, expected_wind);
                }
                expected_wind += 1;
                gate.admit(&out.published, &node, &mut peers).await?;
                let w = wind_input_of(&w);
                match method {
                    // Samples are answered in order; the plant keeps those waiting.
                    Method::SteadyState => {
                        let step = core.start(&w)?;
                        out.step(&core, &step)?;
                    }
                    Method::Dynamic => {
                        if paced_dynamic && core.busy() {
                            // A new sample ends the one under way, if it has not ended by time.
                            if let Some(e) = core.cut_short() {
                                out.step(&core, &PlantStep::Energy(None, e))?;
                            }
                        }
                        queue.push_back(w);
                        start_next(&mut core, &mut queue)?;
                    }
                }
            }
            c = cmds.next() => {
                let (c, _) = c.context("command stream ended")?.map_err(|e| anyhow!("torque command: {e:?}"))?;
                gate.admit(&out.published, &node, &mut peers).await?;
                let cmd = command_of(&c).ok_or_else(|| anyhow!("torque command {}/{} has unknown regime {} or pitch mode {}", c.sequence, c.step, c.regime, c.pitch_mode))?;
                if paced_dynamic {
                    latest_cmd = Some(cmd);
                    latest_key = Some((c.sequence, c.step));
                    continue;
                }
                let step = core.command((c.sequence, c.step), &cmd, c.torque_scale)?;
                if method == Method::Dynamic
                    && !standstill_warned
                    && let Some(wind) = core.stopped_in_wind()
                {
                    standstill_warned = true;
                    node.warn(&standstill(wind, &lockstep_cause(delay_steps)));
                }
                if out.step(&core, &step)? && method == Method::Dynamic {
                    start_next(&mut core, &mut queue)?;
                }
                out.released(&mut core)?;
            }
            _ = timer.tick(), if paced_dynamic => {
                gate.admit(&out.published, &node, &mut peers).await?;
                // Real communication delay: the last command received is applied. Before the
                // controller's first answer the converter has no reference and the plant does
                // not run (that time is not covered): a rotor left free until then would race
                // ahead of the states the controller answers first.
                let Some(cmd) = latest_cmd else { continue };
                if let Some(step) = core.tick(&cmd)? {
                    out.step(&core, &step)?;
                }
                if !standstill_warned && let Some(wind) = core.stopped_in_wind() {
                    standstill_warned = true;
                    let cause = paced_cause(latest_key, core.awaiting(), study.speedup, &turbine);
                    node.warn(&standstill(wind, &cause));
                }
            }
            _ = watch::until(peers.deadline()) => return Err(peers.lost()),
            p = progress.next() => {
                let (p, _) = p.context("progress stream ended")?.map_err(|e| anyhow!("progress: {e:?}"))?;
                peers.heard(&p, tokio::time::Instant::now())?;
                if p.complete {
                    node.info("study complete");
                    // A recorder taking part gets to finish: these writers may still owe it
                    // repairs.
                    if (gate.active || !study.record.is_empty()) && !gate.stopped {
                        outlive_recorder(&mut gate.acks, &node).await?;
                    }
                    return Ok(());
                }
            }
        }
    }
}

/// What a plant says once when its rotor stands still in wind above cut-in, with `cause`.
fn standstill(wind: f64, cause: &str) -> String {
    format!(
        "the rotor stands still in {wind:.2} m/s of wind (with Slootweg's c_P, whose torque \
         vanishes as λ → 0, it does not start again): {cause}"
    )
}

/// A paced plant's cause: how old the command it applies is, and what a control period lasts
/// at this speed-up (README, paced runs).
fn paced_cause(
    answered: Option<(u64, u32)>,
    now: Option<(u64, u32)>,
    speedup: f64,
    turbine: &Turbine,
) -> String {
    let age = match (answered, now) {
        (Some((s, answered)), Some((n, now))) if s == n => format!(
            "answers the state of {} control period(s) ago",
            now.saturating_sub(answered)
        ),
        (Some((s, _)), Some((n, _))) => format!("answers a state of sample {s} (now {n})"),
        _ => "none has come: no torque".to_string(),
    };
    let wall_ms = 1000.0 * turbine.params().control_period / speedup;
    format!(
        "the torque command applied {age}; paced at {speedup} x real time a control period \
         lasts {wall_ms:.3} ms of wall time, and commands that late brake the rotor (a lower \
         speedup:=, or lockstep, keeps them in step)"
    )
}

/// A lockstep plant's cause: the scenario's command delay, if it has one (README, faults).
fn lockstep_cause(delay_steps: usize) -> String {
    if delay_steps > 0 {
        format!(
            "braked by torque commands that the fault scenario delays by {delay_steps} control \
             period(s) (commands.delay_steps)"
        )
    } else {
        "braked by its torque commands".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_standstill_is_said_with_its_cause() {
        let turbine = Turbine::paper();
        let m = standstill(
            6.78,
            &paced_cause(Some((6, 300)), Some((6, 337)), 3000.0, &turbine),
        );
        assert!(
            m.contains("6.78 m/s") && m.contains("does not start again"),
            "{m}"
        );
        assert!(m.contains("37 control period(s) ago"), "{m}");
        assert!(m.contains("lasts 0.333 ms"), "{m}");
        let m = paced_cause(Some((4, 590)), Some((6, 3)), 3000.0, &turbine);
        assert!(m.contains("a state of sample 4 (now 6)"), "{m}");
        let m = paced_cause(None, Some((0, 3)), 1000.0, &turbine);
        assert!(
            m.contains("none has come: no torque") && m.contains("1.000 ms"),
            "{m}"
        );
        assert!(lockstep_cause(15).contains("delays by 15 control period(s)"));
        assert_eq!(lockstep_cause(0), "braked by its torque commands");
    }

    #[test]
    fn acknowledgements_drop_the_states_published_up_to_the_acknowledged_one() {
        // Steady-state with the monitor: samples 10..13 wait, then 10 and 11 settle.
        let order = [
            (10, 0),
            (11, 0),
            (12, 0),
            (13, 0),
            (10, 1),
            (14, 0),
            (11, 1),
        ];
        let mut published: VecDeque<(u64, u32)> = order.into_iter().collect();
        // The recorder has everything up to (10, 1): all but the last two.
        acknowledge_through(&mut published, (10, 1));
        assert_eq!(Vec::from(published.clone()), [(14, 0), (11, 1)]);
        // Already dropped (or never published while a recorder waited): nothing changes.
        acknowledge_through(&mut published, (12, 0));
        assert_eq!(published.len(), 2);
        acknowledge_through(&mut published, (11, 1));
        assert!(published.is_empty());
    }
}
