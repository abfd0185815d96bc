//! `regime_controller`: the MPPT / regime controller. It sees only measurements — the
//! anemometer's wind and the generator speed of each `generator_state` — and publishes the torque
//! reference for each control step. With `compensate` it divides it by the torque monitor's γ̂,
//! within the converter's limit `max_torque_pu` (it still never knows γ).
//!
//! With a monitor in the dynamic method it answers a state once the monitor's `gamma_estimate`
//! of that state is in (the monitor is in the loop: it can never fall behind, and a compensating
//! answer is the same as in-process); compensating in the steady-state method, it answers
//! sample `n` once the monitor's `monitor_sample` of sample `n − 1` is in.

use std::collections::{BTreeMap, VecDeque};

use crate::watch::{self, ProgressWatch};
use crate::{
    StudyParams, WRITER_LOOKUP, command_msg, energy_qos, outlive_recorder, reader_qos,
    recorder_acks, state_of, step_qos, topics, wind_qos,
};
use anyhow::{Context as _, Result, anyhow, bail};
use futures::StreamExt;
use futures::stream::BoxStream;
use turbine_core::study::Method;
use turbine_core::study::graph::ControllerCore;
use turbine_core::{Turbine, TurbineParams};
use turbine_interfaces::{
    GammaEstimate, GeneratorState, MonitorSample, StudyProgress, TorqueCommand, WindSample,
};
use turbine_ros::node::{NodeHost, latched_qos};

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let (mut params, mut study) = (TurbineParams::default(), StudyParams::default());
    let mut node = host.start("regime_controller", args, &mut [&mut params, &mut study])?;
    study.validate()?;
    let method = study.method()?;
    let turbine = Turbine::new(params)?;
    let core = ControllerCore::new(&turbine, study.compensate);
    let wind_sub = node.subscription::<WindSample>(topics::WIND, &reader_qos(wind_qos()))?;
    let state_sub =
        node.subscription::<GeneratorState>(topics::GENERATOR_STATE, &reader_qos(step_qos()))?;
    let progress_sub =
        node.subscription::<StudyProgress>(topics::STUDY_PROGRESS, &latched_qos())?;
    let cmd_pub = node.publisher::<TorqueCommand>(topics::TORQUE_COMMAND, &step_qos())?;
    // Paced, nothing waits (the plant steps on its own clock): the latest estimate is used.
    let per_state = study.monitor && method == Method::Dynamic && !study.paced();
    let latest_only = study.monitor && method == Method::Dynamic && study.paced();
    let per_sample = study.compensate && method == Method::SteadyState;
    let estimate_sub = (per_state || latest_only)
        .then(|| {
            node.subscription::<GammaEstimate>(topics::GAMMA_ESTIMATE, &reader_qos(step_qos()))
        })
        .transpose()?;
    let sample_sub = per_sample
        .then(|| {
            node.subscription::<MonitorSample>(topics::MONITOR_SAMPLE, &reader_qos(energy_qos()))
        })
        .transpose()?;
    let mut recorder = (!study.record.is_empty())
        .then(|| recorder_acks(&mut node))
        .transpose()?;
    node.info(&format!(
        "controller ready: k* = {:.1} N m s², m_nom = {:.0} N m, regime III {}{}",
        turbine.k_opt(),
        turbine.rated_generator_torque(),
        turbine.regime3_law().as_str(),
        if core.compensates() {
            format!(
                ", compensating within {} m_nom",
                turbine.params().max_torque_pu
            )
        } else {
            String::new()
        }
    ));

    let mut winds = Box::pin(wind_sub.async_stream());
    let mut states = Box::pin(state_sub.async_stream());
    let mut progress = Box::pin(progress_sub.async_stream());
    // Every node gives up on a study whose accountant has gone silent (crate::watch).
    let mut peers = ProgressWatch::new(study.peer_timeout);
    let mut estimates: BoxStream<'_, Result<GammaEstimate>> = match &estimate_sub {
        Some(s) => s
            .async_stream()
            .map(|m| {
                m.map(|(m, _)| m)
                    .map_err(|e| anyhow!("gamma estimate: {e:?}"))
            })
            .boxed(),
        None => futures::stream::pending().boxed(),
    };
    let mut samples: BoxStream<'_, Result<MonitorSample>> = match &sample_sub {
        Some(s) => s
            .async_stream()
            .map(|m| {
                m.map(|(m, _)| m)
                    .map_err(|e| anyhow!("monitor sample: {e:?}"))
            })
            .boxed(),
        None => futures::stream::pending().boxed(),
    };
    let mut expected_wind = 0u64;
    let mut waiting: VecDeque<GeneratorState> = VecDeque::new();
    // γ̂ by the state it follows (dynamic), or after each sample (steady-state).
    let mut by_state: BTreeMap<(u64, u32), f64> = BTreeMap::new();
    let mut by_sample: BTreeMap<u64, f64> = BTreeMap::new();
    let mut last_state: Option<(u64, u32)> = None;
    let mut latest_gamma_hat = 1.0;
    loop {
        tokio::select! {
            m = winds.next() => {
                // Only checked: the controller reads the wind from the plant's anemometer.
                let (m, info) = m.context("wind stream ended")?.map_err(|e| anyhow!("wind: {e:?}"))?;
                if m.sequence != expected_wind {
                    let from = node.describe_writer(info.publisher_gid(), WRITER_LOOKUP).await;
                    bail!("wind sample {} arrived where {} was expected: a sample was lost or repeated (from {from})", m.sequence, expected_wind);
                }
                expected_wind += 1;
            }
            s = states.next() => {
                let (s, _) = s.context("state stream ended")?.map_err(|e| anyhow!("generator state: {e:?}"))?;
                // The steady-state method's settled states need no answer.
                if method == Method::SteadyState && s.commanded {
                    continue;
                }
                let key = (s.sequence, s.step);
                if let Some(k) = last_state.filter(|k| key <= *k) {
                    bail!("generator state {}/{} arrived after {}/{}: a state was repeated", key.0, key.1, k.0, k.1);
                }
                last_state = Some(key);
                waiting.push_back(s);
            }
            e = estimates.next() => {
                let e = e.context("gamma estimates ended")??;
                if latest_only {
                    latest_gamma_hat = e.gamma_hat;
                } else {
                    by_state.insert((e.sequence, e.step), e.gamma_hat);
                }
            }
            m = samples.next() => {
                let m = m.context("monitor samples ended")??;
                by_sample.insert(m.sequence, m.gamma_hat);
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
        // Answer every state whose estimate is in, in order.
        while let Some(s) = waiting.front() {
            let key = (s.sequence, s.step);
            let gamma_hat = if per_state {
                match by_state.remove(&key) {
                    Some(g) => g,
                    None => break,
                }
            } else if per_sample && s.sequence > 0 {
                // The estimate after every sample before this one (a missing sample too has
                // its summary).
                while by_sample
                    .first_key_value()
                    .is_some_and(|(&n, _)| n + 1 < s.sequence)
                {
                    by_sample.pop_first();
                }
                match by_sample.get(&(s.sequence - 1)) {
                    Some(&g) => g,
                    None => break,
                }
            } else {
                latest_gamma_hat
            };
            let state = state_of(s);
            let (cmd, scale) = core.answer(&state, gamma_hat);
            cmd_pub
                .publish(command_msg(&cmd, key.0, key.1, state.time, scale))
                .map_err(|e| anyhow!("publishing torque command {}/{}: {e:?}", key.0, key.1))?;
            waiting.pop_front();
        }
    }
}
