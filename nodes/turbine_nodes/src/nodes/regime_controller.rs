//! `regime_controller`: the MPPT / regime controller. It sees only measurements — the measured
//! wind speed and the generator speed — and publishes the torque reference for each control step.

use std::collections::BTreeMap;

use crate::{
    StudyParams, command_msg, outlive_recorder, recorder_acks, step_qos, topics, wind_qos,
};
use anyhow::{Context as _, Result};
use futures::StreamExt;
use turbine_core::control::RegimeController;
use turbine_core::model::signals::Measurement;
use turbine_core::{Turbine, TurbineParams};
use turbine_interfaces::{GeneratorState, StudyProgress, TorqueCommand, WindSample};
use turbine_ros::node::{NodeHost, latched_qos};

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let (mut params, mut study) = (TurbineParams::default(), StudyParams::default());
    let mut node = host.start("regime_controller", args, &mut [&mut params, &mut study])?;
    study.validate()?;
    let turbine = Turbine::new(params)?;
    let controller = RegimeController::new(&turbine);
    let wind_sub = node.subscription::<WindSample>(topics::WIND, &wind_qos())?;
    let state_sub = node.subscription::<GeneratorState>(topics::GENERATOR_STATE, &step_qos())?;
    let progress_sub =
        node.subscription::<StudyProgress>(topics::STUDY_PROGRESS, &latched_qos())?;
    let cmd_pub = node.publisher::<TorqueCommand>(topics::TORQUE_COMMAND, &step_qos())?;
    let mut recorder = (!study.record.is_empty())
        .then(|| recorder_acks(&mut node))
        .transpose()?;
    node.info(&format!(
        "controller ready: k* = {:.1} N m s², m_nom = {:.0} N m, regime III {}",
        turbine.k_opt(),
        turbine.rated_generator_torque(),
        turbine.regime3_law().as_str()
    ));

    // Measured wind per sample; states that came before their wind sample wait for it.
    let mut wind: BTreeMap<u64, f64> = BTreeMap::new();
    let mut expected_wind = 0u64;
    let mut waiting: Vec<GeneratorState> = Vec::new();
    let (mut winds, mut states, mut progress) = (
        Box::pin(wind_sub.async_stream()),
        Box::pin(state_sub.async_stream()),
        Box::pin(progress_sub.async_stream()),
    );
    let answer = |s: &GeneratorState, v: f64| -> Result<()> {
        let cmd = controller.command(&Measurement {
            wind_speed: v,
            generator_speed: s.generator_speed,
        });
        cmd_pub
            .publish(command_msg(
                &cmd,
                s.sequence,
                s.step,
                s.header.stamp.as_secs_f64(),
            ))
            .map_err(|e| anyhow::anyhow!("publishing torque command {}: {e:?}", s.sequence))
    };
    loop {
        tokio::select! {
            m = winds.next() => {
                let (m, _) = m.context("wind stream ended")?.map_err(|e| anyhow::anyhow!("wind: {e:?}"))?;
                if m.sequence != expected_wind {
                    anyhow::bail!("wind sample {} arrived where {} was expected: a sample was lost or repeated", m.sequence, expected_wind);
                }
                expected_wind += 1;
                if m.valid {
                    wind.insert(m.sequence, m.measured_speed);
                    let (ready, rest): (Vec<_>, Vec<_>) =
                        waiting.drain(..).partition(|s| s.sequence == m.sequence);
                    waiting = rest;
                    for s in ready {
                        answer(&s, m.measured_speed)?;
                    }
                }
            }
            s = states.next() => {
                let (s, _) = s.context("state stream ended")?.map_err(|e| anyhow::anyhow!("generator state: {e:?}"))?;
                // Samples before this one are done (the plant works through them in order).
                while let Some((&k, _)) = wind.first_key_value() {
                    if k >= s.sequence { break; }
                    wind.remove(&k);
                }
                match wind.get(&s.sequence) {
                    Some(&v) => answer(&s, v)?,
                    None => waiting.push(s),
                }
            }
            p = progress.next() => {
                let (p, _) = p.context("progress stream ended")?.map_err(|e| anyhow::anyhow!("progress: {e:?}"))?;
                if p.complete {
                    node.info("study complete");
                    if let Some(acks) = recorder.as_mut() {
                        outlive_recorder(acks, &node).await?;
                    }
                    return Ok(());
                }
            }
        }
    }
}
