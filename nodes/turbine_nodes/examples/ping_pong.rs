//! The transport's own floor for the lockstep loop: a bare ros2-client ping-pong with the
//! plant's `GeneratorState` one way and the controller's `TorqueCommand` the other, on the
//! study's QoS (`step_qos`, readers as the nodes make them) and a single-threaded tokio runtime
//! per process, as the nodes run — but none of the study's logic. `scripts/bench-dds` prints the
//! dynamic lockstep loop's control steps per second as a ratio of its round trips per second.
//!
//! ```text
//! cargo build --release -p turbine_nodes --example ping_pong
//! ROS_DOMAIN_ID=17 target/release/examples/ping_pong pong &
//! ROS_DOMAIN_ID=17 target/release/examples/ping_pong ping 10
//! ```
//!
//! `ping SECONDS` sends a state, waits for the command that answers it, and repeats: one
//! second of warm-up, then SECONDS measured. It prints the round trips per second and the
//! median round trip. `pong` answers every state and exits when the ping ends (a state with
//! `step` = `u32::MAX`).

use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, anyhow, bail};
use futures::StreamExt;
use turbine_interfaces::{GeneratorState, TorqueCommand};
use turbine_nodes::{reader_qos, step_qos};
use turbine_ros::args::RosArgs;
use turbine_ros::node::NodeHost;

const STATE: &str = "/ping_pong/state";
const COMMAND: &str = "/ping_pong/command";
/// The state that ends the exchange.
const LAST_STEP: u32 = u32::MAX;

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let result = runtime.block_on(async {
        match args.iter().map(String::as_str).collect::<Vec<_>>()[..] {
            ["pong"] => pong().await,
            ["ping", seconds] => {
                let seconds: f64 = seconds
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s > 0.0)
                    .ok_or_else(|| anyhow!("SECONDS must be a number > 0, got `{seconds}`"))?;
                ping(seconds).await
            }
            _ => bail!("usage: ping_pong pong | ping_pong ping SECONDS"),
        }
    });
    runtime.shutdown_background();
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Answers every state with a command of the same key.
async fn pong() -> Result<()> {
    let host = NodeHost::standalone();
    let mut node = host.start("ping_pong_pong", RosArgs::default(), &mut [])?;
    let states = node.subscription::<GeneratorState>(STATE, &reader_qos(step_qos()))?;
    let commands = node.publisher::<TorqueCommand>(COMMAND, &step_qos())?;
    let mut stream = Box::pin(states.async_stream());
    loop {
        let (s, _) = stream
            .next()
            .await
            .context("state stream ended")?
            .map_err(|e| anyhow!("state: {e:?}"))?;
        if s.step == LAST_STEP {
            return Ok(());
        }
        commands
            .publish(TorqueCommand {
                sequence: s.sequence,
                step: s.step,
                torque_ref: -s.generator_speed,
                ..TorqueCommand::default()
            })
            .map_err(|e| anyhow!("publishing command {}: {e:?}", s.sequence))?;
    }
}

/// Round trips for one second of warm-up, then `seconds` measured.
async fn ping(seconds: f64) -> Result<()> {
    let host = NodeHost::standalone();
    let mut node = host.start("ping_pong_ping", RosArgs::default(), &mut [])?;
    let states = node.publisher::<GeneratorState>(STATE, &step_qos())?;
    let commands = node.subscription::<TorqueCommand>(COMMAND, &reader_qos(step_qos()))?;
    let mut replies = Box::pin(commands.async_stream());
    let trip = |sequence: u64, step: u32| {
        states
            .publish(GeneratorState {
                sequence,
                step,
                generator_speed: sequence as f64,
                ..GeneratorState::default()
            })
            .map_err(|e| anyhow!("publishing state {sequence}: {e:?}"))
    };
    // The first states may leave before the pong's reader has matched this writer (and are
    // lost then): send state 0 every 250 ms until it is answered.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        trip(0, 0)?;
        match tokio::time::timeout(Duration::from_millis(250), replies.next()).await {
            Ok(Some(Ok((c, _)))) if c.sequence == 0 => break,
            Ok(Some(Ok(_))) | Err(_) => {}
            Ok(Some(Err(e))) => bail!("command: {e:?}"),
            Ok(None) => bail!("command stream ended"),
        }
        if Instant::now() >= deadline {
            bail!(
                "no pong answered on {COMMAND} within 60 s (is `ping_pong pong` running on this ROS_DOMAIN_ID?)"
            );
        }
    }
    let warm_up = Duration::from_secs(1);
    let measured = Duration::from_secs_f64(seconds);
    let start = Instant::now();
    let mut sequence = 1u64;
    let mut round_trips = Vec::new();
    let mut measuring_since = None;
    let end = loop {
        let sent = Instant::now();
        trip(sequence, 0)?;
        loop {
            let (c, _) = tokio::time::timeout(Duration::from_secs(10), replies.next())
                .await
                .map_err(|_| anyhow!("no command for state {sequence} within 10 s"))?
                .context("command stream ended")?
                .map_err(|e| anyhow!("command: {e:?}"))?;
            if c.sequence == sequence {
                break;
            }
        }
        let now = Instant::now();
        sequence += 1;
        match measuring_since {
            None if now - start >= warm_up => measuring_since = Some((now, sequence)),
            None => {}
            Some((since, _)) => {
                round_trips.push(now - sent);
                if now - since >= measured {
                    break now;
                }
            }
        }
    };
    trip(sequence, LAST_STEP)?;
    let (since, first) = measuring_since.context("never measured")?;
    let elapsed = (end - since).as_secs_f64();
    let n = sequence - first;
    round_trips.sort();
    let median = round_trips[round_trips.len() / 2].as_secs_f64() * 1e6;
    println!(
        "ros2-client ping-pong: {n} round trips in {elapsed:.2} s = {:.0} round trips/s, median {median:.1} us",
        n as f64 / elapsed
    );
    // Let the last state leave before the participant goes.
    tokio::time::sleep(Duration::from_millis(200)).await;
    Ok(())
}
