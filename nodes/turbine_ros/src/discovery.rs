//! How far a participant looks for peers, from the environment as ROS 2 configures it.
//!
//! Iron and later (feature `jazzy`): `ROS_AUTOMATIC_DISCOVERY_RANGE` = `SUBNET` (default),
//! `LOCALHOST`, `OFF` or `SYSTEM_DEFAULT`, and `ROS_STATIC_PEERS`; the deprecated
//! `ROS_LOCALHOST_ONLY=1` still means `LOCALHOST` when no range is set, as rcl does. Humble
//! (feature `humble`): `ROS_LOCALHOST_ONLY=1` only.
//!
//! The RustDDS 0.15.1 knobs behind each range:
//!
//! | range | interfaces (multicast and announced locators) | SPDP to 127.0.0.1 peers |
//! |---|---|---|
//! | `SUBNET`, `SYSTEM_DEFAULT` | all | yes |
//! | `LOCALHOST` | `127.0.0.1` only | yes |
//! | `OFF` | none | no |
//!
//! Two limits follow from RustDDS and are checked by [`Discovery::check_participants`] (which
//! also refuses several participants under `OFF`):
//! without a multicast interface in range, participants find each other only by the SPDP
//! unicast to participant ids 0..11 on 127.0.0.1, so at most 12 participants per host and domain
//! find each other; and a reader gets the samples of a writer of its own participant only by
//! multicast (RustDDS has no in-process path), so composed nodes need one too.
//!
//! `ROS_STATIC_PEERS` cannot be honoured: RustDDS 0.15.1 has no initial-peers setting. A
//! non-empty value is an error rather than a silently ignored setting.

use std::net::{IpAddr, Ipv4Addr};

use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder};

/// Participants per host and domain that find each other by SPDP unicast on 127.0.0.1
/// (`SPDP_LOCALHOST_PEER_COUNT` of RustDDS 0.15.1).
pub const LOOPBACK_PEER_LIMIT: usize = 12;

/// `ROS_AUTOMATIC_DISCOVERY_RANGE`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Every node reachable by multicast (the default).
    Subnet,
    /// Nodes on this machine only: not one packet leaves it.
    Localhost,
    /// No other node, not even on this machine.
    Off,
    /// The middleware's own settings (for RustDDS the same as `Subnet`).
    SystemDefault,
}

impl DiscoveryRange {
    /// The environment variable's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            DiscoveryRange::Subnet => "SUBNET",
            DiscoveryRange::Localhost => "LOCALHOST",
            DiscoveryRange::Off => "OFF",
            DiscoveryRange::SystemDefault => "SYSTEM_DEFAULT",
        }
    }
}

/// A discovery setting that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DiscoveryError {
    /// An unknown range.
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE=`{0}`: must be SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT"
    )]
    Range(String),
    /// Static peers were asked for.
    #[error(
        "ROS_STATIC_PEERS=`{0}`: static peers are not supported (RustDDS 0.15.1 has no \
         initial-peers setting); unset it and use ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET with \
         multicast between the hosts"
    )]
    StaticPeers(String),
    /// `ROS_LOCALHOST_ONLY` is neither 0 nor 1.
    #[error("ROS_LOCALHOST_ONLY=`{0}`: must be 0 or 1")]
    LocalhostOnly(String),
    /// More participants than can find each other.
    #[error(
        "{count} DDS participants on one host and domain, but no interface in the discovery \
         range ({range}) has multicast: RustDDS then finds peers only by SPDP unicast to the \
         first {LOOPBACK_PEER_LIMIT} participant ids on 127.0.0.1, so some would never meet. \
         Compose nodes into containers (composition:=true) with multicast, enable multicast on \
         loopback (`ip link set lo multicast on`), or start fewer nodes"
    )]
    TooManyParticipants {
        /// Participants planned.
        count: usize,
        /// The range in force.
        range: &'static str,
    },
    /// Several participants that are not to discover each other.
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF: the {count} DDS participants of this launch would \
         never find each other; use LOCALHOST to keep the study on this machine"
    )]
    Off {
        /// Participants planned.
        count: usize,
    },
    /// Composed nodes without multicast.
    #[error(
        "composed nodes in one process need multicast on an interface of the discovery range \
         ({range}): RustDDS delivers a writer's samples to a reader of the same participant \
         only by multicast. Enable multicast on loopback (`ip link set lo multicast on`), \
         let the composed nodes hand each other their samples in the process \
         (intra_process:=true, the load option use_intra_process_comms) or run the nodes as \
         separate processes (composition:=false)"
    )]
    CompositionWithoutMulticast {
        /// The range in force.
        range: &'static str,
    },
}

