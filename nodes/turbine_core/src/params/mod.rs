//! Typed parameters: one struct that is at once the defaults, the ROS 2 parameters and their docs.
//!
//! [`parameter_struct!`](crate::parameter_struct) declares a plain struct whose doc comments become
//! the parameter descriptions, whose initialisers are the defaults, and which can be listed and set
//! by name with ROS 2 parameter values (the same values a `--params-file` or `-p name:=value` gives).

pub mod file;

use std::fmt;

use thiserror::Error;

/// A parameter value, with the types ROS 2 parameters can take.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// `bool`
    Bool(bool),
    /// `int64`
    Integer(i64),
    /// `double`
    Double(f64),
    /// `string`
    String(String),
    /// `bool[]`
    BoolArray(Vec<bool>),
    /// `int64[]`
    IntegerArray(Vec<i64>),
    /// `double[]`
    DoubleArray(Vec<f64>),
    /// `string[]`
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS 2 type name of this value (`double`, `string[]`, …).
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "bool array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn list<T: fmt::Display>(f: &mut fmt::Formatter<'_>, v: &[T]) -> fmt::Result {
            write!(f, "[")?;
            for (i, x) in v.iter().enumerate() {
                if i > 0 {
                    write!(f, ", ")?;
                }
                write!(f, "{x}")?;
            }
            write!(f, "]")
        }
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Double(d) => write!(f, "{d:?}"),
            ParamValue::String(s) => write!(f, "'{s}'"),
            ParamValue::BoolArray(v) => list(f, v),
            ParamValue::IntegerArray(v) => list(f, v),
            ParamValue::DoubleArray(v) => list(f, v),
            ParamValue::StringArray(v) => list(f, v),
        }
    }
}

/// A Rust type that a parameter can have.
pub trait ParamType: Sized {
    /// Converts from a parameter value; `None` if the type does not fit.
    ///
    /// An integer is accepted for a `double` parameter (YAML writes `40` for `40.0`).
    fn from_param(value: &ParamValue) -> Option<Self>;
    /// Converts to a parameter value.
    fn to_param(&self) -> ParamValue;
    /// The ROS 2 type name, for messages.
    const TYPE_NAME: &'static str;
}

impl ParamType for f64 {
    fn from_param(value: &ParamValue) -> Option<Self> {
        match value {
            ParamValue::Double(d) => Some(*d),
            ParamValue::Integer(i) => Some(*i as f64),
            _ => None,
        }
    }
    fn to_param(&self) -> ParamValue {
        ParamValue::Double(*self)
    }
    const TYPE_NAME: &'static str = "double";
}

impl ParamType for i64 {
    fn from_param(value: &ParamValue) -> Option<Self> {
        match value {
            ParamValue::Integer(i) => Some(*i),
            _ => None,
        }
    }
    fn to_param(&self) -> ParamValue {
        ParamValue::Integer(*self)
    }
    const TYPE_NAME: &'static str = "integer";
}

impl ParamType for bool {
    fn from_param(value: &ParamValue) -> Option<Self> {
        match value {
            ParamValue::Bool(b) => Some(*b),
            _ => None,
        }
    }
    fn to_param(&self) -> ParamValue {
        ParamValue::Bool(*self)
    }
    const TYPE_NAME: &'static str = "bool";
}

impl ParamType for String {
    fn from_param(value: &ParamValue) -> Option<Self> {
        match value {
            ParamValue::String(s) => Some(s.clone()),
            _ => None,
        }
    }
    fn to_param(&self) -> ParamValue {
        ParamValue::String(self.clone())
    }
    const TYPE_NAME: &'static str = "string";
}

impl ParamType for Vec<f64> {
    fn from_param(value: &ParamValue) -> Option<Self> {
        match value {
            ParamValue::DoubleArray(v) => Some(v.clone()),
            ParamValue::IntegerArray(v) => Some(v.iter().map(|&i| i as f64).collect()),
            ParamValue::Double(d) => Some(vec![*d]),
            ParamValue::Integer(i) => Some(vec![*i as f64]),
            _ => None,
        }
    }
    fn to_param(&self) -> ParamValue {
        ParamValue::DoubleArray(self.clone())
    }
    const TYPE_NAME: &'static str = "double array";
}

impl ParamType for Vec<String> {
    fn from_param(value: &ParamValue) -> Option<Self> {
        match value {
            ParamValue::StringArray(v) => Some(v.clone()),
            ParamValue::String(s) => Some(vec![s.clone()]),
            // An empty YAML list has no element type.
            ParamValue::DoubleArray(v) if v.is_empty() => Some(Vec::new()),
            _ => None,
        }
    }
    fn to_param(&self) -> ParamValue {
        ParamValue::StringArray(self.clone())
    }
    const TYPE_NAME: &'static str = "string array";
}

/// What a parameter is: name, description (from the doc comment) and current value.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamDescriptor {
    /// The parameter's name.
    pub name: &'static str,
    /// Its description: the field's doc comment.
    pub description: &'static str,
    /// Its current value (the default, unless it was set).
    pub value: ParamValue,
}

