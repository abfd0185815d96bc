//! `torque_monitor`: sees what a real turbine's controller has — the speed measurement and the
//! metered electrical power of each `generator_state`, the torque reference of each
//! `torque_command` — never γ. It estimates γ̂ online (a Kalman filter with γ as a random walk)
//! and detects a deviation from nominal torque (CUSUM), publishing `gamma_estimate` after every
//! state, a `monitor_sample` summary per wind sample (for the accountant and, in the
//! steady-state method, a compensating controller) and the ROS standard `/diagnostics`, as
//! `diagnostic_updater` would: a status named `<node>: torque deviation`, `hardware_id` the
//! turbine's namespace, levels OK / WARN / ERROR / STALE.

use std::collections::{BTreeMap, VecDeque};

use crate::watch::{self, ProgressWatch};
use crate::{
    StudyParams, WRITER_LOOKUP, energy_qos, outlive_recorder, reader_qos, recorder_acks, state_of,
    step_qos, topics,
};
use anyhow::{Context as _, Result, anyhow, bail};
use futures::StreamExt;
use turbine_core::monitor::{AlarmLevel, Estimate, MonitorParams};
use turbine_core::study::Method;
use turbine_core::study::graph::MonitorCore;
use turbine_core::{Turbine, TurbineParams};
use turbine_interfaces::{
    Byte, DiagnosticArray, DiagnosticStatus, GammaEstimate, GeneratorState, Header, KeyValue,
    MonitorSample, SampleEnergy, StudyProgress, TorqueCommand,
};
use turbine_ros::node::{NodeHost, latched_qos};

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let (mut params, mut study, mut monitor_params) = (
        TurbineParams::default(),
        StudyParams::default(),
        MonitorParams::default(),
    );
    let mut node = host.start(
        "torque_monitor",
        args,
        &mut [&mut params, &mut study, &mut monitor_params],
    )?;
    study.validate()?;
    monitor_params.validate()?;
    let method = study.method()?;
    let turbine = Turbine::new(params)?;
    let mut core = MonitorCore::new(&turbine, method, &monitor_params, study.compensate)?;
    if study.paced() {
        core = core.paced();
    }
    let state_sub =
        node.subscription::<GeneratorState>(topics::GENERATOR_STATE, &reader_qos(step_qos()))?;
    let cmd_sub =
        node.subscription::<TorqueCommand>(topics::TORQUE_COMMAND, &reader_qos(step_qos()))?;
    let energy_sub =
        node.subscription::<SampleEnergy>(topics::SAMPLE_ENERGY, &reader_qos(energy_qos()))?;
    let progress_sub =
        node.subscription::<StudyProgress>(topics::STUDY_PROGRESS, &latched_qos())?;
    let estimate_pub = node.publisher::<GammaEstimate>(topics::GAMMA_ESTIMATE, &step_qos())?;
    let sample_pub = node.publisher::<MonitorSample>(topics::MONITOR_SAMPLE, &energy_qos())?;
    let diagnostics_pub =
        node.publisher::<DiagnosticArray>(topics::DIAGNOSTICS, &turbine_ros::node::data_qos(10))?;
    let mut recorder = (!study.record.is_empty())
        .then(|| recorder_acks(&mut node))
        .transpose()?;
    let hardware_id = node.identity().namespace.clone();
    let status_name = format!("{}: torque deviation", node.identity().name);
    node.info(&format!(
        "monitor ready: meter accuracy {} %, CUSUM k = {}, h = {}, method {}",
        monitor_params.monitor_meter_accuracy_pct,
        monitor_params.cusum_drift,
        monitor_params.cusum_threshold,
        method.as_str()
    ));

    let diagnostics = |e: &Estimate, t: f64| {
        let message = match e.level {
            AlarmLevel::Ok => "torque as commanded".to_string(),
            AlarmLevel::Warn => format!("torque deviates: gamma_hat = {:.4}", e.gamma_hat),
            AlarmLevel::Error => format!(
                "torque deviates and the compensation is at the converter's limit: gamma_hat = {:.4}",
                e.gamma_hat
            ),
            AlarmLevel::Stale => "no usable measurement yet".to_string(),
        };
        let kv = |key: &str, value: String| KeyValue {
            key: key.into(),
            value,
        };
        diagnostics_pub.publish(DiagnosticArray {
            header: Header::at(t),
            status: vec![DiagnosticStatus {
                level: Byte(e.level.code()),
                name: status_name.clone(),
                message,
                hardware_id: hardware_id.clone(),
                values: vec![
                    kv("gamma_hat", format!("{}", e.gamma_hat)),
                    kv("gamma_std", format!("{}", e.gamma_std)),
                    kv("statistic", format!("{}", e.statistic)),
                    kv("threshold", format!("{}", monitor_params.cusum_threshold)),
                ],
            }],
        })
    };

    let (mut states, mut cmds, mut energies, mut progress) = (
        Box::pin(state_sub.async_stream()),
        Box::pin(cmd_sub.async_stream()),
        Box::pin(energy_sub.async_stream()),
        Box::pin(progress_sub.async_stream()),
    );
    // Every node gives up on a study whose accountant has gone silent (crate::watch).
    let mut peers = ProgressWatch::new(study.peer_timeout);
    // States wait for the command of the period they end; samples wait for all their states.
    let mut waiting: VecDeque<GeneratorState> = VecDeque::new();
    let mut energies_waiting: VecDeque<SampleEnergy> = VecDeque::new();
    let mut states_taken: BTreeMap<u64, u32> = BTreeMap::new();
    let mut last_state: Option<(u64, u32)> = None;
    let mut last_command: Option<(u64, u32)> = None;
    let mut expected_energy = 0u64;
    // Samples before this one are summarised.
    let mut summarised = 0u64;
    let publish_summary = |summary: &turbine_core::study::graph::SampleSummary,
                           t: f64|
     -> Result<()> {
        sample_pub
            .publish(MonitorSample {
                header: Header::at(t),
                sequence: summary.sequence,
                gamma_hat: summary.estimate.gamma_hat,
                gamma_std: summary.estimate.gamma_std,
                alarm: summary.estimate.level.code(),
                updates: summary.updates,
                alarm_times: summary.alarms.iter().map(|a| a.at).collect(),
                alarm_levels: summary.alarms.iter().map(|a| a.level.code()).collect(),
                alarm_gamma_hats: summary.alarms.iter().map(|a| a.gamma_hat).collect(),
            })
            .map_err(|err| anyhow!("publishing monitor sample {}: {err:?}", summary.sequence))?;
        for a in &summary.alarms {
            let text = format!(
                "torque deviation {}: gamma_hat = {:.4} at {}",
                a.level.name(),
                a.gamma_hat,
                turbine_core::wind::format_time((a.at * 1000.0).round() as i64)
            );
            match a.level {
                AlarmLevel::Error => node.error(&text),
                _ => node.warn(&text),
            }
        }
        Ok(())
    };
    loop {
        tokio::select! {
            s = states.next() => {
                let (s, _) = s.context("state stream ended")?.map_err(|e| anyhow!("generator state: {e:?}"))?;
                let key = (s.sequence, s.step);
                // Lockstep order on one topic: a state before one already taken was repeated.
                if method == Method::Dynamic && last_state.is_some_and(|k| key <= k) {
                    bail!("generator state {}/{} arrived after {}/{}: a state was repeated", key.0, key.1, last_state.map_or(0, |k| k.0), last_state.map_or(0, |k| k.1));
                }
                last_state = Some(key);
                if method == Method::SteadyState && !s.commanded {
                    // The steady-state method's starting states are no measurement (and arrive
                    // a window ahead of the settled ones): counted, not queued.
                    *states_taken.entry(s.sequence).or_default() += 1;
                } else {
                    waiting.push_back(s);
                }
            }
            c = cmds.next() => {
                let (c, _) = c.context("command stream ended")?.map_err(|e| anyhow!("torque command: {e:?}"))?;
                let key = (c.sequence, c.step);
                if last_command.is_some_and(|k| key <= k) {
                    bail!("torque command {}/{} arrived after {}/{}: a command was repeated", key.0, key.1, last_command.map_or(0, |k| k.0), last_command.map_or(0, |k| k.1));
                }
                last_command = Some(key);
                core.command(key, c.torque_ref);
            }
            e = energies.next() => {
                let (e, info) = e.context("energy stream ended")?.map_err(|e| anyhow!("sample energy: {e:?}"))?;
                if e.sequence != expected_energy {
                    let from = node.describe_writer(info.publisher_gid(), WRITER_LOOKUP).await;
                    bail!("sample energy {} arrived where {} was expected: a sample was lost or repeated (from {from})", e.sequence, expected_energy);
                }
                expected_energy += 1;
                energies_waiting.push_back(e);
            }
            _ = watch::until(peers.deadline()) => return Err(peers.lost()),
            p = progress.next() => {
                let (p, _) = p.context("progress stream ended")?.map_err(|e| anyhow!("progress: {e:?}"))?;
                peers.heard(&p, tokio::time::Instant::now())?;
                if p.complete {
                    node.info("study complete");
                    if let Some(acks) = recorder.as_mut() {
                        outlive_recorder(acks, &node).await?;
                    }
                    return Ok(());
                }
            }
        }
        // Take every state whose command is in, in the order published, and summarise every
        // sample whose states are all taken — a sample's summary before any state of a later
        // sample, as in-process.
        loop {
            if let Some(e) = energies_waiting.front() {
                let expected = match (e.valid, method) {
                    (false, _) => 0,
                    (true, Method::SteadyState) => 2,
                    (true, Method::Dynamic) => e.control_steps,
                };
                if states_taken.get(&e.sequence).copied().unwrap_or(0) >= expected {
                    let e = energies_waiting.pop_front().context("sample energy")?;
                    states_taken.remove(&e.sequence);
                    let summary = core.sample_done(e.sequence);
                    summarised = e.sequence + 1;
                    publish_summary(&summary, e.header.stamp.as_secs_f64())?;
                    continue;
                }
            }
            let Some(s) = waiting.front() else { break };
            let out = state_of(s);
            if !core.ready(&out) || out.key.0 > summarised {
                break;
            }
            waiting.pop_front();
            let e = core.state(&out)?;
            *states_taken.entry(out.key.0).or_default() += 1;
            estimate_pub
                .publish(GammaEstimate {
                    header: Header::at(out.time),
                    sequence: out.key.0,
                    step: out.key.1,
                    gamma_hat: e.gamma_hat,
                    gamma_std: e.gamma_std,
                    statistic: e.statistic,
                    alarm: e.level.code(),
                    updated: e.used,
                })
                .map_err(|err| {
                    anyhow!(
                        "publishing gamma estimate {}/{}: {err:?}",
                        out.key.0,
                        out.key.1
                    )
                })?;
            diagnostics(&e, out.time).map_err(|err| anyhow!("publishing /diagnostics: {err:?}"))?;
        }
    }
}
