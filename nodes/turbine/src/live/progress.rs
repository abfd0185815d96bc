//! The launcher's progress line, from `/study_progress`.

use std::time::Duration;

use anyhow::Result;
use futures::StreamExt;
use turbine_interfaces::{self as msg, RosMessage};
use turbine_ros::graph::TopicInfo;
use turbine_ros::security::SecurityEnv;
use turbine_ros::tools::ToolNode;

// --------------------------------------------------------------------------------------------
// The launcher's progress

/// Where a run stands, from `/study_progress`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Samples every turbine has accounted.
    pub done: u64,
    /// Samples in the series.
    pub total: u64,
    /// Simulated time of the newest accounted sample [s since the Unix epoch], if known.
    pub sim_time: Option<f64>,
    /// Wall time since the launch started.
    pub elapsed: Duration,
    /// `done` and `elapsed` at the first progress message: the rate is taken from there on
    /// (once a second has passed), leaving the start-up of the nodes out.
    pub first: Option<(u64, Duration)>,
}

/// `1:05`, `1:02:03`, `42 s`.
pub fn format_duration(d: Duration) -> String {
    let s = d.as_secs_f64().round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{}:{:02}", s / 60, s % 60),
        _ => format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60),
    }
}

/// The progress line (under 80 columns for a year): simulated time (UTC, to the minute),
/// samples done/total, rate and ETA, e.g.
/// `2014-03-05 12:40Z  12345/52560 samples (23.5 %)  4321 samples/s  ETA 9 s`.
pub fn progress_line(p: &Progress) -> String {
    let sim = match p.sim_time {
        Some(t) => {
            let iso = turbine_core::wind::format_time((t * 1000.0).round() as i64);
            match (iso.get(..10), iso.get(11..16)) {
                (Some(day), Some(hm)) if iso.as_bytes().get(10) == Some(&b'T') => {
                    format!("{day} {hm}Z")
                }
                _ => iso,
            }
        }
        None => "–".into(),
    };
    let pct = if p.total > 0 {
        100.0 * p.done as f64 / p.total as f64
    } else {
        0.0
    };
    let secs = p.elapsed.as_secs_f64();
    // The ETA waits for a rate measured past the start-up (when `first` is known).
    let (rate, rate_known) = match p.first {
        Some((done0, t0)) if p.elapsed >= t0 + Duration::from_secs(1) && p.done >= done0 => (
            (p.done - done0) as f64 / (p.elapsed - t0).as_secs_f64(),
            true,
        ),
        first if secs > 0.0 => (p.done as f64 / secs, first.is_none()),
        _ => (0.0, false),
    };
    let eta = if p.total > 0 && p.done >= p.total {
        format!("done in {}", format_duration(p.elapsed))
    } else if rate > 0.0 && rate_known {
        let left = (p.total.saturating_sub(p.done)) as f64 / rate;
        format!(
            "ETA {}",
            format_duration(Duration::from_secs_f64(left.min(1e9)))
        )
    } else {
        "ETA ?".into()
    };
    format!(
        "{sim}  {}/{} samples ({pct:.1} %)  {rate:.0} samples/s  {eta}",
        p.done, p.total
    )
}

/// What the progress watcher reports.
#[derive(Clone, Debug, PartialEq)]
pub enum ProgressEvent {
    /// Following this topic.
    Following(String),
    /// A `StudyProgress` message.
    Update {
        /// Samples done.
        done: u64,
        /// Samples in all.
        total: u64,
        /// Its stamp \[s\], none on the completion message (which has no sample time).
        sim_time: Option<f64>,
        /// The study is complete.
        complete: bool,
    },
    /// The watcher gave up (it cannot join the domain).
    Failed(String),
}

