//! Rust types of the `turbine_msgs` interface package (`msgs/turbine_msgs/msg/*.msg`) and of the
//! standard ROS 2 messages the nodes use.
//!
//! The `.msg` files are the single source of truth. Each type here is declared once with
//! [`ros_message!`], which gives the serde struct (field order = CDR order) and the list of its
//! fields with their ROS types derived from the Rust types; a test parses the `.msg` files and
//! compares them field by field and constant by constant.

use serde::{Deserialize, Serialize};

pub mod cdr;
pub mod registry;

/// The ROS 2 type name of a Rust field type (`float64`, `std_msgs/Header`, `float64[4]`).
pub trait RosType {
    /// The type as written in a `.msg` file.
    fn ros_type() -> String;
}

macro_rules! primitive {
    ($($t:ty => $n:literal),* $(,)?) => {
        $(impl RosType for $t {
            fn ros_type() -> String {
                $n.to_string()
            }
        })*
    };
}
primitive!(bool => "bool", u8 => "uint8", u32 => "uint32", i32 => "int32", u64 => "uint64",
    i64 => "int64", f64 => "float64", String => "string");

impl<T: RosType, const N: usize> RosType for [T; N] {
    fn ros_type() -> String {
        format!("{}[{N}]", T::ros_type())
    }
}

impl<T: RosType> RosType for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
}

/// The ROS 2 `byte` type (an octet in CDR, like `uint8`, but its own name in `.msg` files).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Byte(pub u8);

impl RosType for Byte {
    fn ros_type() -> String {
        "byte".to_string()
    }
}

/// A ROS 2 message type.
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> + Clone + 'static {
    /// Package, e.g. `turbine_msgs`.
    const PACKAGE: &'static str;
    /// Type name, e.g. `WindSample`.
    const NAME: &'static str;
    /// The `.msg` definition text.
    const DEFINITION: &'static str;
    /// Fields in order, with their ROS types.
    fn fields() -> Vec<(&'static str, String)>;
    /// Constants, as (type, name, value text).
    fn constants() -> Vec<(&'static str, &'static str, String)>;
    /// `pkg/msg/Name`.
    fn full_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }
}

