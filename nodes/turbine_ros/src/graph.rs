//! The ROS graph as the command-line tools see it, from DDS discovery (ros2-client has no graph
//! queries of its own beyond raw RustDDS data):
//!
//! - topics with their types and the QoS their publishers offer (what `ros2 topic list -t`
//!   prints and what `ros2 topic echo` adapts its QoS to), from the endpoints found by SEDP;
//! - nodes, from `ros_discovery_info` (`rmw_dds_common/msg/ParticipantEntitiesInfo`, what
//!   `ros2 node list` reads).
//!
//! The name rules are those of the ROS tools (ros2-conventions.md §1.1): only DDS topics with
//! the `rt/` prefix are ROS topics; a type is a ROS type if it is `pkg::msg::dds_::Type_` (other
//! type names are shown as they are); a name with a segment starting with `_` is hidden.

use std::collections::{BTreeMap, BTreeSet};

use ros2_client::Gid;
use ros2_client::dds::rustdds::DomainParticipant;
use ros2_client::dds::rustdds::policy::{Durability, Reliability};
use serde::{Deserialize, Serialize};

/// DDS topic of the graph information (no `rt/` prefix).
pub const ROS_DISCOVERY_TOPIC: &str = "ros_discovery_info";
/// Package and name of its type, `rmw_dds_common/msg/ParticipantEntitiesInfo`.
pub const ROS_DISCOVERY_TYPE: (&str, &str) = ("rmw_dds_common", "ParticipantEntitiesInfo");

/// The two QoS policies that decide whether a subscription matches a publisher (history depth
/// does not take part in matching; deadline, liveliness and lifespan are left at their defaults
/// by every node here and by the ROS tools).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Offered {
    /// RELIABLE (else BEST_EFFORT).
    pub reliable: bool,
    /// TRANSIENT_LOCAL or stronger (else VOLATILE).
    pub transient_local: bool,
}

impl Offered {
    /// `reliable, transient_local` as ROS prints them.
    pub fn describe(&self) -> String {
        format!(
            "{}, {}",
            if self.reliable {
                "RELIABLE"
            } else {
                "BEST_EFFORT"
            },
            if self.transient_local {
                "TRANSIENT_LOCAL"
            } else {
                "VOLATILE"
            }
        )
    }
}

/// What `ros2 topic echo` requests given the publishers' offers: RELIABLE only if every
/// publisher is reliable, TRANSIENT_LOCAL only if every publisher is transient-local (so that the
/// subscription matches them all); BEST_EFFORT, VOLATILE when there is no publisher.
pub fn adapt_to_offers(offers: impl IntoIterator<Item = Offered>) -> Offered {
    let mut any = false;
    let mut all = Offered {
        reliable: true,
        transient_local: true,
    };
    for o in offers {
        any = true;
        all.reliable &= o.reliable;
        all.transient_local &= o.transient_local;
    }
    if any { all } else { Offered::default() }
}

/// A remote publisher or subscription on a ROS topic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint {
    /// ROS topic name, e.g. `/gamma_0_9/generator_state`.
    pub topic: String,
    /// DDS type name, e.g. `turbine_msgs::msg::dds_::GeneratorState_`.
    pub dds_type: String,
    /// Offered (publisher) or requested (subscription) QoS.
    pub qos: Offered,
    /// Gid of the endpoint's participant.
    pub participant: Gid,
}

impl Endpoint {
    /// The ROS type name (`pkg/msg/Type`), or the DDS type name if it is not a ROS type.
    pub fn ros_type(&self) -> String {
        ros_type(&self.dds_type)
    }
}

/// A ROS topic and everything discovered on it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TopicInfo {
    /// ROS topic name.
    pub name: String,
    /// Its types (ROS names, else DDS names), sorted, each once: from publishers and
    /// subscriptions, as `ros2 topic list -t` shows them.
    pub types: Vec<String>,
    /// Remote publishers.
    pub publishers: Vec<Endpoint>,
    /// Remote subscriptions.
    pub subscriptions: Vec<Endpoint>,
}

impl TopicInfo {
    /// Whether the name is hidden (`ros2 topic list` needs `--include-hidden-topics`).
    pub fn hidden(&self) -> bool {
        is_hidden(&self.name)
    }

