//! Shared wiring of the nodes: their parameters, topic names and QoS, the conversions between
//! core objects and messages, the nodes' bodies ([`nodes`]), their registry ([`plugins`]), and
//! the process entry points: one node per process ([`run_node`]) or several composed on one DDS
//! participant ([`container`]). No physics here: every number comes from `turbine_core`.

use std::process::ExitCode;

use turbine_core::model::regime::Regime;
use turbine_core::model::signals::{PitchMode, TorqueCommand};
use turbine_core::parameter_struct;
use turbine_core::study::Method;
use turbine_core::study::graph::{EnergyOut, StateOut, WindInput};
use turbine_interfaces as msg;
use turbine_ros::args::RosArgs;
use turbine_ros::node::{NodeHost, RosNode, latched_qos};

pub mod container;
pub mod nodes;
pub mod plugins;
pub mod watch;

/// Topic names, relative to the node's namespace (remap them with `-r from:=to`).
pub mod topics {
    /// Wind samples (replay → controllers, plants).
    pub const WIND: &str = "wind";
    /// Generator state per control step (plant → controller, monitors).
    pub const GENERATOR_STATE: &str = "generator_state";
    /// Torque command per control step (controller → plant).
    pub const TORQUE_COMMAND: &str = "torque_command";
    /// Energy per sample (plant → accountant).
    pub const SAMPLE_ENERGY: &str = "sample_energy";
    /// Running energy (accountant → users).
    pub const ENERGY: &str = "energy";
    /// Flow control and completion (accountant → everyone).
    pub const STUDY_PROGRESS: &str = "study_progress";
    /// Simulated time.
    pub const CLOCK: &str = "/clock";
    /// The bag recorder's acknowledgements to a plant (recorder → plant flow control).
    pub const RECORD_ACK: &str = "record_ack";
    /// The torque monitor's estimate after each generator state (monitor → controller, users).
    pub const GAMMA_ESTIMATE: &str = "gamma_estimate";
    /// The torque monitor's summary of each wind sample (monitor → accountant, controller).
    pub const MONITOR_SAMPLE: &str = "monitor_sample";
    /// ROS diagnostics (`diagnostic_msgs/msg/DiagnosticArray`), as `diagnostic_updater` uses.
    pub const DIAGNOSTICS: &str = "/diagnostics";
    /// Every node's counts of undecodable samples (nodes → accountant, users).
    pub const UNDECODABLE: &str = turbine_ros::inbound::UNDECODABLE_TOPIC;

    /// Topic `topic` of the turbine in namespace `ns` (`/gamma_0_9`, `sample_energy` →
    /// `/gamma_0_9/sample_energy`); an empty `ns` leaves `topic` as it is, so that a relative
    /// name resolves in the node's own namespace.
    pub fn of_turbine(ns: &str, topic: &str) -> String {
        if ns.is_empty() {
            topic.to_string()
        } else {
            format!("{}/{topic}", ns.trim_end_matches('/'))
        }
    }
}

/// How long a node that fails on a sample out of sequence looks in `ros_discovery_info` for the
/// node of the writer that sent it, to name it.
pub const WRITER_LOOKUP: std::time::Duration = std::time::Duration::from_millis(1500);

/// Samples the replay may publish ahead of the slowest turbine's accountant (flow control; well
/// below RustDDS's 64-sample reader cache).
pub const MAX_WINDOW: i64 = 24;

parameter_struct! {
    /// Parameters every node of the study shares.
    pub struct StudyParams {
        /// Energy method: `steady-state` (the paper's, eqs. 16–19) or `dynamic` (closed loop).
        method: String = "steady-state".to_string(),
        /// Simulated time per wall-clock time: 0 runs in lockstep as fast as possible
        /// (deterministic); N > 0 paces the run at N × real time (600: one 10-min sample per
        /// second).
        speedup: f64 = 0.0,
        /// The bag a `bag_recorder` is writing of this study (set by launch's `record:=DIR`).
        /// The node then outlives the recorder: once the study is complete it waits for the
        /// recorder's last `record_ack` (at most 10 s without a word from it), because a
        /// writer that is gone cannot resend what the recorder is still missing.
        record: String = String::new(),
        /// A torque monitor watches each turbine (`torque_monitor`): the controller answers a
        /// state in the dynamic method once the monitor's estimate of it is in, and the
        /// accountant books the monitor's per-sample summaries into the report. Off for a node
        /// started alone; the launch files' `monitor` argument (default `true`) sets it.
        monitor: bool = false,
        /// The controller divides its torque reference by the monitor's γ̂ (within
        /// `max_torque_pu`); needs `monitor`.
        compensate: bool = false,
        /// Fault scenario file (YAML; see the README's "Fault scenarios"); empty: none.
        faults: String = String::new(),
        /// Seconds without a word from the running study after which a node gives up, naming
        /// what it lost: the energy accountant's progress (republished every second) for every
        /// node, and in lockstep the turbines' bookings for the accountant (plus twice the
        /// study's recent pace). A crashed process on another host or a cut link never leaves
        /// the rest waiting. 0: wait forever.
        peer_timeout: f64 = 5.0,
    }
}

