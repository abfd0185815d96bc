//! `generator_plant`: the drive train with the torque deviation factor γ (`m_M = γ m_M,ref`).
//! γ exists only here. It publishes its state every control step (the controller's speed
//! measurement) and, once per wind sample, the energy it delivered.

use std::collections::VecDeque;
use std::time::Duration;

use crate::{
    RECORDER_SILENCE, RecorderAcks, StudyParams, command_of, energy_qos, outlive_recorder,
    recorder_acks, regime_code, step_qos, topics, wind_qos,
};
use anyhow::{Context as _, Result, anyhow, bail};
use futures::StreamExt;
use turbine_core::model::plant::{GammaPlant, PlantParams, PlantState};
use turbine_core::model::regime::Regime;
use turbine_core::model::signals::{PitchMode, TorqueCommand};
use turbine_core::parameter_struct;
use turbine_core::study::{LoopSettings, Method, SampleRun};
use turbine_core::{Turbine, TurbineParams};
use turbine_interfaces::{
    self as msg, GeneratorState, Header, RecorderProgress, SampleEnergy, StudyProgress, WindSample,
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
            while p.front().is_some_and(|&s| s <= (m.sequence, m.step)) {
                p.pop_front();
            }
        } else {
            self.active = false;
            p.clear();
        }
    }

    /// Waits until one more state may be published.
    async fn admit(
        &mut self,
        published: &std::cell::RefCell<VecDeque<(u64, u32)>>,
        node: &RosNode,
    ) -> Result<()> {
        use futures::FutureExt;
        // Acknowledgements that have come meanwhile (a recorder may have joined).
        while let Some(m) = self.acks.next().now_or_never() {
            let m = m.context("the recorder's acknowledgements ended")??;
            self.take(m, published);
        }
        while self.active && published.borrow().len() >= self.window {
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
        Ok(())
    }
}

/// The plant's outputs.
struct Outputs {
    /// Generator states published and not yet acknowledged by a recorder (flow control).
    published: std::cell::RefCell<VecDeque<(u64, u32)>>,
    state: ros2_client::dds::Publisher<GeneratorState>,
    energy: ros2_client::dds::Publisher<SampleEnergy>,
    plant: GammaPlant,
}

impl Outputs {
    fn state(
        &self,
        seq: u64,
        step: u32,
        t: f64,
        s: &PlantState,
        wind: f64,
        cmd: Option<&TorqueCommand>,
    ) -> Result<()> {
        let turbine = self.plant.turbine();
        let beta = match cmd {
            Some(c) => self.plant.pitch_angle(s, c, wind),
            None => turbine.mpp().beta_opt_deg,
        };
        let m_m = cmd.map_or(0.0, |c| self.plant.machine_torque(c.torque_ref));
        let lambda = turbine.tip_speed_ratio(s.generator_speed / turbine.params().gear_ratio, wind);
        self.published.borrow_mut().push_back((seq, step));
        self.state
            .publish(GeneratorState {
                header: Header::at(t),
                sequence: seq,
                step,
                generator_speed: s.generator_speed,
                machine_torque: m_m,
                pitch: beta,
                tip_speed_ratio: lambda,
                power_coefficient: turbine.cp(lambda, beta),
                power: -s.generator_speed * m_m,
                ..Default::default()
            })
            .map_err(|e| anyhow!("publishing generator state {seq}/{step}: {e:?}"))
    }

    #[allow(clippy::too_many_arguments)]
    fn energy(
        &self,
        w: &WindSample,
        regime: Option<Regime>,
        energy_j: f64,
        steps: u64,
        skipped: f64,
        settled: bool,
    ) -> Result<()> {
        self.energy
            .publish(SampleEnergy {
                header: Header::at(w.header.stamp.as_secs_f64() + w.duration),
                sequence: w.sequence,
                regime: regime.map_or(msg::TorqueCommand::REGIME_UNKNOWN, regime_code),
                valid: w.valid,
                energy: energy_j,
                duration: w.duration,
                gamma: self.plant.gamma(),
                control_steps: steps as u32,
                fast_forwarded: skipped,
                settled,
                ..Default::default()
            })
            .map_err(|e| anyhow!("publishing sample energy {}: {e:?}", w.sequence))
    }

