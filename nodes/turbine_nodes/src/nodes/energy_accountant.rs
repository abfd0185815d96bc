//! `energy_accountant`: books every turbine's energy per sample, exactly once, by regime;
//! publishes running totals and the flow-control progress; at the end writes the report (the
//! `turbine study` JSON format) and prints Table II.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use crate::watch::{self, BookingWatch, HEARTBEAT};
use crate::{
    RECORDER_SILENCE, StudyParams, WindParams, energy_qos, outlive_recorder, reader_qos,
    recorder_acks, topics,
};
use anyhow::{Context as _, Result, anyhow, bail};
use futures::StreamExt;
use turbine_bag::recorded::{monitor_summary, record_of, truth_of};
use turbine_core::monitor::MonitorParams;
use turbine_core::parameter_struct;
use turbine_core::study::Method;
use turbine_core::study::books::{MonitorBooks, SampleTruth, TurbineBooks, study_of_books};
use turbine_core::study::closed_loop::{
    Extensions, attach, ideal_reference, run_extended_study, wind_model_name,
};
use turbine_core::study::graph::SampleSummary;
use turbine_core::study::report::{Execution, Report, ScenarioInfo, UndecodableInput};
use turbine_core::{Turbine, TurbineParams};
use turbine_interfaces::{
    DiagnosticArray, EnergyReport, Header, MonitorSample, SampleEnergy, StudyProgress,
};
use turbine_ros::inbound::{UNDECODABLE_TOPIC, counts_of, undecodable_qos};
use turbine_ros::merge::Merged;
use turbine_ros::node::{NodeHost, latched_qos};

parameter_struct! {
    /// Accounting settings.
    pub struct AccountantParams {
        /// Namespaces of the turbines to account (`/gamma_0_9`, …); empty: the one turbine in
        /// this node's own namespace.
        turbines: Vec<String> = Vec::new(),
        /// A fleet instead (fleet.launch.yaml): its γ, comma-separated in brackets
        /// (`[1.0,0.99]`); its turbines are `/turbine_0`, `/turbine_1`, … in that order.
        fleet: String = String::new(),
        /// Where to write the JSON report when the study is complete; empty: nowhere.
        report: String = String::new(),
        /// Publish each turbine's running energy every this many samples.
        energy_every: i64 = 144,
        /// Publish the flow-control progress every this many samples (keep it at most half the
        /// replay's window, so the replay never waits for a whole window).
        progress_every: i64 = 8,
        /// In lockstep: fail, naming the turbines behind, when the first sample has not been
        /// booked after this many seconds (a node that never started, a writer discovery never
        /// matched); 0: wait forever. Once samples are booked, the study's `peer_timeout` plus
        /// twice the longest recent gap between bookings applies, capped at this. Paced runs
        /// wait for the clock and are not watched.
        stall_timeout: f64 = 120.0,
    }
}

/// One turbine's books and where its running total goes.
struct Books {
    books: TurbineBooks,
    energy_pub: turbine_ros::intra_process::Outbound<EnergyReport>,
    /// The torque monitor's books (with `monitor`): its summaries against the plant's truth.
    monitor: MonitorBooks,
    /// Sample energies waiting for the monitor's summary of the same sample.
    truths: VecDeque<SampleTruth>,
    summaries: VecDeque<SampleSummary>,
    monitored: u64,
}

impl Books {
    /// Samples booked completely: the energy, and with a monitor its summary too.
    fn done(&self, monitor: bool) -> u64 {
        let energy = self.books.ledger().samples();
        if monitor {
            energy.min(self.monitored)
        } else {
            energy
        }
    }