impl StudyParams {
    /// The method, validated.
    pub fn method(&self) -> Result<Method, turbine_core::params::ParamError> {
        Method::parse(&self.method).ok_or_else(|| {
            turbine_core::params::ParamError::invalid(
                "method",
                "must be `steady-state` or `dynamic`",
                &self.method,
            )
        })
    }

    /// Validates every field.
    pub fn validate(&self) -> Result<(), turbine_core::params::ParamError> {
        self.method()?;
        if self.compensate && !self.monitor {
            return Err(turbine_core::params::ParamError::invalid(
                "compensate",
                "needs the torque monitor's estimate (`monitor: true`)",
                self.compensate,
            ));
        }
        turbine_core::params::require_non_negative("peer_timeout", self.peer_timeout)?;
        turbine_core::params::require_non_negative("speedup", self.speedup)
    }

    /// The fault scenario (none when `faults` is empty), read and checked as far as a node
    /// can without the wind data (every node that reads it checks the same file).
    pub fn scenario(&self) -> anyhow::Result<turbine_core::faults::FaultScenario> {
        if self.faults.is_empty() {
            return Ok(turbine_core::faults::FaultScenario::default());
        }
        Ok(turbine_core::faults::FaultScenario::load(
            std::path::Path::new(&self.faults),
        )?)
    }

    /// Whether the run is paced.
    pub fn paced(&self) -> bool {
        self.speedup > 0.0
    }
}

/// Wind samples: RELIABLE, TRANSIENT_LOCAL and a history twice the largest window, so that a
/// node that joins late still receives every sample not yet accounted.
pub fn wind_qos() -> ros2_client::QosProfile {
    turbine_ros::node::data_qos(2 * MAX_WINDOW as usize)
        .durability(ros2_client::qos::Durability::TransientLocal)
}

/// Per-step state and command: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 2·window (in steady-state
/// a window of samples is in flight; in the dynamic loop one step).
pub fn step_qos() -> ros2_client::QosProfile {
    wind_qos()
}

/// Energy per sample: as the wind samples, so none is lost to a late accountant.
pub fn energy_qos() -> ros2_client::QosProfile {
    wind_qos()
}

/// Samples a data reader keeps (RustDDS's topic cache holds this many of all writers together,
/// at least 64): far more than the writers' history and the window, so that a burst of foreign
/// samples (a hostile writer's TRANSIENT_LOCAL history, undecodable samples at 50 Hz) cannot
/// push the study's samples out before they are taken.
pub const READER_DEPTH: usize = 1024;

/// The QoS of a reader of a data topic whose writers use `writer` (history takes no part in
/// matching).
pub fn reader_qos(writer: ros2_client::QosProfile) -> ros2_client::QosProfile {
    writer.history(ros2_client::qos::History::KeepLast {
        depth: READER_DEPTH,
    })
}

/// Regime code in messages.
pub fn regime_code(r: Regime) -> u8 {
    msg::regime_code(r.index())
}

/// Regime of a message code.
pub fn regime_of(code: u8) -> Option<Regime> {
    msg::regime_index(code).and_then(Regime::from_index)
}

/// A core command as a message.
pub fn command_msg(
    cmd: &TorqueCommand,
    sequence: u64,
    step: u32,
    stamp: f64,
    torque_scale: f64,
) -> msg::TorqueCommand {
    let (pitch_mode, hold_speed) = match cmd.pitch {
        PitchMode::Optimal => (msg::TorqueCommand::PITCH_OPTIMAL, 0.0),
        PitchMode::LimitRatedSpeed => (msg::TorqueCommand::PITCH_LIMIT_RATED_SPEED, 0.0),
        PitchMode::Hold(w) => (msg::TorqueCommand::PITCH_HOLD, w),
    };
    msg::TorqueCommand {
        header: msg::Header::at(stamp),
        sequence,
        step,
        regime: regime_code(cmd.regime),
        torque_ref: cmd.torque_ref,
        pitch_mode,
        hold_speed,
        torque_scale,
    }
}