    /// The publishers' types, sorted, each once.
    pub fn publisher_types(&self) -> Vec<String> {
        let set: BTreeSet<String> = self.publishers.iter().map(Endpoint::ros_type).collect();
        set.into_iter().collect()
    }

    /// The QoS a subscription should request to match every publisher ([`adapt_to_offers`]).
    pub fn subscription_qos(&self) -> Offered {
        adapt_to_offers(self.publishers.iter().map(|p| p.qos))
    }

    /// One line of `ros2 topic list` (`-t`: `/name [pkg/msg/Type]`).
    pub fn list_line(&self, show_types: bool) -> String {
        if show_types {
            format!("{} [{}]", self.name, self.types.join(", "))
        } else {
            self.name.clone()
        }
    }
}

/// The ROS name of a DDS topic: `rt/x/y` → `/x/y`; `None` for other DDS topics (services,
/// `ros_discovery_info`, plain DDS), which the ROS tools do not list as topics.
pub fn ros_topic_name(dds_topic: &str) -> Option<String> {
    let rest = dds_topic.strip_prefix("rt/")?;
    (!rest.is_empty()).then(|| format!("/{rest}"))
}

/// The ROS type name of a DDS type name (`pkg::msg::dds_::Type_` → `pkg/msg/Type`), or the DDS
/// name itself if it does not follow the ROS mangling.
pub fn ros_type(dds_type: &str) -> String {
    turbine_interfaces::registry::ros_type_name(dds_type).unwrap_or_else(|| dds_type.to_string())
}

/// Whether a ROS name (topic or node) is hidden: one of its segments starts with `_`.
pub fn is_hidden(name: &str) -> bool {
    name.split('/').any(|s| s.starts_with('_'))
}

/// Groups endpoints by topic, sorted by name.
pub fn collect_topics(publishers: Vec<Endpoint>, subscriptions: Vec<Endpoint>) -> Vec<TopicInfo> {
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let mut types: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (is_pub, e) in publishers
        .into_iter()
        .map(|e| (true, e))
        .chain(subscriptions.into_iter().map(|e| (false, e)))
    {
        types
            .entry(e.topic.clone())
            .or_default()
            .insert(e.ros_type());
        let t = topics.entry(e.topic.clone()).or_insert_with(|| TopicInfo {
            name: e.topic.clone(),
            ..TopicInfo::default()
        });
        if is_pub {
            t.publishers.push(e);
        } else {
            t.subscriptions.push(e);
        }
    }
    topics
        .into_values()
        .map(|mut t| {
            t.types = types
                .remove(&t.name)
                .unwrap_or_default()
                .into_iter()
                .collect();
            t
        })
        .collect()
}

/// The Gid of the participant owning an endpoint GUID (its prefix with the participant entity
/// id `00 00 01 c1`).
fn participant_gid(endpoint_guid: [u8; 16]) -> Gid {
    let mut b = endpoint_guid;
    b[12..].copy_from_slice(&[0, 0, 1, 0xc1]);
    Gid::from(b)
}

/// The publishers and subscriptions on ROS topics in `participant`'s discovery database
/// (RustDDS lists the participant's own endpoints there too).
pub fn discovered_endpoints(participant: &DomainParticipant) -> (Vec<Endpoint>, Vec<Endpoint>) {
    let publishers = participant
        .discovered_writers()
        .into_iter()
        .filter_map(|w| {
            let d = &w.publication_topic_data;
            Some(Endpoint {
                topic: ros_topic_name(&d.topic_name)?,
                dds_type: d.type_name.clone(),
                qos: Offered {
                    // Absent from SEDP: the DDS defaults for a writer (RELIABLE, VOLATILE).
                    reliable: !matches!(d.reliability, Some(Reliability::BestEffort)),
                    transient_local: matches!(
                        d.durability,
                        Some(
                            Durability::TransientLocal
                                | Durability::Transient
                                | Durability::Persistent
                        )
                    ),
                },
                participant: participant_gid(w.writer_proxy.remote_writer_guid.to_bytes()),
            })
        })
        .collect();
    let subscriptions = participant
        .discovered_readers()
        .into_iter()
        .filter_map(|r| {
            let d = &r.subscription_topic_data;
            let qos = d.qos();
            Some(Endpoint {
                topic: ros_topic_name(d.topic_name())?,
                dds_type: d.type_name().clone(),
                qos: Offered {
                    reliable: qos.is_reliable(),
                    transient_local: !qos.is_volatile() && qos.durability().is_some(),
                },
                participant: participant_gid(r.reader_proxy.remote_reader_guid.to_bytes()),
            })
        })
        .collect();
    (publishers, subscriptions)
}