    /// Books the summaries whose sample energy is in (both come in sample order).
    fn match_monitor(&mut self) -> Result<()> {
        while let (Some(t), Some(s)) = (self.truths.front(), self.summaries.front()) {
            if t.sequence != s.sequence {
                bail!(
                    "turbine {}: monitor sample {} arrived where {} was expected",
                    self.books.name(),
                    s.sequence,
                    t.sequence
                );
            }
            self.monitor.record(t, s);
            self.monitored += 1;
            self.truths.pop_front();
            self.summaries.pop_front();
        }
        Ok(())
    }
}

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let started = Instant::now();
    let (mut params, mut study, mut wind, mut settings, mut monitor_params) = (
        TurbineParams::default(),
        StudyParams::default(),
        WindParams::default(),
        AccountantParams::default(),
        MonitorParams::default(),
    );
    let mut node = host.start(
        "energy_accountant",
        args,
        &mut [
            &mut params,
            &mut study,
            &mut wind,
            &mut settings,
            &mut monitor_params,
        ],
    )?;
    study.validate()?;
    monitor_params.validate()?;
    let method = study.method()?;
    if settings.energy_every < 1 {
        bail!(
            "parameter `energy_every` must be >= 1, got {}",
            settings.energy_every
        );
    }
    if !(settings.stall_timeout >= 0.0) || !settings.stall_timeout.is_finite() {
        bail!(
            "parameter `stall_timeout` must be a finite number of seconds >= 0, got {}",
            settings.stall_timeout
        );
    }
    if settings.progress_every < 1 {
        bail!(
            "parameter `progress_every` must be >= 1, got {}",
            settings.progress_every
        );
    }
    let progress_every = settings.progress_every as u64;
    let turbine = Turbine::new(params)?;
    let series = wind.read()?;
    let (turbulence_intensity, turbulence_seed) = wind.turbulence()?;
    let scenario = study.scenario()?;
    // The whole check (times inside the data): the plants cannot make it.
    scenario.validate_for(&series, &turbine, &[])?;
    let ext = Extensions {
        scenario,
        monitor: study.monitor.then(|| monitor_params.clone()),
        compensate: study.compensate,
        turbulence_intensity,
        turbulence_seed,
    };
    let total = series.len() as u64;
    let names: Vec<String> = match (
        settings.fleet.trim().is_empty(),
        settings.turbines.is_empty(),
    ) {
        (false, false) => bail!("parameters `fleet` and `turbines` exclude each other: give one"),
        (false, true) => turbine_core::study::farm::fleet_namespaces(&settings.fleet)
            .map_err(|e| anyhow!("parameter `fleet`: {e}"))?,
        (true, true) => vec![String::new()],
        (true, false) => settings.turbines.clone(),
    };
    let mut subs = Vec::new();
    let mut monitor_subs = Vec::new();
    let mut books = Vec::new();
    for ns in &names {
        subs.push(node.subscription::<SampleEnergy>(
            &topics::of_turbine(ns, topics::SAMPLE_ENERGY),
            &reader_qos(energy_qos()),
        )?);
        if study.monitor {
            monitor_subs.push(node.subscription::<MonitorSample>(
                &topics::of_turbine(ns, topics::MONITOR_SAMPLE),
                &reader_qos(energy_qos()),
            )?);
        }
        let name = if ns.is_empty() {
            node.identity().namespace.clone()
        } else {
            ns.clone()
        };
        books.push(Books {
            books: TurbineBooks::new(&name, method),
            energy_pub: node.publisher::<EnergyReport>(
                &topics::of_turbine(ns, topics::ENERGY),
                &turbine_ros::node::data_qos(10),
            )?,
            // The γ̂ series of the report's figure: allocated once, not grown by doubling.
            monitor: if study.monitor {
                MonitorBooks::with_capacity(series.len())
            } else {
                MonitorBooks::default()
            },
            truths: VecDeque::new(),
            summaries: VecDeque::new(),
            monitored: 0,
        });
    }
    let progress_pub = node.publisher::<StudyProgress>(topics::STUDY_PROGRESS, &latched_qos())?;
    let mut recorder = (!study.record.is_empty())
        .then(|| recorder_acks(&mut node))
        .transpose()?;
    node.info(&format!(
        "accounting {} turbine(s) over {} samples of {}",
        names.len(),
        total,
        series.path
    ));
    let tariff = turbine.params().tariff_eur_per_kwh;
    let publish_energy = |b: &Books, t: f64| {
        let ledger = b.books.ledger();
        let _ = b.energy_pub.publish(EnergyReport {
            header: Header::at(t),
            turbine: b.books.name().to_string(),
            gamma: b.books.gamma().unwrap_or(f64::NAN),
            samples_accounted: ledger.samples(),
            samples_total: total,
            energy_by_regime: ledger.by_regime_wh(),
            energy: ledger.total_wh(),
            earnings: ledger.total_wh() / 1000.0 * tariff,
        });
    };

    /// What arrives: a sample's energy or the monitor's summary of it, of turbine `i`; or a
    /// node's count of undecodable samples (no turbine).
    enum Arrival {
        Energy(SampleEnergy),
        Monitor(MonitorSample),
        Undecodable(DiagnosticArray),
    }
    const NO_TURBINE: usize = usize::MAX;
    let undecodable_sub =
        node.subscription::<DiagnosticArray>(UNDECODABLE_TOPIC, &undecodable_qos())?;
    let undecodable_stream = undecodable_sub
        .async_stream()
        .map(|m| (NO_TURBINE, m.map(|(m, _)| Arrival::Undecodable(m))))
        .boxed();
    // node -> topic -> samples dropped (each node publishes its running totals).
    let mut undecodable: BTreeMap<String, BTreeMap<String, u64>> = BTreeMap::new();
    let energy_streams = subs.iter().enumerate().map(|(i, s)| {
        s.async_stream()
            .map(move |m| (i, m.map(|(m, _)| Arrival::Energy(m))))
            .boxed()
    });
    let monitor_streams = monitor_subs.iter().enumerate().map(|(i, s)| {
        s.async_stream()
            .map(move |m| (i, m.map(|(m, _)| Arrival::Monitor(m))))
            .boxed()
    });
    let mut streams: Merged<_> = energy_streams
        .chain(monitor_streams)
        .chain(std::iter::once(undecodable_stream))
        .collect();
    let mut done = 0u64;
    let mut header = Header::default();
    // Paced runs wait for the clock: only lockstep is watched for bookings.
    let lockstep = |s: f64| if study.paced() { 0.0 } else { s };
    // A recorder may hold the plants for up to RECORDER_SILENCE before they give up on it.
    let recorder_hold = if study.record.is_empty() || study.peer_timeout == 0.0 {
        0.0
    } else {
        RECORDER_SILENCE.as_secs_f64()
    };
    let mut watch = BookingWatch::new(
        lockstep(settings.stall_timeout),
        lockstep(study.peer_timeout + recorder_hold),
        tokio::time::Instant::now(),
    );
    let mut heartbeat = tokio::time::interval(HEARTBEAT);
    heartbeat.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let progress = |header: &Header, done: u64, failure: String| StudyProgress {
        header: header.clone(),
        samples_done: done,
        samples_total: total,
        complete: false,
        failure,
    };
    let booked: Result<()> = async {
        while done < total {
            let next = tokio::select! {
                n = streams.next() => n,
                _ = watch::until(watch.deadline()) => {
                    bail!("{}", stalled(&books, done, total, study.monitor, &watch));
                }
                _ = heartbeat.tick() => {
                    // The study is alive: every node's `peer_timeout` counts from this.
                    progress_pub
                        .publish(progress(&header, done, String::new()))
                        .map_err(|e| anyhow!("publishing progress: {e:?}"))?;
                    continue;
                }
            };
            let (i, m) = next.context("energy streams ended")?;
            let m = m.map_err(|e| match books.get(i) {
                Some(b) => anyhow!(
                    "sample energy or monitor sample of {}: {e:?}",
                    b.books.name()
                ),
                None => anyhow!("{UNDECODABLE_TOPIC}: {e:?}"),
            })?;
            let b = match m {
                Arrival::Undecodable(a) => {
                    for (from, counts) in a.status.iter().filter_map(counts_of) {
                        let known = undecodable.entry(from).or_default();
                        for (topic, n) in counts {
                            let c = known.entry(topic).or_default();
                            *c = (*c).max(n);
                        }
                    }
                    continue;
                }
                Arrival::Energy(se) => {
                    let b = &mut books[i];
                    b.books.record(&record_of(&se))?;
                    if study.monitor {
                        b.truths.push_back(truth_of(&se));
                    }
                    let n = b.books.ledger().samples();
                    if n % settings.energy_every as u64 == 0 || n == total {
                        publish_energy(b, se.header.stamp.as_secs_f64());
                    }
                    header = se.header;
                    b
                }
                Arrival::Monitor(ms) => {
                    let b = &mut books[i];
                    b.summaries.push_back(monitor_summary(&ms));
                    b
                }
            };
            b.match_monitor()?;
            let now_done = books
                .iter()
                .map(|b| b.done(study.monitor))
                .min()
                .unwrap_or(0);
            if now_done > done {
                watch.booked(tokio::time::Instant::now());
                let crossed = now_done / progress_every > done / progress_every;
                done = now_done;
                if crossed || done == total {
                    progress_pub
                        .publish(progress(&header, done, String::new()))
                        .map_err(|e| anyhow!("publishing progress: {e:?}"))?;
                    heartbeat.reset();
                }
            }
        }
        Ok(())
    }
    .await;
    if let Err(e) = &booked {
        // The accountant's last word: every node of the study, on any host, stops with it
        // (and its own launcher may stop this process before it returns: say it first).
        node.error(&format!("{e:#}"));
        let _ = progress_pub.publish(progress(&header, done, format!("{e:#}")));
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    booked?;

    // Every sample of every turbine is booked once: the report.
    let all: Vec<TurbineBooks> = books.iter().map(|b| b.books.clone()).collect();
    let (mut run, mut source) = study_of_books(&turbine, &series, method, &all)?;
    if !ext.scenario.is_static() || ext.turbulence_intensity > 0.0 {
        // The losses are against ideal control: γ = 1 without faults, in the same wind.
        run.reference = ideal_reference(&turbine, &series, method, &ext)?;
        source = turbine_core::study::books::ReferenceSource::InProcess;
    }
    // Moved, not copied: the series are the accountant's largest memory.
    let monitors: Vec<_> = books
        .iter_mut()
        .map(|b| {
            study
                .monitor
                .then(|| std::mem::take(&mut b.monitor).into_result())
        })
        .collect();
    let mut report = if ext.compensate {
        // The graph's turbines compensated; what they would have delivered without it comes
        // from the same objects in-process.
        let gammas: Vec<f64> = run.runs.iter().map(|r| r.operating_point.gamma).collect();
        let plain = Extensions {
            compensate: false,
            ..ext.clone()
        };
        let uncompensated = run_extended_study(&turbine, &series, &gammas, method, &plain)?;
        let mut report = Report::new(&turbine, &series, &uncompensated.study);
        let compensated = run
            .runs
            .iter()
            .cloned()
            .zip(monitors.iter().cloned())
            .collect();
        attach(
            &mut report,
            &turbine,
            &uncompensated.study,
            &uncompensated.monitors,
            Some(compensated),
        );
        source = turbine_core::study::books::ReferenceSource::InProcess;
        report
    } else {
        let mut report = Report::new(&turbine, &series, &run);
        attach(&mut report, &turbine, &run, &monitors, None);
        report
    };
    if study.monitor || !study.faults.is_empty() || ext.turbulence_intensity > 0.0 {
        report.scenario = Some(ScenarioInfo {
            faults: (!study.faults.is_empty()).then(|| study.faults.clone()),
            seed: ext.scenario.seed,
            compensate: ext.compensate,
            wind_model: wind_model_name(ext.turbulence_intensity).to_string(),
            turbulence_intensity: ext.turbulence_intensity,
            turbulence_seed: ext.turbulence_seed,
        });
    }
    report.execution = Some(Execution {
        transport: "dds".into(),
        mode: if study.paced() { "paced" } else { "lockstep" }.into(),
        speedup: study.speedup,
        turbines: all.iter().map(|b| b.name().to_string()).collect(),
        reference: source.as_str().into(),
        wall_s: started.elapsed().as_secs_f64(),
        time_coverage: if study.paced() && method == Method::Dynamic {
            let integrated: f64 = all
                .iter()
                .map(|b| b.stats().control_steps as f64 * turbine.params().control_period)
                .sum();
            let nominal = books.len() as f64 * series.valid() as f64 * series.step_s;
            (integrated / nominal).min(1.0)
        } else {
            1.0
        },
        undecodable: {
            // Our own drops, and those the other nodes reported.
            let own = node.identity().fully_qualified();
            let known = undecodable.entry(own).or_default();
            for (topic, n) in node.undecodable() {
                known.insert(topic, n);
            }
            undecodable
                .iter()
                .flat_map(|(node, topics)| {
                    topics
                        .iter()
                        .map(move |(topic, &samples)| UndecodableInput {
                            node: node.clone(),
                            topic: topic.clone(),
                            samples,
                        })
                })
                .collect()
        },
    });
    if !settings.report.is_empty() {
        let text = serde_json::to_string_pretty(&report)? + "\n";
        std::fs::write(&settings.report, text)
            .with_context(|| format!("cannot write the report to {}", settings.report))?;
        node.info(&format!("report written to {}", settings.report));
    }
    print!("{}", report.table());
    progress_pub
        .publish(StudyProgress {
            header: Header::default(),
            samples_done: total,
            samples_total: total,
            complete: true,
            failure: String::new(),
        })
        .map_err(|e| anyhow!("publishing completion: {e:?}"))?;
    // Let the latched completion reach every node before this participant goes away, and the
    // recorder get all it is still missing.
    let linger = tokio::time::sleep(Duration::from_millis(1500));
    match recorder.as_mut() {
        Some(acks) => {
            let (_, outlived) = tokio::join!(linger, outlive_recorder(acks, &node));
            outlived?;
        }
        None => linger.await,
    }
    Ok(())
}

