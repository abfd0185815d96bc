//! Every message type this project knows by its ROS 2 name, for the tools that meet types at run
//! time (the bag recorder and `turbine echo`, which subscribe to them by name): the name, its
//! `ros2msg` schema text and its fields.

use crate::{RosMessage, schema_text};

/// Calls the macro `$m!` with the path of every message type this project knows, ours first:
/// the one list that [`KNOWN`], `turbine echo` and the bag recorder all expand (each needs the
/// types themselves, not only their names, to subscribe to them).
#[macro_export]
macro_rules! for_each_known_type {
    ($m:ident) => {
        $m! {
            $crate::WindSample,
            $crate::GeneratorState,
            $crate::TorqueCommand,
            $crate::SampleEnergy,
            $crate::EnergyReport,
            $crate::StudyProgress,
            $crate::RecorderProgress,
            $crate::GammaEstimate,
            $crate::MonitorSample,
            $crate::DiagnosticArray,
            $crate::Clock,
            $crate::Header,
            $crate::Time
        }
    };
}

/// A message type known at run time.
pub struct KnownType {
    /// Its package, e.g. `turbine_msgs`.
    pub package: &'static str,
    /// Its type name, e.g. `WindSample`.
    pub type_name: &'static str,
    /// The `ros2msg` schema (definition + dependency blocks).
    pub schema: fn() -> String,
    /// (name, type) of each field, in definition order.
    pub fields: fn() -> Vec<(&'static str, String)>,
}

impl KnownType {
    /// `pkg/msg/Name`.
    pub fn full_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.type_name)
    }
}

macro_rules! known {
    ($($t:ty),* $(,)?) => {
        /// The types, ours first (the list of [`for_each_known_type`]).
        pub const KNOWN: &[KnownType] = &[
            $(KnownType {
                package: <$t as RosMessage>::PACKAGE,
                type_name: <$t as RosMessage>::NAME,
                schema: schema_text::<$t>,
                fields: <$t as RosMessage>::fields,
            },)*
        ];
    };
}

for_each_known_type!(known);

/// The type named `name` (`pkg/msg/Name`; `pkg/Name` is accepted too).
pub fn find(name: &str) -> Option<&'static KnownType> {
    match name.split('/').collect::<Vec<_>>()[..] {
        [pkg, ty] | [pkg, "msg", ty] => {
            KNOWN.iter().find(|t| t.package == pkg && t.type_name == ty)
        }
        _ => None,
    }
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
                t.full_name()
            );
            assert_eq!(
                find(&t.full_name()).map(|k| k.full_name()),
                Some(t.full_name())
            );
        }
        assert_eq!(
            find("turbine_msgs/WindSample").unwrap().full_name(),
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
