//! A recorded study read back from a bag: the wind samples and every turbine's per-sample energy,
//! booked with the same core objects as the live energy accountant
//! ([`turbine_core::study::books::TurbineBooks`]), so the recomputed Table II equals the live report.

use std::collections::BTreeMap;
use std::io::Write;

use turbine_core::model::regime::Regime;
use turbine_core::monitor::{Alarm, AlarmLevel, Estimate};
use turbine_core::params::file::ParamsFile;
use turbine_core::study::Method;
use turbine_core::study::books::{
    MonitorBooks, MonitorResult, SampleRecord, SampleTruth, TurbineBooks, study_of_books,
};
use turbine_core::study::closed_loop::attach;
use turbine_core::study::graph::SampleSummary;
use turbine_core::study::report::{Execution, Report};
use turbine_core::wind::{Sample, Series, format_time};
use turbine_core::{Turbine, TurbineParams};
use turbine_interfaces::cdr::from_cdr;
use turbine_interfaces::{MonitorSample, RosMessage, SampleEnergy, WindSample};

use crate::{Bag, BagError};

/// Name of the MCAP metadata record holding the custom data.
pub const CUSTOM_RECORD: &str = "turbine_gamma";

/// Keys of the custom data our recorder stores with a bag (in `metadata.yaml`'s `custom_data` and
/// in the MCAP metadata record `turbine_gamma`).
pub mod custom_keys {
    /// The model parameters as a ROS 2 parameters file.
    pub const PARAMETERS: &str = "turbine_gamma.parameters";
    /// `steady-state` or `dynamic`.
    pub const METHOD: &str = "turbine_gamma.method";
    /// The study's speed-up (0: lockstep).
    pub const SPEEDUP: &str = "turbine_gamma.speedup";
    /// The replayed wind file.
    pub const WIND_FILE: &str = "turbine_gamma.wind_file";
    /// How the recording ended: [`ENDED_COMPLETE`](super::ENDED_COMPLETE), or what interrupted
    /// it (`interrupted by SIGINT`, `cut off …` for a bag rebuilt by `turbine bag reindex`).
    pub const ENDED: &str = "turbine_gamma.recording_ended";
}

/// The [`custom_keys::ENDED`] value of a recording that ran to its end.
pub const ENDED_COMPLETE: &str = "complete";

/// One turbine's recorded energy messages.
#[derive(Clone, Debug)]
pub struct RecordedTurbine {
    /// Namespace, from the topic (`/gamma_0_9/sample_energy` → `/gamma_0_9`).
    pub name: String,
    /// The topic.
    pub topic: String,
    /// Its messages in the order received.
    pub samples: Vec<SampleEnergy>,
    /// The torque monitor's per-sample summaries (`monitor_sample` in the same namespace), in
    /// the order received; empty when the study ran without a monitor or they were not recorded.
    pub monitor: Vec<MonitorSample>,
}

/// The study a bag recorded.
#[derive(Clone, Debug)]
pub struct RecordedRun {
    /// The bag, as named.
    pub bag: String,
    /// The wind topic.
    pub wind_topic: String,
    /// The replayed wind samples, in order.
    pub wind: Vec<WindSample>,
    /// The turbines, γ = 1 first, then by decreasing γ.
    pub turbines: Vec<RecordedTurbine>,
    /// The method (from the bag's custom data, else inferred from the control step counts).
    pub method: Method,
    /// The model parameters (from the bag's custom data, then any override).
    pub params: TurbineParams,
    /// The replayed wind file, if the bag says.
    pub wind_file: Option<String>,
    /// The study's speed-up, if the bag says.
    pub speedup: Option<f64>,
    /// Wall time the recording spanned \[s\].
    pub recorded_s: f64,
}