    /// The energy of a dynamic sample that has ended (by time, or because the next one came).
    fn finish(&self, a: &Active) -> Result<()> {
        let r = &a.run;
        self.energy(
            &a.wind,
            a.regime,
            r.energy_j(),
            r.steps(),
            r.skipped_s(),
            r.settled(),
        )
    }

    /// The (empty) energy of a missing sample.
    fn missing(&self, w: &WindSample) -> Result<()> {
        self.energy(w, None, 0.0, 0, 0.0, true)
    }
}

/// A sample being integrated by the dynamic loop.
struct Active {
    wind: WindSample,
    run: SampleRun,
    step: u32,
    regime: Option<Regime>,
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
    let mut settings = LoopSettings::of(&turbine);
    if study.paced() {
        // Paced, simulated time follows the wall clock: nothing to skip.
        settings.fast_forward = false;
    }
    let out = Outputs {
        published: std::cell::RefCell::new(VecDeque::new()),
        state: node.publisher::<GeneratorState>(topics::GENERATOR_STATE, &step_qos())?,
        energy: node.publisher::<SampleEnergy>(topics::SAMPLE_ENERGY, &energy_qos())?,
        plant: GammaPlant::new(turbine.clone(), gamma),
    };
    let wind_sub = node.subscription::<WindSample>(topics::WIND, &wind_qos())?;
    let cmd_sub = node.subscription::<msg::TorqueCommand>(topics::TORQUE_COMMAND, &step_qos())?;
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
        "plant ready: gamma = {gamma}, lambda* = {:.4}, c*_P = {:.5}, method {}",
        op.lambda_star,
        op.cp_star,
        method.as_str()
    ));
    let (mut winds, mut cmds, mut progress) = (
        Box::pin(wind_sub.async_stream()),
        Box::pin(cmd_sub.async_stream()),
        Box::pin(progress_sub.async_stream()),
    );

    let mut expected_wind = 0u64;
    let mut queue: VecDeque<WindSample> = VecDeque::new();
    // Steady-state: samples waiting for their command (and missing ones waiting their turn).
    let mut pending: VecDeque<(WindSample, PlantState)> = VecDeque::new();
    // Dynamic: the carried state and the sample under way.
    let mut carried: Option<PlantState> = None;
    let mut active: Option<Active> = None;
    // Paced dynamic: the latest command (zero-order hold) and the step timer.
    let mut latest_cmd: Option<TorqueCommand> = None;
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

    // Starts the next queued sample of the dynamic loop (publishing missing ones on the way).
    let start_next = |queue: &mut VecDeque<WindSample>,
                      carried: &mut Option<PlantState>|
     -> Result<Option<Active>> {
        while let Some(w) = queue.pop_front() {
            if !w.valid {
                *carried = None;
                out.missing(&w)?;
                continue;
            }
            let st = carried
                .get_or_insert_with(|| out.plant.initial_state(w.true_speed, op.lambda_star));
            out.state(
                w.sequence,
                0,
                w.header.stamp.as_secs_f64(),
                st,
                w.true_speed,
                None,
            )?;
            let run = SampleRun::new(w.true_speed, w.duration, settings);
            return Ok(Some(Active {
                wind: w,
                run,
                step: 0,
                regime: None,
            }));
        }
        Ok(None)
    };

    loop {
        tokio::select! {
            m = winds.next() => {
                let (w, _) = m.context("wind stream ended")?.map_err(|e| anyhow!("wind: {e:?}"))?;
                if w.sequence != expected_wind {
                    bail!("wind sample {} arrived where {} was expected: a sample was lost or repeated", w.sequence, expected_wind);
                }
                expected_wind += 1;
                gate.admit(&out.published, &node).await?;
                match method {
                    Method::SteadyState => {
                        // The equilibrium of this wind; the controller answers with its torque.
                        let st = out.plant.initial_state(w.true_speed, op.lambda_star);
                        if w.valid {
                            out.state(w.sequence, 0, w.header.stamp.as_secs_f64(), &st, w.true_speed, None)?;
                        }
                        pending.push_back((w, st));
                        flush_missing(&mut pending, &out)?;
                    }
                    Method::Dynamic => {
                        if paced_dynamic {
                            // A new sample ends the one under way, if it has not ended by time.
                            if let Some(a) = active.take() {
                                out.finish(&a)?;
                            }
                            queue.push_back(w);
                            active = start_next(&mut queue, &mut carried)?;
                        } else {
                            queue.push_back(w);
                            if active.is_none() {
                                active = start_next(&mut queue, &mut carried)?;
                            }
                        }
                    }
                }
            }
            c = cmds.next() => {
                let (c, _) = c.context("command stream ended")?.map_err(|e| anyhow!("torque command: {e:?}"))?;
                gate.admit(&out.published, &node).await?;
                let cmd = command_of(&c).ok_or_else(|| anyhow!("torque command {}/{} has unknown regime {} or pitch mode {}", c.sequence, c.step, c.regime, c.pitch_mode))?;
                match method {
                    Method::SteadyState => {
                        let Some((w, st)) = pending.pop_front() else {
                            bail!("torque command for sample {} with no sample waiting", c.sequence);
                        };
                        if c.sequence != w.sequence || c.step != 0 {
                            bail!("torque command {}/{} arrived where {}/0 was expected", c.sequence, c.step, w.sequence);
                        }
                        let e = out.plant.steady_energy(&st, &cmd, w.duration);
                        out.energy(&w, Some(cmd.regime), e, 0, 0.0, true)?;
                        flush_missing(&mut pending, &out)?;
                    }
                    Method::Dynamic if paced_dynamic => latest_cmd = Some(cmd),
                    Method::Dynamic => {
                        let Some(a) = active.as_mut() else {
                            bail!("torque command {}/{} with no sample under way", c.sequence, c.step);
                        };
                        if c.sequence != a.wind.sequence || c.step != a.step {
                            bail!("torque command {}/{} arrived where {}/{} was expected", c.sequence, c.step, a.wind.sequence, a.step);
                        }
                        let st = carried.as_mut().context("no plant state")?;
                        a.run.apply(&out.plant, st, &cmd);
                        a.step += 1;
                        a.regime = Some(cmd.regime);
                        if a.run.finished() {
                            out.finish(a)?;
                            active = start_next(&mut queue, &mut carried)?;
                        } else {
                            let t = a.wind.header.stamp.as_secs_f64() + a.run.elapsed();
                            out.state(a.wind.sequence, a.step, t, st, a.wind.true_speed, Some(&cmd))?;
                        }
                    }
                }
            }
            _ = timer.tick(), if paced_dynamic => {
                gate.admit(&out.published, &node).await?;
                if let (Some(a), Some(st)) = (active.as_mut(), carried.as_mut()) {
                    // Real communication delay: the last command received is applied.
                    let cmd = latest_cmd.unwrap_or(TorqueCommand {
                        regime: turbine.regime(a.wind.measured_speed),
                        torque_ref: 0.0,
                        pitch: PitchMode::Optimal,
                    });
                    a.run.apply(&out.plant, st, &cmd);
                    a.step += 1;
                    a.regime = Some(cmd.regime);
                    let t = a.wind.header.stamp.as_secs_f64() + a.run.elapsed();
                    out.state(a.wind.sequence, a.step, t, st, a.wind.true_speed, Some(&cmd))?;
                    if a.run.finished() {
                        out.finish(a)?;
                        active = None;
                    }
                }
            }
            p = progress.next() => {
                let (p, _) = p.context("progress stream ended")?.map_err(|e| anyhow!("progress: {e:?}"))?;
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

/// Publishes the missing samples at the front of the steady-state queue (they need no command),
/// keeping the energy messages in sample order.
fn flush_missing(pending: &mut VecDeque<(WindSample, PlantState)>, out: &Outputs) -> Result<()> {
    while pending.front().is_some_and(|(w, _)| !w.valid) {
        if let Some((w, _)) = pending.pop_front() {
            out.missing(&w)?;
        }
    }
    Ok(())
}
