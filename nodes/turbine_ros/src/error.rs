//! The error of starting a node (its command line, parameters, domain, discovery, security or
//! DDS), in a module of its own so that the parts of a node can name it without importing the
//! node.

use thiserror::Error;
use turbine_core::params::ParamError;
use turbine_core::params::file::{ApplyError, ParamFileError};

use crate::args::ArgsError;
use crate::discovery::DiscoveryError;
use crate::security::SecurityError;

/// Errors starting a node.
#[derive(Debug, Error)]
pub enum NodeError {
    /// Bad command line.
    #[error(transparent)]
    Args(#[from] ArgsError),
    /// A parameters file could not be read.
    #[error(transparent)]
    ParamsFile(#[from] ParamFileError),
    /// A parameters file sets a bad value or an unknown name.
    #[error(transparent)]
    Apply(#[from] ApplyError),
    /// A `-p` parameter is wrong.
    #[error("-p {name}: {source}")]
    Param {
        /// Parameter.
        name: String,
        /// Why.
        #[source]
        source: ParamError,
    },
    /// `ROS_DOMAIN_ID` is not a domain.
    #[error("ROS_DOMAIN_ID=`{0}`: must be an integer from 0 to 232")]
    Domain(String),
    /// The discovery environment is wrong.
    #[error(transparent)]
    Discovery(#[from] DiscoveryError),
    /// DDS refused.
    #[error("DDS: {0}")]
    Dds(String),
    /// The security environment or the enclave is wrong.
    #[error(transparent)]
    Security(#[from] SecurityError),
}