/// The field list of the first block of a `ros2msg` schema: (type, name), constants skipped.
fn schema_fields(text: &str) -> Vec<(String, String)> {
    text.lines()
        .take_while(|l| !l.starts_with("===="))
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let ty = it.next()?;
            let name = it.next()?;
            // `pkg/msg/Type` and `pkg/Type` are the same type.
            let ty = match ty.split('/').collect::<Vec<_>>()[..] {
                [pkg, "msg", t] => format!("{pkg}/{t}"),
                _ => ty.to_string(),
            };
            Some((ty, name.to_string()))
        })
        .collect()
}

fn check_schema<M: RosMessage>(bag: &Bag, topic: &str) -> Result<(), BagError> {
    let Some(text) = bag.schema(&M::full_name()) else {
        return Ok(());
    };
    let theirs = schema_fields(text);
    let ours: Vec<(String, String)> = M::fields()
        .into_iter()
        .map(|(n, t)| (t, n.to_string()))
        .collect();
    if theirs != ours {
        let show = |v: &[(String, String)]| {
            v.iter()
                .map(|(t, n)| format!("{t} {n}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(BagError::Schema {
            topic: topic.into(),
            type_name: M::full_name(),
            bag: show(&theirs),
            ours: show(&ours),
        });
    }
    Ok(())
}

impl RecordedRun {
    /// Reads the study from `bag`; `params_override` (a parameters file) is applied over the
    /// parameters the bag recorded (or the defaults, for a bag without them).
    pub fn read(bag: &Bag, params_override: Option<&ParamsFile>) -> Result<RecordedRun, BagError> {
        let path = bag.path().display().to_string();
        // A recording that did not run to its end says so first: what is missing then is the
        // interruption's doing, not a broken recorder.
        let interrupted = bag
            .custom_data(custom_keys::ENDED)
            .filter(|e| *e != ENDED_COMPLETE)
            .map(str::to_string);
        let run_err = |what: String| BagError::Run {
            path: path.clone(),
            what: match &interrupted {
                Some(how) => format!(
                    "the study was interrupted (the recording ended: {how}), so the bag holds an incomplete study: {what}"
                ),
                None => what,
            },
        };
        let wind_type = WindSample::full_name();
        let energy_type = SampleEnergy::full_name();
        let wind_topic = match bag.topics_of_type(&wind_type)[..] {
            [one] => one.name.clone(),
            [] => {
                return Err(run_err(format!(
                    "no {wind_type} topic: not a recorded study"
                )));
            }
            ref many => {
                return Err(run_err(format!(
                    "several {wind_type} topics ({}): one wind replay per study",
                    many.iter()
                        .map(|t| t.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        };
        check_schema::<WindSample>(bag, &wind_topic)?;
        let mut turbines: BTreeMap<String, RecordedTurbine> = BTreeMap::new();
        for t in bag.topics_of_type(&energy_type) {
            check_schema::<SampleEnergy>(bag, &t.name)?;
            let ns = t
                .name
                .rsplit_once('/')
                .map(|(ns, _)| ns)
                .filter(|ns| !ns.is_empty())
                .unwrap_or("/");
            turbines.insert(
                t.name.clone(),
                RecordedTurbine {
                    name: ns.to_string(),
                    topic: t.name.clone(),
                    samples: Vec::new(),
                    monitor: Vec::new(),
                },
            );
        }
        // Each turbine's monitor topic, by name: the energy topic it belongs to.
        let monitor_type = MonitorSample::full_name();
        let mut monitor_of: BTreeMap<String, String> = BTreeMap::new();
        for t in bag.topics_of_type(&monitor_type) {
            let energy = match t.name.rsplit_once('/') {
                Some((ns, _)) => format!("{ns}/sample_energy"),
                None => continue,
            };
            if turbines.contains_key(&energy) {
                check_schema::<MonitorSample>(bag, &t.name)?;
                monitor_of.insert(t.name.clone(), energy);
            }
        }
        if turbines.is_empty() {
            return Err(run_err(format!(
                "no {energy_type} topic: the bag recorded no turbine's energy"
            )));
        }
        let mut wind = Vec::new();
        bag.for_each(|m| {
            let decode_err = |index: usize| {
                let topic = m.topic.to_string();
                move |source| BagError::Decode {
                    topic,
                    index: index as u64,
                    source,
                }
            };
            if m.topic == wind_topic {
                wind.push(
                    from_cdr::<WindSample>(m.data, &wind_type).map_err(decode_err(wind.len()))?,
                );
            } else if let Some(t) = turbines.get_mut(m.topic) {
                let index = t.samples.len();
                t.samples.push(
                    from_cdr::<SampleEnergy>(m.data, &energy_type).map_err(decode_err(index))?,
                );
            } else if let Some(t) = monitor_of.get(m.topic).and_then(|e| turbines.get_mut(e)) {
                let index = t.monitor.len();
                t.monitor.push(
                    from_cdr::<MonitorSample>(m.data, &monitor_type).map_err(decode_err(index))?,
                );
            }
            Ok(())
        })?;
        // The wind replay publishes every row once, in order: anything else is a broken recording.
        let total = wind.first().map(|w| w.total).unwrap_or(0);
        if wind.is_empty() {
            return Err(run_err(format!("no message on {wind_topic}")));
        }
        for (i, w) in wind.iter().enumerate() {
            if w.sequence != i as u64 {
                return Err(run_err(format!(
                    "{wind_topic}: message {i} is wind sample {} (samples lost or repeated in the recording)",
                    w.sequence
                )));
            }
        }
        if wind.len() as u64 != total {
            return Err(run_err(format!(
                "{wind_topic}: {} of {total} wind samples recorded (the recording started late or stopped early)",
                wind.len()
            )));
        }
        let mut params = TurbineParams::default();
        if let Some(text) = bag.custom_data(custom_keys::PARAMETERS) {
            let file = ParamsFile::parse(text, &format!("{path} (recorded parameters)"))
                .map_err(|e| run_err(e.to_string()))?;
            file.apply(&mut params, "/", &[])
                .map_err(|e| run_err(e.to_string()))?;
        }
        if let Some(file) = params_override {
            file.apply(&mut params, "/", &["use_sim_time"])
                .map_err(|e| run_err(e.to_string()))?;
        }
        let method = match bag.custom_data(custom_keys::METHOD) {
            Some(m) => Method::parse(m)
                .ok_or_else(|| run_err(format!("recorded method `{m}` is unknown")))?,
            None if turbines
                .values()
                .any(|t| t.samples.iter().any(|s| s.control_steps > 0)) =>
            {
                Method::Dynamic
            }
            None => Method::SteadyState,
        };
        // The paper's order: γ = 1 first, then decreasing (ties by name).
        let mut turbines: Vec<RecordedTurbine> = turbines.into_values().collect();
        let gamma = |t: &RecordedTurbine| {
            t.samples
                .iter()
                .find(|s| s.valid)
                .map_or(f64::NEG_INFINITY, |s| s.gamma)
        };
        turbines.sort_by(|a, b| gamma(b).total_cmp(&gamma(a)).then(a.name.cmp(&b.name)));
        Ok(RecordedRun {
            bag: path.clone(),
            wind_topic,
            wind,
            turbines,
            method,
            params,
            wind_file: bag.custom_data(custom_keys::WIND_FILE).map(String::from),
            speedup: bag
                .custom_data(custom_keys::SPEEDUP)
                .and_then(|s| s.parse().ok()),
            recorded_s: bag.metadata().duration_ns as f64 * 1e-9,
        })
    }

    /// The wind series as replayed (the measured speed of each sample).
    pub fn series(&self) -> Series {
        let samples = self
            .wind
            .iter()
            .enumerate()
            .map(|(i, w)| Sample {
                time_ms: (w.header.stamp.as_secs_f64() * 1000.0).round() as i64,
                value: w.valid.then_some(w.measured_speed),
                line: i + 1,
                invalid: false,
            })
            .collect();
        let step = self.wind.first().map_or(600.0, |w| w.duration);
        Series::from_samples(
            self.wind_file.as_deref().unwrap_or(&self.wind_topic),
            "header.stamp",
            "measured_speed",
            samples,
            step,
        )
    }

    /// Every turbine's books, as the live accountant kept them.
    pub fn books(&self) -> Result<Vec<TurbineBooks>, BagError> {
        self.turbines
            .iter()
            .map(|t| {
                let mut b = TurbineBooks::new(&t.name, self.method);
                for s in &t.samples {
                    b.record(&record_of(s)).map_err(|e| BagError::Run {
                        path: self.bag.clone(),
                        what: format!("{}: {e}", t.topic),
                    })?;
                }
                Ok(b)
            })
            .collect()
    }

    /// Every turbine's monitor findings, as the live accountant booked them (each sample's
    /// summary against its energy message's truth); `None` without recorded monitor samples.
    pub fn monitors(&self) -> Result<Option<Vec<Option<MonitorResult>>>, BagError> {
        if self.turbines.iter().all(|t| t.monitor.is_empty()) {
            return Ok(None);
        }
        let results = self
            .turbines
            .iter()
            .map(|t| {
                if t.monitor.is_empty() {
                    return Ok(None);
                }
                if t.monitor.len() != t.samples.len() {
                    return Err(BagError::Run {
                        path: self.bag.clone(),
                        what: format!(
                            "{}: {} monitor samples for {} sample energies",
                            t.name,
                            t.monitor.len(),
                            t.samples.len()
                        ),
                    });
                }
                let mut books = MonitorBooks::with_capacity(t.samples.len());
                for (e, m) in t.samples.iter().zip(&t.monitor) {
                    if e.sequence != m.sequence {
                        return Err(BagError::Run {
                            path: self.bag.clone(),
                            what: format!(
                                "{}: monitor sample {} recorded where {} was expected",
                                t.name, m.sequence, e.sequence
                            ),
                        });
                    }
                    books.record(&truth_of(e), &monitor_summary(m));
                }
                Ok(Some(books.into_result()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Some(results))
    }

    /// Table II recomputed from the recording (the `turbine study` JSON report; `execution`
    /// says `transport: bag`), with each turbine's monitor section when the monitor's samples
    /// were recorded.
    pub fn report(&self) -> Result<Report, BagError> {
        let run_err = |what: String| BagError::Run {
            path: self.bag.clone(),
            what,
        };
        let turbine = self.turbine()?;
        let series = self.series();
        let books = self.books()?;
        let (study, source) = study_of_books(&turbine, &series, self.method, &books)
            .map_err(|e| run_err(e.to_string()))?;
        let mut report = Report::new(&turbine, &series, &study);
        let speedup = self.speedup.unwrap_or(0.0);
        report.execution = Some(Execution {
            transport: "bag".into(),
            mode: if speedup > 0.0 { "paced" } else { "lockstep" }.into(),
            speedup,
            turbines: books.iter().map(|b| b.name().to_string()).collect(),
            reference: source.as_str().into(),
            wall_s: self.recorded_s,
            time_coverage: 1.0,
            undecodable: Vec::new(),
        });
        if let Some(monitors) = self.monitors()? {
            attach(&mut report, &turbine, &study, &monitors, None);
        }
        Ok(report)
    }

    /// The turbine model of the recording.
    pub fn turbine(&self) -> Result<Turbine, BagError> {
        Turbine::new(self.params.clone()).map_err(|e| BagError::Run {
            path: self.bag.clone(),
            what: e.to_string(),
        })
    }

    /// Mean electrical power of each turbine per wind sample \[W\] (`None` for a missing sample),
    /// aligned with [`RecordedRun::wind`].
    pub fn mean_power(&self, turbine: &RecordedTurbine) -> Vec<Option<f64>> {
        let mut out = vec![None; self.wind.len()];
        for s in &turbine.samples {
            if let Some(slot) = out.get_mut(s.sequence as usize)
                && s.valid
                && s.duration > 0.0
            {
                *slot = Some(s.energy / s.duration);
            }
        }
        out
    }

    /// The time series as CSV for pandas & co.: one row per (sample, turbine), tidy format,
    /// with a header line.
    pub fn write_csv<W: Write>(&self, out: W) -> Result<(), csv::Error> {
        let mut w = csv::Writer::from_writer(out);
        w.write_record([
            "time",
            "sequence",
            "turbine",
            "gamma",
            "wind_speed_mps",
            "valid",
            "regime",
            "energy_wh",
            "mean_power_w",
            "control_steps",
        ])?;
        for t in &self.turbines {
            let by_seq: BTreeMap<u64, &SampleEnergy> =
                t.samples.iter().map(|s| (s.sequence, s)).collect();
            for wsample in &self.wind {
                let time =
                    format_time((wsample.header.stamp.as_secs_f64() * 1000.0).round() as i64);
                let s = by_seq.get(&wsample.sequence);
                let regime = s
                    .filter(|s| s.valid)
                    .and_then(|s| record_of(s).regime)
                    .map(|r| r.name().to_string())
                    .unwrap_or_default();
                let num = |v: Option<f64>| v.map(|v| format!("{v}")).unwrap_or_default();
                w.write_record([
                    time,
                    wsample.sequence.to_string(),
                    t.name.clone(),
                    num(s.filter(|s| s.valid).map(|s| s.gamma)),
                    num(wsample.valid.then_some(wsample.measured_speed)),
                    wsample.valid.to_string(),
                    regime,
                    num(s.map(|s| s.energy / 3600.0)),
                    num(s
                        .filter(|s| s.valid && s.duration > 0.0)
                        .map(|s| s.energy / s.duration)),
                    s.map(|s| s.control_steps.to_string()).unwrap_or_default(),
                ])?;
            }
        }
        w.flush()?;
        Ok(())
    }
}

/// What the monitor's books take of a `SampleEnergy` message: the sample's true torque factor
/// (the live energy accountant and the analysis of a bag alike).
pub fn truth_of(s: &SampleEnergy) -> SampleTruth {
    SampleTruth {
        sequence: s.sequence,
        end_time: s.header.stamp.as_secs_f64(),
        valid: s.valid,
        torque_factor: s.torque_factor,
    }
}

/// A `MonitorSample` message as the monitor's books take it (the live accountant and
/// `turbine report` alike).
pub fn monitor_summary(m: &MonitorSample) -> SampleSummary {
    SampleSummary {
        sequence: m.sequence,
        estimate: Estimate {
            gamma_hat: m.gamma_hat,
            gamma_std: m.gamma_std,
            statistic: 0.0,
            level: AlarmLevel::from_code(m.alarm),
            used: m.updates > 0,
        },
        updates: m.updates,
        alarms: m
            .alarm_times
            .iter()
            .zip(&m.alarm_levels)
            .zip(&m.alarm_gamma_hats)
            .map(|((&at, &l), &gamma_hat)| Alarm {
                at,
                level: AlarmLevel::from_code(l),
                gamma_hat,
            })
            .collect(),
    }
}

/// A `SampleEnergy` message as the books take it: the one conversion, used by the live energy
/// accountant and by the analysis of a bag alike.
pub fn record_of(s: &SampleEnergy) -> SampleRecord {
    SampleRecord {
        sequence: s.sequence,
        valid: s.valid,
        regime: turbine_interfaces::regime_index(s.regime).and_then(Regime::from_index),
        energy_j: s.energy,
        gamma: s.gamma,
        control_steps: u64::from(s.control_steps),
        fast_forwarded_s: s.fast_forwarded,
        settled: s.settled,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_fields_ignore_comments_constants_and_deps() {
        let text = "# c\nuint8 A=1\nstd_msgs/msg/Header header # h\nfloat64 x\n\
                    ================================================================================\nMSG: std_msgs/Header\nint32 y\n";
        assert_eq!(
            schema_fields(text),
            [
                ("std_msgs/Header".to_string(), "header".to_string()),
                ("float64".to_string(), "x".to_string())
            ]
        );
    }
}