/// What a lockstep study that stopped moving waits for: at start-up the turbines furthest
/// behind; once it runs, the turbines behind the furthest one (their data stopped while another
/// turbine's went on to the replay's window), or all of them (the wind stopped).
fn stalled(books: &[Books], done: u64, total: u64, monitor: bool, watch: &BookingWatch) -> String {
    let furthest = books.iter().map(|b| b.done(monitor)).max().unwrap_or(0);
    let waiting_for = |b: &Books| {
        let booked = b.done(monitor);
        let energy = b.books.ledger().samples();
        if monitor && energy > booked {
            format!(
                "{} (the torque monitor's summary of sample {booked})",
                b.books.name()
            )
        } else {
            format!("{} (sample_energy of sample {energy})", b.books.name())
        }
    };
    let named = |keep: &dyn Fn(&Books) -> bool| -> String {
        let names: Vec<String> = books.iter().filter(|b| keep(b)).map(waiting_for).collect();
        names.join(", ")
    };
    let allowed = watch.allowed().as_secs_f64();
    if !watch.running() {
        return format!(
            "no sample booked for {allowed:.0} s in lockstep ({done} of {total} done; parameter \
             `stall_timeout`): waiting for {} — is its node running, and has discovery matched \
             its writer (`turbine topics`, `turbine nodes`)?",
            named(&|b| b.done(monitor) == done)
        );
    }
    let pace = format!(
        "no sample booked for {allowed:.1} s in lockstep ({done} of {total} done; parameter \
         `peer_timeout` plus twice the study's recent pace, at most `stall_timeout`)"
    );
    if furthest > done {
        format!(
            "{pace}: lost {} — its node, its host or the link to it is gone (the others went on \
             to sample {furthest})",
            named(&|b| b.done(monitor) < furthest)
        )
    } else {
        format!(
            "{pace}: every turbine stopped at sample {done} ({}) — the wind replay, its host or \
             the link to it is gone, or every turbine's",
            named(&|_| true)
        )
    }
}