/// Every ROS topic `participant` has discovered, sorted by name.
pub fn discovered_topics(participant: &DomainParticipant) -> Vec<TopicInfo> {
    let (p, s) = discovered_endpoints(participant);
    collect_topics(p, s)
}

/// The participants that publish `ros_discovery_info` (every ROS 2 participant does; `participant`
/// itself included).
pub fn graph_participants(participant: &DomainParticipant) -> BTreeSet<Gid> {
    participant
        .discovered_writers()
        .into_iter()
        .filter(|w| w.publication_topic_data.topic_name == ROS_DISCOVERY_TOPIC)
        .map(|w| participant_gid(w.writer_proxy.remote_writer_guid.to_bytes()))
        .collect()
}

/// A reader of `ros_discovery_info` for `node` on `context`, as the ROS graph cache reads it:
/// RELIABLE, TRANSIENT_LOCAL, KEEP_ALL (every participant's latched sample arrives on the one
/// instance of this keyless topic).
pub fn discovery_info_subscription(
    context: &ros2_client::dds::Context,
    node: &mut ros2_client::dds::Node,
) -> Result<ros2_client::dds::Subscription<ParticipantEntitiesInfo>, String> {
    use ros2_client::{QosProfile, qos};
    let q = QosProfile::publisher_default()
        .reliability_reliable(qos::WhenFull::DEFAULT)
        .durability(qos::Durability::TransientLocal)
        .history(qos::History::KeepAll);
    let topic = context
        .create_topic(
            ROS_DISCOVERY_TOPIC.to_string(),
            ros2_client::MessageTypeName::new(ROS_DISCOVERY_TYPE.0, ROS_DISCOVERY_TYPE.1),
            &q,
        )
        .map_err(|e| format!("ros_discovery_info topic: {e:?}"))?;
    node.create_subscription(&topic, Some(q))
        .map_err(|e| format!("ros_discovery_info subscription: {e:?}"))
}

/// `rmw_dds_common/msg/ParticipantEntitiesInfo`: the nodes of one participant. Decoded here
/// rather than with ros2-client's type, which rejects a whole sample for one node name it does
/// not accept. The Gid size is the distribution's (`jazzy`: 16 bytes, `humble`: 24).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParticipantEntitiesInfo {
    /// The participant's Gid.
    pub gid: Gid,
    /// Its nodes.
    pub node_entities_info_seq: Vec<NodeEntitiesInfo>,
}

/// `rmw_dds_common/msg/NodeEntitiesInfo`: one node and its endpoints.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct NodeEntitiesInfo {
    /// Namespace, e.g. `/gamma_0_9` (`/` for the root).
    pub node_namespace: String,
    /// Name, e.g. `generator_plant`.
    pub node_name: String,
    /// Gids of its readers.
    pub reader_gid_seq: Vec<Gid>,
    /// Gids of its writers.
    pub writer_gid_seq: Vec<Gid>,
}

impl NodeEntitiesInfo {
    /// `/ns/name`, as `ros2 node list` prints it.
    pub fn fully_qualified_name(&self) -> String {
        if self.node_namespace.ends_with('/') {
            format!("{}{}", self.node_namespace, self.node_name)
        } else {
            format!("{}/{}", self.node_namespace, self.node_name)
        }
    }

    /// Whether `ros2 node list` hides it (without `--all`): the name starts with `_`.
    pub fn hidden(&self) -> bool {
        self.node_name.starts_with('_')
    }
}

/// The nodes of the graph, by participant: the newest `ros_discovery_info` of each.
#[derive(Clone, Debug, Default)]
pub struct NodeGraph {
    participants: BTreeMap<Gid, Vec<NodeEntitiesInfo>>,
}

