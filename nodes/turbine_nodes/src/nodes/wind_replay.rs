//! `wind_replay`: replays a wind series as `turbine_msgs/msg/WindSample` on simulated time and
//! publishes `/clock`. In lockstep it keeps at most `window` samples ahead of the accountant; paced,
//! it publishes one sample every `duration / speedup` wall seconds.

use std::time::Duration;

use crate::watch::{self, ProgressWatch};
use crate::{
    MAX_WINDOW, StudyParams, WindParams, outlive_recorder, recorder_acks, topics, wind_qos,
};
use anyhow::{Context as _, Result};
use futures::StreamExt;
use turbine_core::TurbineParams;
use turbine_core::parameter_struct;
use turbine_interfaces::{Clock, Header, StudyProgress, Time, WindSample};
use turbine_ros::node::{NodeHost, latched_qos};

parameter_struct! {
    /// Replay settings.
    pub struct ReplayParams {
        /// Samples published ahead of the slowest turbine in lockstep (1 to 24; the accountant
        /// reports progress every `progress_every` = 8 samples).
        window: i64 = 24,
    }
}

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let (mut turbine, mut study, mut wind, mut settings) = (
        TurbineParams::default(),
        StudyParams::default(),
        WindParams::default(),
        ReplayParams::default(),
    );
    let mut node = host.start(
        "wind_replay",
        args,
        &mut [&mut turbine, &mut study, &mut wind, &mut settings],
    )?;
    turbine.validate()?;
    study.validate()?;
    if !(1..=MAX_WINDOW).contains(&settings.window) {
        anyhow::bail!(
            "parameter `window` must be between 1 and {MAX_WINDOW}, got {}",
            settings.window
        );
    }
    let series = wind.read()?;
    let (turbulence_intensity, turbulence_seed) = wind.turbulence()?;
    if turbulence_intensity > 0.0 && study.method()? != turbine_core::study::Method::Dynamic {
        anyhow::bail!(
            "parameter `turbulence_intensity` needs the dynamic method (`method: dynamic`): the steady-state method has no control period"
        );
    }
    let window = settings.window as u64;
    let wind_pub = node.publisher::<WindSample>(topics::WIND, &wind_qos())?;
    // /clock like the wind (RELIABLE, TRANSIENT_LOCAL): a recorder that joins a moment late
    // still gets every tick (subscribers asking for less, as ROS's BEST_EFFORT ones, match too).
    let clock_pub = node.publisher::<Clock>(topics::CLOCK, &wind_qos())?;
    let progress_sub =
        node.subscription::<StudyProgress>(topics::STUDY_PROGRESS, &latched_qos())?;
    let mut recorder = (!study.record.is_empty())
        .then(|| recorder_acks(&mut node))
        .transpose()?;
    let total = series.len() as u64;
    node.info(&format!(
        "replaying {} ({} rows, {} valid, step {} s) {}",
        series.path,
        total,
        series.valid(),
        series.step_s,
        if study.paced() {
            format!("paced at {} x real time", study.speedup)
        } else {
            format!("in lockstep, window {window}")
        }
    ));
    let sample = |i: u64| {
        let s = &series.samples[i as usize];
        let t = s.time_ms as f64 / 1000.0;
        WindSample {
            header: Header::at(t),
            sequence: i,
            total,
            valid: s.value.is_some(),
            // No sensor error model yet: the sensor reports the wind at the rotor.
            measured_speed: s.value.unwrap_or(0.0),
            true_speed: s.value.unwrap_or(0.0),
            duration: series.step_s,
            turbulence_intensity,
            turbulence_seed,
        }
    };
    let publish = |i: u64| -> Result<()> {
        let m = sample(i);
        clock_pub
            .publish(Clock {
                clock: m.header.stamp.clone(),
            })
            .map_err(|e| anyhow::anyhow!("publishing /clock: {e:?}"))?;
        wind_pub
            .publish(m)
            .map_err(|e| anyhow::anyhow!("publishing wind sample {i}: {e:?}"))
    };
    let mut progress = Box::pin(progress_sub.async_stream());
    // Every node gives up on a study whose accountant has gone silent (crate::watch).
    let mut peers = ProgressWatch::new(study.peer_timeout);
    let mut next_progress = async || -> Result<StudyProgress> {
        let (m, _) = progress
            .next()
            .await
            .context("study progress stream ended")?
            .map_err(|e| anyhow::anyhow!("reading study progress: {e:?}"))?;
        Ok(m)
    };
    let mut next = 0u64;
    if study.paced() {
        let start = tokio::time::Instant::now();
        let wall_step = Duration::from_secs_f64(series.step_s / study.speedup);
        let t0 = series.samples[0].time_ms as f64 / 1000.0;
        let mut tick = tokio::time::interval(Duration::from_millis(50));
        while next < total {
            let due = start + wall_step * next as u32;
            tokio::select! {
                _ = tokio::time::sleep_until(due) => {
                    publish(next)?;
                    next += 1;
                }
                _ = tick.tick() => {
                    // /clock between samples: simulated = speed-up × wall time.
                    let sim = t0 + start.elapsed().as_secs_f64() * study.speedup;
                    let _ = clock_pub.publish(Clock { clock: Time::from_secs_f64(sim) });
                }
                m = next_progress() => peers.heard(&m?, tokio::time::Instant::now())?,
                _ = watch::until(peers.deadline()) => return Err(peers.lost()),
            }
        }
    }
    while !study.paced() && next < total.min(window) {
        publish(next)?;
        next += 1;
    }
    loop {
        let m = tokio::select! {
            m = next_progress() => m?,
            _ = watch::until(peers.deadline()) => return Err(peers.lost()),
        };
        peers.heard(&m, tokio::time::Instant::now())?;
        if m.complete {
            node.info("study complete");
            if let Some(acks) = recorder.as_mut() {
                outlive_recorder(acks, &node).await?;
            }
            return Ok(());
        }
        while !study.paced() && next < total && next < m.samples_done + window {
            publish(next)?;
            next += 1;
        }
    }
}
