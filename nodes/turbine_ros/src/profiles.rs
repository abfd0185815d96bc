//! The QoS profiles of our writers and readers: data topics, latched status topics and
//! `/rosout` (rcl's).

use std::time::Duration;

use ros2_client::QosProfile;
use ros2_client::qos;

/// How long a reliable writer of ours waits for its readers' acknowledgements when its send
/// window is full (RustDDS 0.15 holds as many unacknowledged samples as the history's depth)
/// before `publish` fails with `WouldBlock`. ros2-client's default is 100 ms: a reader process
/// starved for that long on a loaded 2-core machine (a debug build beside the soak test) made a
/// lockstep controller fail its study (CI, 2026-12-22). The study's nodes want back-pressure
/// there, not failure; a reader that is gone for good still fails the writer, 2 s later.
pub const PUBLISH_WAIT: Duration = Duration::from_secs(2);

/// QoS for data topics: RELIABLE (a full send window waits [`PUBLISH_WAIT`]), VOLATILE,
/// KEEP_LAST `depth` (the recommendation of ros2-conventions.md §1.8; echo and record adapt to
/// it).
pub fn data_qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(qos::WhenFull::Wait(PUBLISH_WAIT))
        .durability(qos::Durability::Volatile)
        .history(qos::History::KeepLast { depth })
}

/// `/rosout` with rcl's QoS (`rcl_qos_profile_rosout_default`): RELIABLE, TRANSIENT_LOCAL,
/// KEEP_LAST 1000, lifespan 10 s, so that a late `ros2 topic echo /rosout` sees the history
/// (ros2-client's own writer keeps only the last message).
pub fn rosout_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(qos::WhenFull::DEFAULT)
        .durability(qos::Durability::TransientLocal)
        .history(qos::History::KeepLast { depth: 1000 })
        .lifespan(Some(Duration::from_secs(10)))
}

/// QoS for latched status topics: RELIABLE (waiting [`PUBLISH_WAIT`] as [`data_qos`]),
/// TRANSIENT_LOCAL, KEEP_LAST 1.
pub fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(qos::WhenFull::Wait(PUBLISH_WAIT))
        .durability(qos::Durability::TransientLocal)
        .history(qos::History::KeepLast { depth: 1 })
}