impl NodeGraph {
    /// Takes a participant's newest information; whether anything changed.
    pub fn update(&mut self, info: ParticipantEntitiesInfo) -> bool {
        let old = self
            .participants
            .insert(info.gid, info.node_entities_info_seq.clone());
        old.as_ref() != Some(&info.node_entities_info_seq)
    }

    /// Forgets participants not in `alive` (gone from discovery).
    pub fn retain(&mut self, alive: &BTreeSet<Gid>) {
        self.participants.retain(|g, _| alive.contains(g));
    }

    /// The node (fully qualified) that announces `writer` among its writers.
    pub fn writer_node(&self, writer: &Gid) -> Option<String> {
        self.nodes()
            .into_iter()
            .find(|(_, n)| n.writer_gid_seq.contains(writer))
            .map(|(_, n)| n.fully_qualified_name())
    }

    /// The participants heard from.
    pub fn participants(&self) -> BTreeSet<Gid> {
        self.participants.keys().copied().collect()
    }

    /// Every node with its participant.
    pub fn nodes(&self) -> Vec<(Gid, &NodeEntitiesInfo)> {
        self.participants
            .iter()
            .flat_map(|(g, nodes)| nodes.iter().map(move |n| (*g, n)))
            .collect()
    }

    /// Fully qualified node names, sorted, duplicates kept (as `ros2 node list`, which warns
    /// about them); hidden nodes only with `include_hidden`.
    pub fn node_names(&self, include_hidden: bool) -> Vec<String> {
        let mut names: Vec<String> = self
            .nodes()
            .into_iter()
            .filter(|(_, n)| include_hidden || !n.hidden())
            .map(|(_, n)| n.fully_qualified_name())
            .collect();
        names.sort();
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(topic: &str, ty: &str, reliable: bool, transient_local: bool) -> Endpoint {
        Endpoint {
            topic: topic.into(),
            dds_type: ty.into(),
            qos: Offered {
                reliable,
                transient_local,
            },
            participant: Gid::from([7u8; 16]),
        }
    }

    #[test]
    fn names_and_types_follow_the_ros_rules() {
        assert_eq!(
            ros_topic_name("rt/gamma_0_9/wind").unwrap(),
            "/gamma_0_9/wind"
        );
        assert_eq!(ros_topic_name("rt/rosout").unwrap(), "/rosout");
        assert_eq!(ros_topic_name("ros_discovery_info"), None);
        assert_eq!(ros_topic_name("rq/x/get_parametersRequest"), None);
        assert_eq!(ros_topic_name("rt/"), None);
        assert_eq!(
            ros_type("turbine_msgs::msg::dds_::WindSample_"),
            "turbine_msgs/msg/WindSample"
        );
        assert_eq!(ros_type("PlainDdsType"), "PlainDdsType");
        assert!(is_hidden("/_private/x"));
        assert!(is_hidden("/a/_x"));
        assert!(!is_hidden("/gamma_0_9/generator_state"));
    }

    #[test]
    fn echo_qos_matches_every_publisher() {
        let tl = Offered {
            reliable: true,
            transient_local: true,
        };
        let rv = Offered {
            reliable: true,
            transient_local: false,
        };
        let be = Offered {
            reliable: false,
            transient_local: false,
        };
        assert_eq!(adapt_to_offers([tl]), tl);
        assert_eq!(adapt_to_offers([tl, rv]), rv);
        assert_eq!(adapt_to_offers([rv, be]), be);
        assert_eq!(
            adapt_to_offers([
                Offered {
                    reliable: false,
                    transient_local: true
                },
                tl
            ]),
            Offered {
                reliable: false,
                transient_local: true
            }
        );
        assert_eq!(adapt_to_offers([]), be);
        assert_eq!(tl.describe(), "RELIABLE, TRANSIENT_LOCAL");
    }

    #[test]
    fn topics_are_grouped_sorted_and_typed() {
        let wind = "turbine_msgs::msg::dds_::WindSample_";
        let t = collect_topics(
            vec![
                ep("/wind", wind, true, true),
                ep("/clock", "rosgraph_msgs::msg::dds_::Clock_", true, false),
            ],
            vec![
                ep("/wind", wind, true, true),
                ep("/wind", "other::msg::dds_::Wind_", false, false),
                ep("/_hidden", wind, true, false),
            ],
        );
        let names: Vec<&str> = t.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["/_hidden", "/clock", "/wind"]);
        assert!(t[0].hidden() && t[0].publishers.is_empty());
        assert_eq!(t[1].list_line(true), "/clock [rosgraph_msgs/msg/Clock]");
        assert_eq!(
            t[2].list_line(true),
            "/wind [other/msg/Wind, turbine_msgs/msg/WindSample]"
        );
        assert_eq!(t[2].list_line(false), "/wind");
        assert_eq!(t[2].publisher_types(), ["turbine_msgs/msg/WindSample"]);
        assert_eq!(t[2].subscriptions.len(), 2);
        assert!(t[2].subscription_qos().transient_local);
    }

