//! A node's logging: its `/rosout` writer and the logger that writes there and to stderr, as
//! rcl logs.

use ros2_client::dds::{Publisher, RosoutRaw};
use ros2_client::log::LogLevel;

/// A node's `/rosout` writer (none with `--disable-rosout-logs`), made here with
/// [`crate::profiles::rosout_qos`] rather than by ros2-client.
#[derive(Clone)]
pub struct RosoutWriter {
    writer: std::sync::Arc<Option<Publisher<ros2_client::log::Log>>>,
    base_name: String,
}

impl RosoutWriter {
    /// The writer `writer` (none: `/rosout` is off) of the node named `base_name`.
    pub fn new(writer: Option<Publisher<ros2_client::log::Log>>, base_name: String) -> Self {
        RosoutWriter {
            writer: std::sync::Arc::new(writer),
            base_name,
        }
    }
}

impl RosoutRaw for RosoutWriter {
    fn rosout_writer(&self) -> std::sync::Arc<Option<Publisher<ros2_client::log::Log>>> {
        self.writer.clone()
    }
    fn base_name(&self) -> &str {
        &self.base_name
    }
}

/// A node's logger: `/rosout` (stamped with the node's ROS time) and stderr, as rcl logs.
#[derive(Clone)]
pub struct Logger {
    rosout: RosoutWriter,
    /// Logger name (`ns.name`).
    name: String,
    /// `--disable-stdout-logs`.
    quiet_stdout: bool,
    /// Latest `/clock` [ns since the epoch] when `use_sim_time` is on.
    sim_time: Option<std::sync::Arc<std::sync::atomic::AtomicI64>>,
}

impl Logger {
    /// The logger `name` (`ns.name`) writing to `rosout` and, unless `quiet_stdout`, stderr;
    /// `sim_time`: the node's latest `/clock` [ns since the epoch] when `use_sim_time` is on.
    pub fn new(
        rosout: RosoutWriter,
        name: String,
        quiet_stdout: bool,
        sim_time: Option<std::sync::Arc<std::sync::atomic::AtomicI64>>,
    ) -> Self {
        Logger {
            rosout,
            name,
            quiet_stdout,
            sim_time,
        }
    }

    /// The node's ROS time as `/clock` last set it (`use_sim_time`), shared with its reader.
    pub(crate) fn sim_time(&self) -> Option<std::sync::Arc<std::sync::atomic::AtomicI64>> {
        self.sim_time.clone()
    }

    /// Logs `message` as FATAL on `/rosout` alone, unstamped: the node (and its clock) may
    /// have ended already; stderr is the caller's business.
    pub fn rosout_fatal(&self, message: &str, file: &str, line: u32) {
        self.rosout.rosout_raw(
            ros2_client::builtin_interfaces::Time::from_nanos(0),
            LogLevel::Fatal,
            &self.name,
            message,
            file,
            "",
            line,
        );
    }

    /// ROS time \[s\]: the latest `/clock` with `use_sim_time` (0 before the first), else the
    /// system clock.
    pub fn now(&self) -> f64 {
        match &self.sim_time {
            Some(t) => t.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9,
            None => std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64()),
        }
    }

    /// Logs `message` at `level` from `file:line`.
    pub fn log(&self, level: LogLevel, message: &str, file: &str, line: u32) {
        let t = turbine_interfaces::Time::from_secs_f64(self.now());
        let stamp = ros2_client::builtin_interfaces::Time::from_nanos(
            t.sec as i64 * 1_000_000_000 + t.nanosec as i64,
        );
        self.rosout
            .rosout_raw(stamp, level, &self.name, message, file, "", line);
        if !self.quiet_stdout {
            let tag = match level {
                LogLevel::Fatal => "FATAL",
                LogLevel::Error => "ERROR",
                LogLevel::Warn => "WARN",
                LogLevel::Info => "INFO",
                LogLevel::Debug => "DEBUG",
            };
            eprintln!("[{tag}] [{}]: {message}", self.name);
        }
    }
}