/// Errors setting or validating parameters.
#[derive(Debug, Error, PartialEq)]
pub enum ParamError {
    /// The value's type does not fit the parameter.
    #[error("parameter `{name}` must be of type {expected}, got {got} `{value}`")]
    WrongType {
        /// Parameter name.
        name: String,
        /// Its type.
        expected: &'static str,
        /// The given value's type.
        got: &'static str,
        /// The given value.
        value: String,
    },
    /// The value is out of range or inconsistent with other parameters.
    #[error("parameter `{name}` {requirement}, got {value}")]
    Invalid {
        /// Parameter name.
        name: String,
        /// What it must satisfy.
        requirement: String,
        /// The given value.
        value: String,
    },
    /// No such parameter.
    #[error("unknown parameter `{name}` (known: {known})")]
    Unknown {
        /// The unknown name.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
}

impl ParamError {
    /// An [`ParamError::Invalid`] for `name`.
    pub fn invalid(name: &str, requirement: impl Into<String>, value: impl fmt::Display) -> Self {
        ParamError::Invalid {
            name: name.to_string(),
            requirement: requirement.into(),
            value: value.to_string(),
        }
    }
}

/// A set of typed parameters that can be listed and set by name.
pub trait Parameters {
    /// All parameters with their descriptions and current values, in declaration order.
    fn descriptors(&self) -> Vec<ParamDescriptor>;
    /// Sets one parameter; `Ok(false)` if this set has no parameter of that name.
    fn set(&mut self, name: &str, value: &ParamValue) -> Result<bool, ParamError>;
    /// The parameter names, in declaration order.
    fn names(&self) -> Vec<&'static str> {
        self.descriptors().into_iter().map(|d| d.name).collect()
    }
    /// Sets one parameter, failing for an unknown name.
    fn set_known(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        if self.set(name, value)? {
            Ok(())
        } else {
            Err(ParamError::Unknown {
                name: name.to_string(),
                known: self.names().join(", "),
            })
        }
    }
}

/// Converts a parameter value into a field's type, naming the parameter on a mismatch.
pub fn convert<T: ParamType>(name: &str, value: &ParamValue) -> Result<T, ParamError> {
    T::from_param(value).ok_or_else(|| ParamError::WrongType {
        name: name.to_string(),
        expected: T::TYPE_NAME,
        got: value.type_name(),
        value: value.to_string(),
    })
}

/// Declares a parameter struct: fields with doc comments and defaults.
///
/// ```
/// turbine_core::parameter_struct! {
///     /// Example parameters.
///     pub struct Example {
///         /// Gain of the loop [1].
///         gain: f64 = 1.5,
///     }
/// }
/// use turbine_core::params::Parameters;
/// let p = Example::default();
/// assert_eq!(p.gain, 1.5);
/// assert_eq!(p.descriptors()[0].description, "Gain of the loop [1].");
/// ```
#[macro_export]
macro_rules! parameter_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[doc = $doc:literal])+ $field:ident : $ty:ty = $default:expr ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq)]
        // The field docs are also the parameters' descriptions (`turbine params`, `ros2 param
        // describe`), written for people: `[W]`, `[s]` are units, not links, and stay unescaped.
        #[allow(rustdoc::broken_intra_doc_links)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $( $field: $default, )* }
            }
        }

        impl $crate::params::Parameters for $name {
            fn descriptors(&self) -> Vec<$crate::params::ParamDescriptor> {
                vec![ $( $crate::params::ParamDescriptor {
                    name: stringify!($field),
                    description: concat!($($doc),+).trim_ascii(),
                    value: $crate::params::ParamType::to_param(&self.$field),
                }, )* ]
            }

            fn set(
                &mut self,
                name: &str,
                value: &$crate::params::ParamValue,
            ) -> Result<bool, $crate::params::ParamError> {
                match name {
                    $( stringify!($field) => {
                        self.$field = $crate::params::convert(name, value)?;
                        Ok(true)
                    } )*
                    _ => Ok(false),
                }
            }
        }
    };
}

/// Checks that a parameter is finite and strictly positive.
pub fn require_positive(name: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::invalid(name, "must be finite and > 0", value))
    }
}

/// Checks that a parameter is finite and not negative.
pub fn require_non_negative(name: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::invalid(name, "must be finite and >= 0", value))
    }
}

/// Checks that a parameter is finite.
pub fn require_finite(name: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ParamError::invalid(name, "must be finite", value))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    parameter_struct! {
        /// Test parameters.
        pub struct Sample {
            /// A double.
            x: f64 = 2.0,
            /// A flag.
            on: bool = true,
            /// A name.
            label: String = "a".to_string(),
        }
    }

    #[test]
    fn set_and_list() {
        let mut p = Sample::default();
        assert!(p.set("x", &ParamValue::Integer(3)).unwrap());
        assert_eq!(p.x, 3.0);
        assert!(!p.set("nope", &ParamValue::Bool(true)).unwrap());
        let err = p.set("on", &ParamValue::Double(1.0)).unwrap_err();
        assert_eq!(
            err.to_string(),
            "parameter `on` must be of type bool, got double `1.0`"
        );
        let err = p.set_known("nope", &ParamValue::Bool(true)).unwrap_err();
        assert!(err.to_string().contains("unknown parameter `nope`"));
        assert!(err.to_string().contains("x, on, label"));
        let d = p.descriptors();
        assert_eq!(d[2].description, "A name.");
        assert_eq!(d[2].value, ParamValue::String("a".into()));
    }

    #[test]
    fn checks() {
        assert!(require_positive("r", 1.0).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(require_positive("r", bad).is_err());
        }
        assert!(require_non_negative("t", 0.0).is_ok());
        assert!(require_non_negative("t", -0.1).is_err());
        assert_eq!(
            require_positive("rotor_radius", -2.0)
                .unwrap_err()
                .to_string(),
            "parameter `rotor_radius` must be finite and > 0, got -2"
        );
    }
}