/// The discovery settings of this process.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Discovery {
    /// How far to look.
    pub range: DiscoveryRange,
}

/// Reads a variable; unset and empty are the same, as in rcutils.
fn var(name: &str, env: &dyn Fn(&str) -> Option<String>) -> Option<String> {
    env(name)
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
}

impl Discovery {
    /// From this process's environment.
    pub fn from_env() -> Result<Self, DiscoveryError> {
        Self::from_vars(&|name| std::env::var(name).ok())
    }

    /// From variables looked up by `env` (the environment, or a test's table).
    pub fn from_vars(env: &dyn Fn(&str) -> Option<String>) -> Result<Self, DiscoveryError> {
        let localhost_only = match var("ROS_LOCALHOST_ONLY", env).as_deref() {
            None | Some("0") => false,
            Some("1") => true,
            Some(other) => return Err(DiscoveryError::LocalhostOnly(other.to_string())),
        };
        if cfg!(feature = "humble") {
            // Humble has neither a range nor static peers.
            let range = if localhost_only {
                DiscoveryRange::Localhost
            } else {
                DiscoveryRange::Subnet
            };
            return Ok(Discovery { range });
        }
        let range = match var("ROS_AUTOMATIC_DISCOVERY_RANGE", env).as_deref() {
            None if localhost_only => {
                log::warn!(
                    "ROS_LOCALHOST_ONLY is deprecated since Iron; using \
                     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"
                );
                DiscoveryRange::Localhost
            }
            None | Some("SUBNET") => DiscoveryRange::Subnet,
            Some("LOCALHOST") => DiscoveryRange::Localhost,
            Some("OFF") => DiscoveryRange::Off,
            Some("SYSTEM_DEFAULT") => DiscoveryRange::SystemDefault,
            Some(other) => return Err(DiscoveryError::Range(other.to_string())),
        };
        // Static peers do not apply with OFF (ROS 2's table), so they are no error there.
        if let Some(peers) = var("ROS_STATIC_PEERS", env)
            && range != DiscoveryRange::Off
            && peers.split(';').any(|p| !p.trim().is_empty())
        {
            return Err(DiscoveryError::StaticPeers(peers));
        }
        Ok(Discovery { range })
    }

