//! `energy_accountant`: books every turbine's energy per sample, exactly once, by regime;
//! publishes running totals and the flow-control progress; at the end writes the report (the
//! `turbine study` JSON format) and prints Table II.

use std::time::{Duration, Instant};

use crate::{StudyParams, WindParams, energy_qos, outlive_recorder, recorder_acks, topics};
use anyhow::{Context as _, Result, anyhow, bail};
use futures::StreamExt;
use futures::stream::select_all;
use turbine_bag::recorded::record_of;
use turbine_core::parameter_struct;
use turbine_core::study::Method;
use turbine_core::study::books::{TurbineBooks, study_of_books};
use turbine_core::study::report::{Execution, Report};
use turbine_core::{Turbine, TurbineParams};
use turbine_interfaces::{EnergyReport, Header, SampleEnergy, StudyProgress};
use turbine_ros::node::{NodeHost, latched_qos};

parameter_struct! {
    /// Accounting settings.
    pub struct AccountantParams {
        /// Namespaces of the turbines to account (`/gamma_0_9`, …); empty: the one turbine in
        /// this node's own namespace.
        turbines: Vec<String> = Vec::new(),
        /// Where to write the JSON report when the study is complete; empty: nowhere.
        report: String = String::new(),
        /// Publish each turbine's running energy every this many samples.
        energy_every: i64 = 144,
        /// Publish the flow-control progress every this many samples (keep it at most half the
        /// replay's window, so the replay never waits for a whole window).
        progress_every: i64 = 8,
    }
}

/// One turbine's books and where its running total goes.
struct Books {
    books: TurbineBooks,
    energy_pub: ros2_client::dds::Publisher<EnergyReport>,
}

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let started = Instant::now();
    let (mut params, mut study, mut wind, mut settings) = (
        TurbineParams::default(),
        StudyParams::default(),
        WindParams::default(),
        AccountantParams::default(),
    );
    let mut node = host.start(
        "energy_accountant",
        args,
        &mut [&mut params, &mut study, &mut wind, &mut settings],
    )?;
    study.validate()?;
    let method = study.method()?;
    if settings.energy_every < 1 {
        bail!(
            "parameter `energy_every` must be >= 1, got {}",
            settings.energy_every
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
    let total = series.len() as u64;
    let names: Vec<String> = if settings.turbines.is_empty() {
        vec![String::new()]
    } else {
        settings.turbines.clone()
    };
    let mut subs = Vec::new();
    let mut books = Vec::new();
    for ns in &names {
        subs.push(node.subscription::<SampleEnergy>(
            &topics::of_turbine(ns, topics::SAMPLE_ENERGY),
            &energy_qos(),
        )?);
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

    let mut streams = select_all(
        subs.iter()
            .enumerate()
            .map(|(i, s)| s.async_stream().map(move |m| (i, m)).boxed()),
    );
    let mut done = 0u64;
    while done < total {
        let (i, m) = streams.next().await.context("energy streams ended")?;
        let (se, _) =
            m.map_err(|e| anyhow!("sample energy of {}: {e:?}", books[i].books.name()))?;
        let b = &mut books[i];
        b.books.record(&record_of(&se))?;
        let n = b.books.ledger().samples();
        if n % settings.energy_every as u64 == 0 || n == total {
            publish_energy(b, se.header.stamp.as_secs_f64());
        }
        let now_done = books
            .iter()
            .map(|b| b.books.ledger().samples())
            .min()
            .unwrap_or(0);
        if now_done > done {
            let crossed = now_done / progress_every > done / progress_every;
            done = now_done;
            if crossed || done == total {
                progress_pub
                    .publish(StudyProgress {
                        header: se.header.clone(),
                        samples_done: done,
                        samples_total: total,
                        complete: false,
                    })
                    .map_err(|e| anyhow!("publishing progress: {e:?}"))?;
            }
        }
    }

    // Every sample of every turbine is booked once: the report.
    let all: Vec<TurbineBooks> = books.iter().map(|b| b.books.clone()).collect();
    let (run, source) = study_of_books(&turbine, &series, method, &all)?;
    let mut report = Report::new(&turbine, &series, &run);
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