/// Starts a thread with one more DDS participant (a hidden tool node) that waits for a
/// publisher of `turbine_msgs/msg/StudyProgress` (`/study_progress` preferred; any namespace),
/// follows it and hands every message to `sink`, until the study is complete. `security`: the
/// participant's DDS Security settings (the launcher's own, or those of its `keystore:=`).
pub fn watch_study_progress(
    security: SecurityEnv,
    mut sink: impl FnMut(ProgressEvent) + Send + 'static,
) {
    std::thread::spawn(move || {
        let result = (|| -> Result<()> {
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            runtime.block_on(async {
                let mut tool = ToolNode::start_secured("_turbine_launch", &security)?;
                let wanted = msg::StudyProgress::full_name();
                let info = loop {
                    let mut found: Vec<TopicInfo> = tool
                        .topics()
                        .into_iter()
                        .filter(|t| t.publisher_types().contains(&wanted))
                        .collect();
                    found.sort_by_key(|t| (t.name != "/study_progress", t.name.clone()));
                    if let Some(t) = found.into_iter().next() {
                        break t;
                    }
                    tokio::time::sleep(Duration::from_millis(200)).await;
                };
                sink(ProgressEvent::Following(info.name.clone()));
                let qos = ToolNode::subscription_qos(info.subscription_qos(), 16);
                let sub = tool.subscribe::<msg::StudyProgress>(&info.name, &wanted, &qos)?;
                let mut stream = Box::pin(sub.async_stream());
                while let Some(m) = stream.next().await {
                    let Ok((p, _)) = m else { continue };
                    let stamp = p.header.stamp.as_secs_f64();
                    sink(ProgressEvent::Update {
                        done: p.samples_done,
                        total: p.samples_total,
                        sim_time: (!p.complete && stamp != 0.0).then_some(stamp),
                        complete: p.complete,
                    });
                    if p.complete {
                        break;
                    }
                }
                Ok(())
            })
        })();
        if let Err(e) = result {
            sink(ProgressEvent::Failed(format!("{e:#}")));
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_line_shows_time_samples_rate_and_eta() {
        let p = Progress {
            done: 13140,
            total: 52560,
            sim_time: Some(1388534400.0 + 91.25 * 86400.0),
            elapsed: Duration::from_secs(3),
            first: None,
        };
        assert_eq!(
            progress_line(&p),
            "2014-04-02 06:00Z  13140/52560 samples (25.0 %)  4380 samples/s  ETA 9 s"
        );
        let start = Progress {
            done: 0,
            total: 0,
            sim_time: None,
            elapsed: Duration::ZERO,
            first: None,
        };
        assert_eq!(
            progress_line(&start),
            "–  0/0 samples (0.0 %)  0 samples/s  ETA ?"
        );
        let end = Progress {
            done: 52560,
            total: 52560,
            sim_time: None,
            elapsed: Duration::from_secs_f64(11.7),
            first: Some((8, Duration::from_secs_f64(1.7))),
        };
        assert!(progress_line(&end).ends_with("samples/s  done in 12 s"));
        let slow = Progress {
            done: 10,
            total: 52560,
            sim_time: None,
            elapsed: Duration::from_secs(10),
            first: None,
        };
        assert!(progress_line(&slow).ends_with("ETA 14:35:50"));
        // From the first message on: 8 samples at 2 s, 4008 at 4 s → 2000 samples/s.
        let steady = Progress {
            done: 4008,
            total: 52560,
            sim_time: None,
            elapsed: Duration::from_secs(4),
            first: Some((8, Duration::from_secs(2))),
        };
        assert!(
            progress_line(&steady).ends_with("(7.6 %)  2000 samples/s  ETA 24 s"),
            "{}",
            progress_line(&steady)
        );
        // Under a second after the first message: the overall average.
        let early = Progress {
            first: Some((8, Duration::from_secs_f64(3.5))),
            ..steady
        };
        assert!(progress_line(&early).ends_with("  1002 samples/s  ETA ?"));
        assert_eq!(format_duration(Duration::from_secs(65)), "1:05");
    }
}