/// A plant's state as a message, with what a user watching it sees (β, λ, c_P).
pub fn state_msg(s: &StateOut, (pitch, lambda, cp): (f64, f64, f64)) -> msg::GeneratorState {
    msg::GeneratorState {
        header: msg::Header::at(s.time),
        sequence: s.key.0,
        step: s.key.1,
        commanded: s.commanded,
        period_sequence: s.period.0,
        period_step: s.period.1,
        generator_speed: s.generator_speed,
        true_generator_speed: s.true_generator_speed,
        measured_wind_speed: s.measured_wind_speed,
        machine_torque: s.machine_torque,
        torque_setpoint: s.torque_setpoint,
        pitch,
        tip_speed_ratio: lambda,
        power_coefficient: cp,
        power: s.power,
        measured_power: s.measured_power,
    }
}

/// A state message as the controller and the monitor see it (they need neither the pitch
/// request nor the rotor's wind: those fields are left at their defaults).
pub fn state_of(m: &msg::GeneratorState) -> StateOut {
    StateOut {
        key: (m.sequence, m.step),
        time: m.header.stamp.as_secs_f64(),
        commanded: m.commanded,
        period: (m.period_sequence, m.period_step),
        generator_speed: m.generator_speed,
        true_generator_speed: m.true_generator_speed,
        measured_wind_speed: m.measured_wind_speed,
        rotor_wind_speed: m.measured_wind_speed,
        machine_torque: m.machine_torque,
        torque_setpoint: m.torque_setpoint,
        pitch_mode: PitchMode::Optimal,
        power: m.power,
        measured_power: m.measured_power,
    }
}

/// A sample's energy as a message.
pub fn energy_msg(e: &EnergyOut, gamma: f64) -> msg::SampleEnergy {
    msg::SampleEnergy {
        header: msg::Header::at(e.end_time),
        sequence: e.sequence,
        regime: e
            .regime
            .map_or(msg::TorqueCommand::REGIME_UNKNOWN, regime_code),
        valid: e.valid,
        energy: e.energy_j,
        duration: e.duration,
        gamma,
        control_steps: e.control_steps as u32,
        fast_forwarded: e.fast_forwarded_s,
        settled: e.settled,
        torque_factor: e.torque_factor,
    }
}

/// A wind sample message as the plant takes it.
pub fn wind_input_of(m: &msg::WindSample) -> WindInput {
    WindInput {
        sequence: m.sequence,
        time: m.header.stamp.as_secs_f64(),
        duration: m.duration,
        valid: m.valid,
        true_speed: m.true_speed,
        turbulence_intensity: m.turbulence_intensity,
        turbulence_seed: m.turbulence_seed,
    }
}

/// A message as a core command; `None` for unknown codes.
pub fn command_of(m: &msg::TorqueCommand) -> Option<TorqueCommand> {
    let pitch = match m.pitch_mode {
        msg::TorqueCommand::PITCH_OPTIMAL => PitchMode::Optimal,
        msg::TorqueCommand::PITCH_LIMIT_RATED_SPEED => PitchMode::LimitRatedSpeed,
        msg::TorqueCommand::PITCH_HOLD => PitchMode::Hold(m.hold_speed),
        _ => return None,
    };
    Some(TorqueCommand {
        regime: regime_of(m.regime)?,
        torque_ref: m.torque_ref,
        pitch,
    })
}

/// How long a node waits for a silent bag recorder before it goes on without it (a recorder
/// that was killed cannot say it stopped).
pub const RECORDER_SILENCE: std::time::Duration = std::time::Duration::from_secs(10);

/// The bag recorder's acknowledgements on `record_ack` in the node's namespace.
pub type RecorderAcks =
    std::pin::Pin<Box<dyn futures::Stream<Item = anyhow::Result<msg::RecorderProgress>>>>;