    #[test]
    fn participant_gid_is_the_guid_prefix_with_the_participant_entity() {
        let mut guid = [0u8; 16];
        guid[..12].copy_from_slice(&[1; 12]);
        guid[12..].copy_from_slice(&[0, 0, 0x12, 0x03]);
        let g = participant_gid(guid);
        assert_eq!(&g.as_bytes()[..12], &[1; 12]);
        assert_eq!(&g.as_bytes()[12..16], &[0, 0, 1, 0xc1]);
    }

    #[test]
    fn node_graph_lists_fully_qualified_names() {
        let node = |ns: &str, name: &str| NodeEntitiesInfo {
            node_namespace: ns.into(),
            node_name: name.into(),
            reader_gid_seq: vec![],
            writer_gid_seq: vec![],
        };
        let mut g = NodeGraph::default();
        let a = Gid::from([1u8; 16]);
        let b = Gid::from([2u8; 16]);
        assert!(g.update(ParticipantEntitiesInfo {
            gid: a,
            node_entities_info_seq: vec![node("/gamma_0_9", "generator_plant")],
        }));
        assert!(g.update(ParticipantEntitiesInfo {
            gid: b,
            node_entities_info_seq: vec![node("/", "wind_replay"), node("/", "_turbine_nodes_1")],
        }));
        assert!(!g.update(ParticipantEntitiesInfo {
            gid: b,
            node_entities_info_seq: vec![node("/", "wind_replay"), node("/", "_turbine_nodes_1")],
        }));
        assert_eq!(
            g.node_names(false),
            ["/gamma_0_9/generator_plant", "/wind_replay"]
        );
        assert_eq!(g.node_names(true).len(), 3);
        g.retain(&BTreeSet::from([b]));
        assert_eq!(g.node_names(false), ["/wind_replay"]);
        assert_eq!(g.participants(), BTreeSet::from([b]));
    }

    #[test]
    fn participant_entities_info_decodes_from_cdr() {
        // A Jazzy (16-byte Gid) sample: gid, one node `/t` `n` with one reader, no writer.
        #[cfg(not(feature = "humble"))]
        {
            let info = ParticipantEntitiesInfo {
                gid: Gid::from([9u8; 16]),
                node_entities_info_seq: vec![NodeEntitiesInfo {
                    node_namespace: "/t".into(),
                    node_name: "n".into(),
                    reader_gid_seq: vec![Gid::from([3u8; 16])],
                    writer_gid_seq: vec![],
                }],
            };
            let bytes = turbine_interfaces::cdr::to_cdr(&info);
            let back: ParticipantEntitiesInfo = turbine_interfaces::cdr::from_cdr(
                &bytes,
                "rmw_dds_common/msg/ParticipantEntitiesInfo",
            )
            .unwrap();
            assert_eq!(back, info);
            assert_eq!(
                back.node_entities_info_seq[0].fully_qualified_name(),
                "/t/n"
            );
            // 4 encapsulation + 16 gid + 4 count + (4+3 "/t\0", pad 1) + (4+2 "n\0", pad 2)
            // + 4 count + 16 reader + 4 count
            assert_eq!(bytes.len(), 4 + 16 + 4 + 8 + 8 + 4 + 16 + 4);
        }
    }
}