/// Declares a message type: the struct, its [`RosMessage`] and [`RosType`] impls.
#[macro_export]
macro_rules! ros_message {
    (
        $(#[$meta:meta])*
        $name:ident = $pkg:literal, $def:expr;
        consts { $( $(#[$cmeta:meta])* $cname:ident : $cty:ident = $cval:expr ),* $(,)? }
        { $( $(#[$fmeta:meta])* $field:ident : $fty:ty ),* $(,)? }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $fty, )*
        }

        impl $name {
            $( $(#[$cmeta])* pub const $cname: $cty = $cval; )*
        }

        impl $crate::RosMessage for $name {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = stringify!($name);
            const DEFINITION: &'static str = $def;
            fn fields() -> Vec<(&'static str, String)> {
                vec![ $( (stringify!($field), <$fty as $crate::RosType>::ros_type()), )* ]
            }
            fn constants() -> Vec<(&'static str, &'static str, String)> {
                vec![ $( (stringify!($cty), stringify!($cname), $cval.to_string()), )* ]
            }
        }

        impl $crate::RosType for $name {
            fn ros_type() -> String {
                format!("{}/{}", $pkg, stringify!($name))
            }
        }
    };
}

/// Definition texts of the standard messages used (as in ROS 2 Jazzy, comments removed).
pub mod std_definitions {
    /// `builtin_interfaces/msg/Time`.
    pub const TIME: &str = "int32 sec\nuint32 nanosec\n";
    /// `std_msgs/msg/Header`.
    pub const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
    /// `rosgraph_msgs/msg/Clock`.
    pub const CLOCK: &str = "builtin_interfaces/Time clock\n";
    /// `diagnostic_msgs/msg/KeyValue`.
    pub const KEY_VALUE: &str = "string key\nstring value\n";
    /// `diagnostic_msgs/msg/DiagnosticStatus`.
    pub const DIAGNOSTIC_STATUS: &str = "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n\
        byte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n";
    /// `diagnostic_msgs/msg/DiagnosticArray`.
    pub const DIAGNOSTIC_ARRAY: &str = "std_msgs/Header header\nDiagnosticStatus[] status\n";
}

ros_message! {
    /// `builtin_interfaces/msg/Time`.
    Time = "builtin_interfaces", std_definitions::TIME;
    consts {}
    {
        /// Seconds.
        sec: i32,
        /// Nanoseconds, 0..1e9.
        nanosec: u32,
    }
}

impl Time {
    /// From seconds (simulated or Unix).
    pub fn from_secs_f64(t: f64) -> Self {
        let sec = t.floor();
        let mut nanosec = ((t - sec) * 1e9).round() as u32;
        let mut sec = sec as i64;
        if nanosec >= 1_000_000_000 {
            nanosec -= 1_000_000_000;
            sec += 1;
        }
        Time {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec,
        }
    }

    /// To seconds.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

ros_message! {
    /// `std_msgs/msg/Header`.
    Header = "std_msgs", std_definitions::HEADER;
    consts {}
    {
        /// Time of the data (simulated time in this project).
        stamp: Time,
        /// Frame of the data; empty here.
        frame_id: String,
    }
}

impl Header {
    /// A header stamped at `t` seconds.
    pub fn at(t: f64) -> Self {
        Header {
            stamp: Time::from_secs_f64(t),
            frame_id: String::new(),
        }
    }
}

ros_message! {
    /// `rosgraph_msgs/msg/Clock`: simulated time on `/clock`.
    Clock = "rosgraph_msgs", std_definitions::CLOCK;
    consts {}
    {
        /// The simulated time.
        clock: Time,
    }
}

ros_message! {
    /// One replayed wind measurement, once per row of the series.
    WindSample = "turbine_msgs", include_str!("../../turbine_msgs/msg/WindSample.msg");
    consts {}
    {
        /// Simulated time at the start of the sample.
        header: Header,
        /// Row, 0-based.
        sequence: u64,
        /// Rows in the series.
        total: u64,
        /// False for a missing value.
        valid: bool,
        /// What the sensor reports [m/s].
        measured_speed: f64,
        /// What the rotor sees [m/s].
        true_speed: f64,
        /// Duration \[s\].
        duration: f64,
        /// Turbulence intensity σ/mean of the synthesised wind (0: none).
        turbulence_intensity: f64,
        /// Seed of the turbulence.
        turbulence_seed: u64,
    }
}

ros_message! {
    /// The plant after one control period.
    GeneratorState = "turbine_msgs", include_str!("../../turbine_msgs/msg/GeneratorState.msg");
    consts {}
    {
        /// Simulated time of the state.
        header: Header,
        /// Wind sample.
        sequence: u64,
        /// Control step within the sample (0: the starting state).
        step: u32,
        /// Whether the state ends a control period under a command.
        commanded: bool,
        /// Wind sample of the state the period began at.
        period_sequence: u64,
        /// Control step of the state the period began at.
        period_step: u32,
        /// ω_M as measured [rad/s].
        generator_speed: f64,
        /// ω_M, true [rad/s].
        true_generator_speed: f64,
        /// The anemometer's reading for the controller [m/s].
        measured_wind_speed: f64,
        /// m_M [N m].
        machine_torque: f64,
        /// The torque reference in effect [N m].
        torque_setpoint: f64,
        /// β [°].
        pitch: f64,
        /// λ.
        tip_speed_ratio: f64,
        /// c_P.
        power_coefficient: f64,
        /// −ω_M m_M \[W\].
        power: f64,
        /// The power meter's reading \[W\].
        measured_power: f64,
    }
}

ros_message! {
    /// The controller's command for one control period.
    TorqueCommand = "turbine_msgs", include_str!("../../turbine_msgs/msg/TorqueCommand.msg");
    consts {
        /// No regime (missing sample).
        REGIME_UNKNOWN: u8 = 0,
        /// Regime I.
        REGIME_I: u8 = 1,
        /// Regime II.
        REGIME_II: u8 = 2,
        /// Regime III.
        REGIME_III: u8 = 3,
        /// Regime IV.
        REGIME_IV: u8 = 4,
        /// Hold β_opt.
        PITCH_OPTIMAL: u8 = 0,
        /// Limit ω_M to ω_M,nom.
        PITCH_LIMIT_RATED_SPEED: u8 = 1,
        /// Hold the rotor at `hold_speed`.
        PITCH_HOLD: u8 = 2,
    }
    {
        /// Simulated time of the command.
        header: Header,
        /// Wind sample.
        sequence: u64,
        /// Control step answered.
        step: u32,
        /// Regime (REGIME_*).
        regime: u8,
        /// m_M,ref [N m].
        torque_ref: f64,
        /// PITCH_*.
        pitch_mode: u8,
        /// [rad/s] with PITCH_HOLD.
        hold_speed: f64,
        /// Factor of the compensation (1: none).
        torque_scale: f64,
    }
}

ros_message! {
    /// Energy of one turbine over one sample.
    SampleEnergy = "turbine_msgs", include_str!("../../turbine_msgs/msg/SampleEnergy.msg");
    consts {}
    {
        /// Simulated time at the end of the sample.
        header: Header,
        /// Wind sample.
        sequence: u64,
        /// Regime (TorqueCommand::REGIME_*).
        regime: u8,
        /// False for a missing sample.
        valid: bool,
        /// ∫ −ω_M m_M dt \[J\].
        energy: f64,
        /// Duration \[s\].
        duration: f64,
        /// γ of the plant.
        gamma: f64,
        /// Control periods integrated.
        control_steps: u32,
        /// Time skipped by fast-forward \[s\].
        fast_forwarded: f64,
        /// Whether the loop had settled at the end.
        settled: bool,
        /// Mean m_M / m_M,ref over the periods with torque (0: none).
        torque_factor: f64,
    }
}

ros_message! {
    /// Running energy of one turbine.
    EnergyReport = "turbine_msgs", include_str!("../../turbine_msgs/msg/EnergyReport.msg");
    consts {}
    {
        /// Simulated time.
        header: Header,
        /// Namespace of the turbine.
        turbine: String,
        /// γ of the turbine.
        gamma: f64,
        /// Samples accounted.
        samples_accounted: u64,
        /// Samples in the series.
        samples_total: u64,
        /// Per regime I–IV \[Wh\].
        energy_by_regime: [f64; 4],
        /// Total \[Wh\].
        energy: f64,
        /// \[EUR\].
        earnings: f64,
    }
}

ros_message! {
    /// Flow control and completion.
    StudyProgress = "turbine_msgs", include_str!("../../turbine_msgs/msg/StudyProgress.msg");
    consts {}
    {
        /// Simulated time.
        header: Header,
        /// All turbines accounted every sample below this.
        samples_done: u64,
        /// Samples in the series.
        samples_total: u64,
        /// The report is written.
        complete: bool,
        /// Non-empty: the study failed, and why; every node stops.
        failure: String,
    }
}

ros_message! {
    /// The bag recorder's acknowledgement to one plant (flow control while recording).
    RecorderProgress = "turbine_msgs", include_str!("../../turbine_msgs/msg/RecorderProgress.msg");
    consts {}
    {
        /// Simulated time.
        header: Header,
        /// Namespace of the turbine.
        turbine: String,
        /// Wind sample of the last state in the bag.
        sequence: u64,
        /// Control step of the last state in the bag.
        step: u32,
        /// GeneratorState messages of this turbine in the bag.
        generator_states: u64,
        /// False when the recorder has stopped.
        recording: bool,
    }
}

ros_message! {
    /// The torque monitor's estimate after one generator state.
    GammaEstimate = "turbine_msgs", include_str!("../../turbine_msgs/msg/GammaEstimate.msg");
    consts {
        /// No deviation detected.
        LEVEL_OK: u8 = 0,
        /// A deviation is detected.
        LEVEL_WARN: u8 = 1,
        /// A deviation is detected and the compensation is at its limit.
        LEVEL_ERROR: u8 = 2,
        /// No usable measurement yet.
        LEVEL_STALE: u8 = 3,
    }
    {
        /// Simulated time of the state.
        header: Header,
        /// Wind sample of the state.
        sequence: u64,
        /// Control step of the state.
        step: u32,
        /// γ̂.
        gamma_hat: f64,
        /// Standard deviation of γ̂.
        gamma_std: f64,
        /// CUSUM statistic.
        statistic: f64,
        /// Alarm state (LEVEL_*).
        alarm: u8,
        /// Whether this state updated the estimate.
        updated: bool,
    }
}

ros_message! {
    /// The torque monitor's summary of one wind sample.
    MonitorSample = "turbine_msgs", include_str!("../../turbine_msgs/msg/MonitorSample.msg");
    consts {}
    {
        /// Simulated time at the end of the sample.
        header: Header,
        /// Wind sample.
        sequence: u64,
        /// γ̂ after the sample.
        gamma_hat: f64,
        /// Its standard deviation.
        gamma_std: f64,
        /// Alarm state at the end (GammaEstimate::LEVEL_*).
        alarm: u8,
        /// Measurements that updated the estimate.
        updates: u32,
        /// Times of the alarms raised \[s\].
        alarm_times: Vec<f64>,
        /// Their levels.
        alarm_levels: Vec<u8>,
        /// γ̂ at each.
        alarm_gamma_hats: Vec<f64>,
    }
}

ros_message! {
    /// `diagnostic_msgs/msg/KeyValue`.
    KeyValue = "diagnostic_msgs", std_definitions::KEY_VALUE;
    consts {}
    {
        /// Label.
        key: String,
        /// Value.
        value: String,
    }
}

ros_message! {
    /// `diagnostic_msgs/msg/DiagnosticStatus`: one component's state.
    DiagnosticStatus = "diagnostic_msgs", std_definitions::DIAGNOSTIC_STATUS;
    consts {
        /// OK.
        OK: u8 = 0,
        /// Warning.
        WARN: u8 = 1,
        /// Error.
        ERROR: u8 = 2,
        /// Stale.
        STALE: u8 = 3,
    }
    {
        /// Level (OK … STALE).
        level: Byte,
        /// What is reported on.
        name: String,
        /// A description of the state.
        message: String,
        /// The hardware's unique name.
        hardware_id: String,
        /// Values.
        values: Vec<KeyValue>,
    }
}

ros_message! {
    /// `diagnostic_msgs/msg/DiagnosticArray`, published on `/diagnostics`.
    DiagnosticArray = "diagnostic_msgs", std_definitions::DIAGNOSTIC_ARRAY;
    consts {}
    {
        /// Time stamp.
        header: Header,
        /// The components reported on.
        status: Vec<DiagnosticStatus>,
    }
}

/// Regime number in messages (TorqueCommand::REGIME_*), from 0-based index I = 0 … IV = 3.
pub fn regime_code(index: usize) -> u8 {
    index as u8 + 1
}

/// 0-based regime index of a regime number in messages (the inverse of [`regime_code`]); `None`
/// for 0, which no regime has.
pub fn regime_index(code: u8) -> Option<usize> {
    (code as usize).checked_sub(1)
}

/// The full `ros2msg` schema text of a message type: its definition followed by every
/// dependency's, each after a line of 80 `=` and `MSG: pkg/Type` (the rosbag2 / MCAP convention).
pub fn schema_text<M: RosMessage>() -> String {
    let mut out = M::DEFINITION.to_string();
    let mut deps: Vec<(&str, &str)> = Vec::new();
    collect_deps(M::DEFINITION, &mut deps);
    for (name, def) in deps {
        out.push_str(&format!("\n{}\nMSG: {name}\n{def}", "=".repeat(80)));
    }
    out
}

fn known_definition(ty: &str) -> Option<(&'static str, &'static str)> {
    match ty {
        "std_msgs/Header" => Some(("std_msgs/Header", std_definitions::HEADER)),
        "builtin_interfaces/Time" => Some(("builtin_interfaces/Time", std_definitions::TIME)),
        // Within diagnostic_msgs, its types are named without the package.
        "DiagnosticStatus" | "diagnostic_msgs/DiagnosticStatus" => Some((
            "diagnostic_msgs/DiagnosticStatus",
            std_definitions::DIAGNOSTIC_STATUS,
        )),
        "KeyValue" | "diagnostic_msgs/KeyValue" => {
            Some(("diagnostic_msgs/KeyValue", std_definitions::KEY_VALUE))
        }
        _ => None,
    }
}

fn collect_deps(def: &'static str, out: &mut Vec<(&'static str, &'static str)>) {
    for line in def.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some(ty) = line.split_whitespace().next() else {
            continue;
        };
        let base = ty.split('[').next().unwrap_or(ty);
        if let Some((name, d)) = known_definition(base)
            && !out.iter().any(|(n, _)| *n == name)
        {
            out.push((name, d));
            collect_deps(d, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fields and constants of a `.msg` text: (fields (name, type), constants (type, name, value)).
    type Parsed = (Vec<(String, String)>, Vec<(String, String, String)>);

    fn parse_msg(text: &str) -> Parsed {
        let (mut fields, mut consts) = (Vec::new(), Vec::new());
        for line in text.lines() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let mut parts = line.splitn(2, char::is_whitespace);
            let ty = parts.next().unwrap().to_string();
            let rest = parts.next().unwrap_or("").trim();
            if let Some((name, value)) = rest.split_once('=') {
                consts.push((ty, name.trim().to_string(), value.trim().to_string()));
            } else {
                let name = rest.split_whitespace().next().unwrap_or("").to_string();
                fields.push((name, ty));
            }
        }
        (fields, consts)
    }

    fn check<M: RosMessage>() {
        let (fields, consts) = parse_msg(M::DEFINITION);
        // A type of the message's own package may be written without the package.
        let primitive = |t: &str| t.chars().next().is_some_and(|c| c.is_ascii_lowercase());
        let fields: Vec<(String, String)> = fields
            .into_iter()
            .map(|(n, t)| {
                if t.contains('/') || primitive(&t) {
                    (n, t)
                } else {
                    (n, format!("{}/{t}", M::PACKAGE))
                }
            })
            .collect();
        let rust: Vec<(String, String)> = M::fields()
            .into_iter()
            .map(|(n, t)| (n.to_string(), t))
            .collect();
        assert_eq!(
            rust,
            fields,
            "{}: fields differ from the .msg",
            M::full_name()
        );
        let rust_consts: Vec<(String, String, String)> = M::constants()
            .into_iter()
            .map(|(t, n, v)| (t.to_string(), n.to_string(), v))
            .collect();
        let ros_consts: Vec<(String, String, String)> = consts
            .into_iter()
            .map(|(t, n, v)| {
                let rust_ty = match t.as_str() {
                    "uint8" | "byte" => "u8",
                    "uint32" => "u32",
                    "float64" => "f64",
                    other => panic!("constant type {other} not mapped"),
                };
                (rust_ty.to_string(), n, v)
            })
            .collect();
        assert_eq!(
            rust_consts,
            ros_consts,
            "{}: constants differ",
            M::full_name()
        );
    }

    #[test]
    fn rust_types_match_the_msg_files() {
        check::<WindSample>();
        check::<GeneratorState>();
        check::<TorqueCommand>();
        check::<SampleEnergy>();
        check::<EnergyReport>();
        check::<StudyProgress>();
        check::<RecorderProgress>();
        check::<GammaEstimate>();
        check::<MonitorSample>();
        check::<KeyValue>();
        check::<DiagnosticStatus>();
        check::<DiagnosticArray>();
        check::<Header>();
        check::<Time>();
        check::<Clock>();
    }

    #[test]
    fn every_msg_file_has_a_rust_type() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../turbine_msgs/msg");
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        let mut registered: Vec<String> = registry::KNOWN
            .iter()
            .filter(|t| t.package == "turbine_msgs")
            .map(|t| format!("{}.msg", t.type_name))
            .collect();
        registered.sort();
        assert_eq!(names, registered, "msg files vs registry::KNOWN");
        let cmake = include_str!("../../turbine_msgs/CMakeLists.txt");
        for n in &names {
            assert!(
                cmake.contains(&format!("\"msg/{n}\"")),
                "{n} not in CMakeLists.txt"
            );
        }
    }

    #[test]
    fn hot_messages_are_small() {
        fn size<M: RosMessage>(m: &M) -> usize {
            cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m)
                .unwrap()
                .len()
                + 4
        }
        assert!(size(&WindSample::default()) < 300);
        assert!(size(&GeneratorState::default()) < 300);
        assert!(size(&TorqueCommand::default()) < 300);
        assert!(size(&SampleEnergy::default()) < 300);
        assert!(size(&GammaEstimate::default()) < 300);
    }

    #[test]
    fn schema_has_dependency_blocks() {
        let s = schema_text::<WindSample>();
        assert!(s.starts_with("# One replayed wind measurement"));
        assert!(s.contains(&format!("{}\nMSG: std_msgs/Header\n", "=".repeat(80))));
        assert!(s.contains("MSG: builtin_interfaces/Time\nint32 sec"));
    }

    #[test]
    fn time_conversion() {
        let t = Time::from_secs_f64(1.5);
        assert_eq!((t.sec, t.nanosec), (1, 500_000_000));
        assert_eq!(Time::from_secs_f64(2.9999999999).sec, 3);
        assert!((Time::from_secs_f64(1234.25).as_secs_f64() - 1234.25).abs() < 1e-9);
    }
}