/// Subscribes `record_ack` (latched: a node that subscribes late still gets the last word).
pub fn recorder_acks(node: &mut RosNode) -> anyhow::Result<RecorderAcks> {
    let sub = node.subscription::<msg::RecorderProgress>(topics::RECORD_ACK, &latched_qos())?;
    // The stream owns its subscription.
    let acks = futures::stream::unfold(sub, |sub| async move {
        let m = sub
            .async_take()
            .await
            .map(|(m, _)| m)
            .map_err(|e| anyhow::anyhow!("record_ack: {e:?}"));
        Some((m, sub))
    });
    Ok(Box::pin(acks))
}

/// Waits until the bag recorder has stopped (its acknowledgement with `recording: false`), or
/// until it has been silent for [`RECORDER_SILENCE`].
pub async fn outlive_recorder(acks: &mut RecorderAcks, node: &RosNode) -> anyhow::Result<()> {
    use futures::StreamExt;
    loop {
        match tokio::time::timeout(RECORDER_SILENCE, acks.next()).await {
            Ok(Some(m)) => {
                if !m?.recording {
                    return Ok(());
                }
            }
            Ok(None) => anyhow::bail!("the recorder's acknowledgements ended"),
            Err(_) => {
                node.info(&format!(
                    "no word from the recorder for {RECORDER_SILENCE:?}: stopping without it"
                ));
                return Ok(());
            }
        }
    }
}

/// Runs the node of executable `executable` (see [`plugins::PLUGINS`]) as a process of its
/// own: its arguments from the command line, one current-thread tokio runtime, its own DDS
/// participant. Ctrl-C stops it with an error, unless the node handles its signals itself (the
/// bag recorder finishes its bag on Ctrl-C / SIGTERM and exits 0, as `ros2 bag record` does).
/// An error is printed with its causes (and logged on `/rosout`) and gives exit code 1.
pub fn run_node(executable: &str) -> ExitCode {
    let Some(plugin) = plugins::by_executable(executable) else {
        eprintln!("error: no node `{executable}` in this package");
        return ExitCode::FAILURE;
    };
    let args = match RosArgs::parse(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = end_with_launcher() {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    let Some(runtime) = runtime() else {
        return ExitCode::FAILURE;
    };
    let host = NodeHost::standalone();
    let result = runtime.block_on(async {
        let body = (plugin.run)(args, &host);
        let r = if plugin.handles_signals {
            body.await
        } else {
            tokio::select! {
                r = body => r,
                _ = tokio::signal::ctrl_c() => Err(anyhow::anyhow!("interrupted")),
            }
        };
        if let Err(e) = &r {
            // Also on /rosout, for users who watch only that; give it a moment to leave.
            host.log_fatal(&format!("{e:#}"));
            tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        }
        r
    });
    // RustDDS threads are left to the process exit.
    runtime.shutdown_background();
    print_peak_memory();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// What `turbine launch` puts in the environment of each process it starts: its own pid.
pub const LAUNCHER_PID_ENV: &str = "TURBINE_LAUNCHER_PID";

/// A process started by `turbine launch` ends with it: it gets SIGTERM when the launcher dies,
/// even by SIGKILL (Linux's parent-death signal), as a node must not outlive the run it belongs
/// to and go on talking on the domain. Nothing to do for a process started otherwise.
pub(crate) fn end_with_launcher() -> Result<(), String> {
    let Ok(value) = std::env::var(LAUNCHER_PID_ENV) else {
        return Ok(());
    };
    let pid: i32 = value
        .parse()
        .map_err(|_| format!("{LAUNCHER_PID_ENV}=`{value}`: not a process id"))?;
    nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM)
        .map_err(|e| format!("setting the parent-death signal: {e}"))?;
    // A launcher that died before the line above sends nothing: then stop now.
    if nix::unistd::getppid().as_raw() != pid {
        return Err(format!("its launcher (pid {pid}) is gone"));
    }
    Ok(())
}

/// The runtime of a node process (or of a container): one thread — a node is a chain of short
/// reactions to messages; cross-thread wake-ups would only add latency to each lockstep round
/// trip.
pub(crate) fn runtime() -> Option<tokio::runtime::Runtime> {
    match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(r) => Some(r),
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            None
        }
    }
}

/// Prints the peak resident memory on stderr, as every node process does at its end.
pub(crate) fn print_peak_memory() {
    if let Some(kib) = peak_memory_kib() {
        eprintln!("peak memory (VmHWM): {:.1} MiB", kib as f64 / 1024.0);
    }
}