    /// The addresses RustDDS may use, `None` for all.
    fn only_networks(&self) -> Option<Vec<IpAddr>> {
        match self.range {
            DiscoveryRange::Subnet | DiscoveryRange::SystemDefault => None,
            DiscoveryRange::Localhost => Some(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)]),
            DiscoveryRange::Off => Some(Vec::new()),
        }
    }

    /// A participant builder for `domain` with this range.
    pub fn participant_builder(&self, domain: u16) -> DomainParticipantBuilder {
        let builder = DomainParticipantBuilder::new(domain)
            .same_host_loopback(self.range != DiscoveryRange::Off);
        match self.only_networks() {
            Some(nets) => builder.with_only_networks(nets),
            None => builder,
        }
    }

    /// A participant for `domain` with this range.
    pub fn participant(&self, domain: u16) -> Result<DomainParticipant, String> {
        self.participant_builder(domain)
            .build()
            .map_err(|e| format!("{e:?}"))
    }

    /// Whether RustDDS will multicast on some interface in range (IPv4, as RustDDS uses).
    pub fn has_multicast(&self) -> bool {
        let only = self.only_networks();
        netdev::get_interfaces().iter().any(|iface| {
            iface.is_up()
                && iface.is_multicast()
                && iface.ipv4.iter().any(|net| {
                    let ip = IpAddr::V4(net.addr());
                    only.as_ref().is_none_or(|nets| nets.contains(&ip))
                })
        })
    }

    /// Checks that `participants` processes on this host, `containers` of them hosting composed
    /// nodes that hear each other over DDS, can find each other and themselves with this range.
    pub fn check_participants(
        &self,
        participants: usize,
        containers: usize,
    ) -> Result<(), DiscoveryError> {
        let range = self.range.as_str();
        if self.range == DiscoveryRange::Off {
            if participants > 1 {
                return Err(DiscoveryError::Off {
                    count: participants,
                });
            }
            if containers > 0 {
                return Err(DiscoveryError::CompositionWithoutMulticast { range });
            }
            return Ok(());
        }
        if self.has_multicast() {
            return Ok(());
        }
        if participants > LOOPBACK_PEER_LIMIT {
            return Err(DiscoveryError::TooManyParticipants {
                count: participants,
                range,
            });
        }
        if containers > 0 {
            return Err(DiscoveryError::CompositionWithoutMulticast { range });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from(vars: &[(&str, &str)]) -> Result<Discovery, DiscoveryError> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        Discovery::from_vars(&|name| vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone()))
    }

    #[cfg(not(feature = "humble"))]
    #[test]
    fn ranges_are_read_as_rcl_reads_them() {
        let range = |vars: &[(&str, &str)]| from(vars).map(|d| d.range);
        assert_eq!(range(&[]), Ok(DiscoveryRange::Subnet));
        assert_eq!(
            range(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "")]),
            Ok(DiscoveryRange::Subnet)
        );
        assert_eq!(
            range(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")]),
            Ok(DiscoveryRange::Localhost)
        );
        assert_eq!(
            range(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")]),
            Ok(DiscoveryRange::Off)
        );
        assert_eq!(
            range(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "SYSTEM_DEFAULT")]),
            Ok(DiscoveryRange::SystemDefault)
        );
        assert_eq!(
            range(&[("ROS_LOCALHOST_ONLY", "1")]),
            Ok(DiscoveryRange::Localhost)
        );
        // An explicit range wins over the deprecated variable.
        assert_eq!(
            range(&[
                ("ROS_LOCALHOST_ONLY", "1"),
                ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
            ]),
            Ok(DiscoveryRange::Subnet)
        );
        assert_eq!(
            range(&[("ROS_STATIC_PEERS", " ; ")]),
            Ok(DiscoveryRange::Subnet)
        );
        assert_eq!(
            range(&[
                ("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF"),
                ("ROS_STATIC_PEERS", "192.168.0.1")
            ]),
            Ok(DiscoveryRange::Off)
        );
    }

    #[cfg(not(feature = "humble"))]
    #[test]
    fn bad_values_are_named() {
        let err = from(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "NEARBY")]).unwrap_err();
        assert!(err.to_string().contains("`NEARBY`"), "{err}");
        assert!(
            err.to_string().starts_with("ROS_AUTOMATIC_DISCOVERY_RANGE"),
            "{err}"
        );
        let err = from(&[("ROS_STATIC_PEERS", "192.168.0.1;remote.com")]).unwrap_err();
        assert!(err.to_string().contains("192.168.0.1;remote.com"), "{err}");
        let err = from(&[("ROS_LOCALHOST_ONLY", "yes")]).unwrap_err();
        assert!(
            err.to_string().contains("ROS_LOCALHOST_ONLY=`yes`"),
            "{err}"
        );
    }

    #[cfg(feature = "humble")]
    #[test]
    fn humble_reads_localhost_only() {
        let range = |vars: &[(&str, &str)]| from(vars).map(|d| d.range);
        assert_eq!(range(&[]), Ok(DiscoveryRange::Subnet));
        assert_eq!(
            range(&[("ROS_LOCALHOST_ONLY", "1")]),
            Ok(DiscoveryRange::Localhost)
        );
        assert_eq!(
            range(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "NEARBY")]),
            Ok(DiscoveryRange::Subnet)
        );
    }

    #[test]
    fn off_takes_one_lone_node_and_localhost_needs_multicast_for_many() {
        let off = Discovery {
            range: DiscoveryRange::Off,
        };
        assert_eq!(off.check_participants(1, 0), Ok(()));
        assert_eq!(
            off.check_participants(5, 0),
            Err(DiscoveryError::Off { count: 5 })
        );
        assert!(matches!(
            off.check_participants(1, 1),
            Err(DiscoveryError::CompositionWithoutMulticast { range: "OFF" })
        ));
        let local = Discovery {
            range: DiscoveryRange::Localhost,
        };
        // Loopback's MULTICAST flag decides; both outcomes are checked against it.
        let lo_multicast = netdev::get_interfaces()
            .iter()
            .any(|i| i.is_loopback() && i.is_up() && i.is_multicast());
        assert_eq!(local.has_multicast(), lo_multicast);
        assert_eq!(local.check_participants(LOOPBACK_PEER_LIMIT, 0), Ok(()));
        let many = local.check_participants(LOOPBACK_PEER_LIMIT + 1, 0);
        let composed = local.check_participants(2, 1);
        if lo_multicast {
            assert_eq!(many, Ok(()));
            assert_eq!(composed, Ok(()));
        } else {
            let err = many.unwrap_err().to_string();
            assert!(err.starts_with("13 DDS participants"), "{err}");
            assert!(err.contains("(LOCALHOST)"), "{err}");
            assert!(matches!(
                composed,
                Err(DiscoveryError::CompositionWithoutMulticast { .. })
            ));
        }
    }
}
