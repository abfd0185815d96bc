//! What a participant may publish and subscribe ([`Grant`]), in the DDS topic names its
//! permissions document lists. Plain data: every build has it (the launcher checks enclaves
//! with it); `super::keystore` (the `security` feature) writes it into signed permissions.

/// What a participant may publish and subscribe: DDS topic names or glob patterns
/// (`rt/*/torque_command`; `*` also matches `/`, as RustDDS's and the spec's fnmatch do).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Grant {
    /// Topics it may write.
    pub publish: Vec<String>,
    /// Topics it may read.
    pub subscribe: Vec<String>,
}

/// The DDS topics (`rt/…`) of the ROS topic `name`, wherever a namespace or a remap that keeps
/// the last name puts it: `wind` → `rt/wind`, `rt/*/wind`.
pub fn ros_topic(name: &str) -> [String; 2] {
    let base = name.trim_start_matches('/');
    [format!("rt/{base}"), format!("rt/*/{base}")]
}

/// What every ros2-client node writes, whatever it does (a tool node too: ros2-client creates
/// a `/parameter_events` writer for each node, and RustDDS refuses a node whose permissions
/// lack it).
const EVERY_NODE_PUBLISHES: [&str; 2] = ["/rosout", "/parameter_events"];

impl Grant {
    /// A node that publishes and subscribes these ROS topics (names relative or absolute;
    /// see [`ros_topic`]), with what every ROS node does besides: `/rosout`,
    /// `/parameter_events`, `ros_discovery_info`, `/clock` (`use_sim_time`), the undecodable
    /// input counts and its parameter services.
    pub fn node(publishes: &[&str], subscribes: &[&str]) -> Self {
        let mut g = Grant::default();
        let ros =
            |names: &[&str]| -> Vec<String> { names.iter().flat_map(|n| ros_topic(n)).collect() };
        g.publish = ros(publishes);
        g.publish.extend(ros(&EVERY_NODE_PUBLISHES));
        g.publish.extend(ros(&["/undecodable_input"]));
        g.publish
            .extend(["ros_discovery_info".into(), "rr/*Reply".into()]);
        g.subscribe = ros(subscribes);
        g.subscribe.extend(ros(&["/parameter_events", "/clock"]));
        g.subscribe
            .extend(["ros_discovery_info".into(), "rq/*Request".into()]);
        g.dedup();
        g
    }

    /// A command-line tool (`turbine echo`, `node list`, `param`): reads every topic, writes
    /// none of a study's; it may call parameter services and log.
    pub fn tool() -> Self {
        let mut g = Grant {
            publish: EVERY_NODE_PUBLISHES
                .iter()
                .flat_map(|n| ros_topic(n))
                .collect(),
            subscribe: vec!["*".into()],
        };
        g.publish
            .extend(["ros_discovery_info".into(), "rq/*Request".into()]);
        g
    }

    /// The union of two grants (the nodes of one container share its participant).
    pub fn union(mut self, other: &Grant) -> Self {
        self.publish.extend(other.publish.iter().cloned());
        self.subscribe.extend(other.subscribe.iter().cloned());
        self.dedup();
        self
    }

    fn dedup(&mut self) {
        for v in [&mut self.publish, &mut self.subscribe] {
            let mut seen = std::collections::BTreeSet::new();
            v.retain(|t| seen.insert(t.clone()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a grant lets through, matched as RustDDS matches permissions (glob patterns, `*`
    /// across `/`).
    fn allows(patterns: &[String], topic: &str) -> bool {
        patterns
            .iter()
            .any(|p| glob::Pattern::new(p).unwrap().matches(topic))
    }

    #[test]
    fn a_node_grant_is_its_topics_in_any_namespace_and_ros_housekeeping() {
        let plant = Grant::node(&["generator_state"], &["wind", "torque_command"]);
        for t in [
            "rt/generator_state",
            "rt/turbine_0/generator_state",
            "rt/rosout",
        ] {
            assert!(allows(&plant.publish, t), "{t}");
        }
        for t in [
            "rt/turbine_0/torque_command",
            "rt/torque_command",
            "rt/wind",
            "rt/a/generator_statex",
        ] {
            assert!(!allows(&plant.publish, t), "{t}");
        }
        assert!(allows(&plant.subscribe, "rt/turbine_0/torque_command"));
        assert!(allows(
            &plant.subscribe,
            "rq/turbine_0/generator_plant/get_parametersRequest"
        ));
        assert!(!allows(&plant.subscribe, "rt/turbine_0/sample_energy"));
        let tool = Grant::tool();
        assert!(allows(&tool.subscribe, "rt/turbine_0/torque_command"));
        assert!(!allows(&tool.publish, "rt/turbine_0/torque_command"));
        for g in [&plant, &tool] {
            assert!(allows(&g.publish, "rt/parameter_events"));
            assert!(allows(&g.publish, "ros_discovery_info"));
        }
        let both = plant.clone().union(&Grant::node(&["torque_command"], &[]));
        assert!(allows(&both.publish, "rt/turbine_0/torque_command"));
        assert_eq!(both.publish.iter().filter(|t| *t == "rt/rosout").count(), 1);
    }
}