/// Peak resident memory of this process \[KiB\], from `/proc/self/status` (Linux).
pub fn peak_memory_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// Reads the wind series a node is told to use (`""` = the bundled La Haute Borne 2014 year).
pub fn read_wind(
    file: &str,
    time_column: &str,
    speed_column: &str,
    invalid_as_missing: bool,
) -> Result<turbine_core::Series, turbine_core::wind::SeriesError> {
    let mut options = turbine_core::ReadOptions::wind();
    options.time_column = (!time_column.is_empty()).then(|| time_column.to_string());
    options.value_column = (!speed_column.is_empty()).then(|| speed_column.to_string());
    options.invalid_as_missing = invalid_as_missing;
    if file.is_empty() {
        turbine_core::Series::parse(
            turbine_core::data::DEFAULT_WIND,
            turbine_core::data::DEFAULT_WIND_NAME,
            &options,
        )
    } else {
        turbine_core::Series::read(std::path::Path::new(file), &options)
    }
}

parameter_struct! {
    /// Which wind series: the replay publishes it, the accountant describes it in the report.
    pub struct WindParams {
        /// Wind file (delimited text with a header); empty for the bundled La Haute Borne 2014
        /// year.
        wind_file: String = String::new(),
        /// Time column; empty to detect.
        time_column: String = String::new(),
        /// Wind-speed column; empty to detect.
        speed_column: String = String::new(),
        /// Count invalid values as missing instead of failing.
        invalid_as_missing: bool = false,
        /// Replay only the first N rows (0: all), e.g. a month (4 464 rows) for a quick run.
        max_samples: i64 = 0,
        /// Turbulence intensity σ/mean of a Kaimal (IEC 61400-1) wind the plants synthesise at
        /// the control period around each 10-min mean (dynamic method); 0: the paper's held
        /// means.
        turbulence_intensity: f64 = 0.0,
        /// Seed of the turbulence (the same wind for every plant and the in-process study).
        turbulence_seed: i64 = 1,
    }
}

impl WindParams {
    /// The turbulence settings, validated.
    pub fn turbulence(&self) -> anyhow::Result<(f64, u64)> {
        let ti = self.turbulence_intensity;
        if !(0.0..=1.0).contains(&ti) {
            anyhow::bail!("parameter `turbulence_intensity` must be between 0 and 1, got {ti}");
        }
        if self.turbulence_seed < 0 {
            anyhow::bail!(
                "parameter `turbulence_seed` must be >= 0, got {}",
                self.turbulence_seed
            );
        }
        Ok((ti, self.turbulence_seed as u64))
    }

    /// Reads the series, cut to `max_samples`.
    pub fn read(&self) -> anyhow::Result<turbine_core::Series> {
        if self.max_samples < 0 {
            anyhow::bail!(
                "parameter `max_samples` must be >= 0, got {}",
                self.max_samples
            );
        }
        let mut s = read_wind(
            &self.wind_file,
            &self.time_column,
            &self.speed_column,
            self.invalid_as_missing,
        )?;
        if self.max_samples > 0 && (self.max_samples as usize) < s.samples.len() {
            s = s.truncated(self.max_samples as usize);
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_round_trip() {
        for pitch in [
            PitchMode::Optimal,
            PitchMode::LimitRatedSpeed,
            PitchMode::Hold(0.69),
        ] {
            for regime in Regime::ALL {
                let cmd = TorqueCommand {
                    regime,
                    torque_ref: -123_456.789,
                    pitch,
                };
                let m = command_msg(&cmd, 7, 3, 1.5, 1.25);
                assert_eq!(command_of(&m), Some(cmd));
                assert_eq!((m.sequence, m.step, m.torque_scale), (7, 3, 1.25));
            }
        }
        let mut m = command_msg(
            &TorqueCommand {
                regime: Regime::II,
                torque_ref: 0.0,
                pitch: PitchMode::Optimal,
            },
            0,
            0,
            0.0,
            1.0,
        );
        m.pitch_mode = 9;
        assert_eq!(command_of(&m), None);
        assert_eq!(regime_of(0), None);
        assert_eq!(regime_of(3), Some(Regime::III));
    }

    #[test]
    fn study_params_validate() {
        let mut p = StudyParams::default();
        assert!(p.validate().is_ok());
        p.method = "fast".into();
        assert!(p.validate().unwrap_err().to_string().contains("`method`"));
        p.method = "dynamic".into();
        p.speedup = -1.0;
        assert!(p.validate().unwrap_err().to_string().contains("`speedup`"));
    }
}
