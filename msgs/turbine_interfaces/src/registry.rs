//! Every message type this project knows by its ROS 2 name, for the tools that meet types at run
//! time (the bag recorder and `turbine echo`, which subscribe to them by name): the name, its
//! `ros2msg` schema text and its fields.

use crate::{
    Clock, DiagnosticArray, EnergyReport, GammaEstimate, GeneratorState, Header, MonitorSample,
    RecorderProgress, RosMessage, SampleEnergy, StudyProgress, Time, TorqueCommand, WindSample,
    schema_text,
};

/// A message type known at run time.
pub struct KnownType {
    /// `pkg/msg/Name`.
    pub name: &'static str,
    /// The `ros2msg` schema (definition + dependency blocks).
    pub schema: fn() -> String,
    /// (name, type) of each field, in definition order.
    pub fields: fn() -> Vec<(&'static str, String)>,
}

macro_rules! known {
    ($($t:ty => $name:literal),* $(,)?) => {
        /// The types, ours first.
        pub const KNOWN: &[KnownType] = &[
            $(KnownType { name: $name, schema: schema_text::<$t>, fields: <$t as RosMessage>::fields },)*
        ];
    };
}

known! {
    WindSample => "turbine_msgs/msg/WindSample",
    GeneratorState => "turbine_msgs/msg/GeneratorState",
    TorqueCommand => "turbine_msgs/msg/TorqueCommand",
    SampleEnergy => "turbine_msgs/msg/SampleEnergy",
    EnergyReport => "turbine_msgs/msg/EnergyReport",
    StudyProgress => "turbine_msgs/msg/StudyProgress",
    RecorderProgress => "turbine_msgs/msg/RecorderProgress",
    GammaEstimate => "turbine_msgs/msg/GammaEstimate",
    MonitorSample => "turbine_msgs/msg/MonitorSample",
    DiagnosticArray => "diagnostic_msgs/msg/DiagnosticArray",
    Clock => "rosgraph_msgs/msg/Clock",
    Header => "std_msgs/msg/Header",
    Time => "builtin_interfaces/msg/Time",
}

/// The type named `name` (`pkg/msg/Name`; `pkg/Name` is accepted too).
pub fn find(name: &str) -> Option<&'static KnownType> {
    let full = match name.split('/').collect::<Vec<_>>()[..] {
        [pkg, ty] => format!("{pkg}/msg/{ty}"),
        _ => name.to_string(),
    };
    KNOWN.iter().find(|t| t.name == full)
}

/// The DDS type name of a ROS 2 type (`turbine_msgs/msg/WindSample` →
/// `turbine_msgs::msg::dds_::WindSample_`), or `None` if `name` is not `pkg/msg/Name`.
pub fn dds_type_name(name: &str) -> Option<String> {
    match name.split('/').collect::<Vec<_>>()[..] {
        [pkg, "msg", ty] => Some(format!("{pkg}::msg::dds_::{ty}_")),
        _ => None,
    }
}

/// The ROS 2 type name of a DDS type name (the inverse of [`dds_type_name`]).
pub fn ros_type_name(dds: &str) -> Option<String> {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts[..] {
        [pkg, kind, "dds_", ty] => Some(format!("{pkg}/{kind}/{}", ty.strip_suffix('_')?)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_the_types() {
        for t in KNOWN {
            let schema = (t.schema)();
            // A type with a header carries the Header and Time blocks after its own text.
            let has_header = (t.fields)().iter().any(|(_, ty)| ty == "std_msgs/Header");
            assert_eq!(
                schema.contains("\nMSG: std_msgs/Header\n"),
                has_header,
                "{}",
                t.name
            );
            assert_eq!(find(t.name).map(|k| k.name), Some(t.name));
        }
        assert_eq!(
            find("turbine_msgs/WindSample").unwrap().name,
            "turbine_msgs/msg/WindSample"
        );
        assert!(find("std_msgs/msg/Float64").is_none());
        assert_eq!(
            dds_type_name("rosgraph_msgs/msg/Clock").unwrap(),
            "rosgraph_msgs::msg::dds_::Clock_"
        );
        assert_eq!(
            ros_type_name("turbine_msgs::msg::dds_::WindSample_").unwrap(),
            "turbine_msgs/msg/WindSample"
        );
        assert_eq!(ros_type_name("DCPSParticipant"), None);
    }
}
