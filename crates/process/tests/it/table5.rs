//! The process-only check: a rigid tool on the nominal path of `paper-experiment`
//! at 5 mm/s, no force control, the resultant force sampled at 100 Hz, against Table 5
//! "without force control" (X: 63.00/18.88/81.13, Y: 64.00/20.95/84.91, Z: 66.50/21.85/91.29 N
//! for mean/SD/peak-to-peak).
//!
//! One pass is one realisation of the rail's random fields (edge error, burrs, hard spots,
//! sensor noise): from seed to seed a segment's mean moves by about 10 %, its SD and
//! peak-to-peak by about 20 % (one relative SD; docs/process.md, "What the calibrated model gives"). So the
//! model is held to Table 5 on the average over `SEEDS` consecutive seeds from the preset's
//! (30: the average's own spread is then about a fifth of one pass's): mean, SD and
//! peak-to-peak within ±15 % in every segment with both laws. And the paper's pass is one the
//! model produces: each of Table 5's nine figures lies between the 10th and the 90th percentile
//! of the seeds' (they sit at the 40th–80th). Every seed's figures are printed (the first is
//! the preset's own, the CLI's `process forces`) and its chamfer checked: the nominal path is
//! programmed to leave the standard's 1 mm leg and does on the average over the seeds, while
//! without force control the path-to-edge error leaves it short in places, and some segments
//! short on their average. One test per law, so that the two run side by side.
use railmill_process::probe::TABLE5_OPEN_LOOP;
use railmill_process::{LawKind, OpenLoopOptions, OpenLoopReport, ProcessConfig, open_loop_seeds};

const SEEDS: u64 = 30;

#[test]
fn open_loop_near_table5_mechanistic() {
    open_loop_near_table5(LawKind::Mechanistic);
}

#[test]
fn open_loop_near_table5_empirical() {
    open_loop_near_table5(LawKind::Empirical);
}

fn open_loop_near_table5(law: LawKind) {
    let cfg = ProcessConfig::preset("paper-experiment").unwrap();
    let rel = |x: f64, p: f64| x / p - 1.0;
    let mut bad = Vec::new();
    {
        let (mut chamfer_min, mut chamfer_sum, mut chamfer_n) = (f64::INFINITY, 0.0, 0.0);
        let (mut short_on_average, mut lowest_mean) = (0usize, f64::INFINITY);
        let each = |seed: u64, r: &OpenLoopReport| {
            assert_eq!(r.segments.len(), 3);
            for (seg, (name, mean, sd, p2p)) in r.segments.iter().zip(TABLE5_OPEN_LOOP) {
                println!(
                    "{law} {name}, seed {seed}: mean {:.2} (paper {mean}) sd {:.2} (paper {sd}) p2p {:.2} (paper {p2p}), samples {}; chamfer min {:.2} mm, mean {:.2} mm",
                    seg.mean_n,
                    seg.sd_n,
                    seg.p2p_n,
                    seg.samples,
                    seg.chamfer_min_mm,
                    seg.chamfer_mean_mm
                );
                assert_eq!(seg.name, name);
                assert!(
                    seg.samples >= 5990,
                    "100 Hz over the 60 s of a 300 mm segment"
                );
                // the chamfer the uncontrolled cut leaves: a segment whose edge lies low for
                // much of its length falls short of the standard on its average
                if seg.chamfer_mean_mm < 1.0 {
                    short_on_average += 1;
                }
                lowest_mean = lowest_mean.min(seg.chamfer_mean_mm);
                chamfer_min = chamfer_min.min(seg.chamfer_min_mm);
                chamfer_sum += seg.chamfer_mean_mm;
                chamfer_n += 1.0;
            }
        };
        let spread = open_loop_seeds(&cfg, &OpenLoopOptions::new(law), SEEDS, each).unwrap();
        let chamfer_mean = chamfer_sum / chamfer_n;
        println!(
            "{law}: chamfer leg over the seeds: mean {chamfer_mean:.2} mm, shortest {chamfer_min:.2} mm; \
             {short_on_average} of {chamfer_n} segment passes short on their average (lowest {lowest_mean:.2} mm)"
        );
        assert!(chamfer_mean >= 1.0, "{law}: mean chamfer {chamfer_mean}");
        assert!(chamfer_min < 1.0 && chamfer_min > 0.2, "{chamfer_min}");
        assert!(
            short_on_average >= 1 && (short_on_average as f64) < 0.5 * chamfer_n,
            "{law}: {short_on_average} of {chamfer_n} short on average"
        );
        for (s, (name, mean, sd, p2p)) in spread.iter().zip(TABLE5_OPEN_LOOP) {
            assert_eq!(s.name, name);
            assert_eq!(s.seeds, SEEDS as usize);
            let line = format!(
                "{law} {name}, {SEEDS} seeds: mean {:.2} ({:+.1} %) sd {:.2} ({:+.1} %) p2p {:.2} ({:+.1} %); p2p over the seeds {:.1}…{:.1}",
                s.mean_n,
                100.0 * rel(s.mean_n, mean),
                s.sd_n,
                100.0 * rel(s.sd_n, sd),
                s.p2p_n,
                100.0 * rel(s.p2p_n, p2p),
                s.min_n[2],
                s.max_n[2]
            );
            println!("{line}");
            for (j, (fig, paper)) in [("mean", mean), ("sd", sd), ("p2p", p2p)]
                .into_iter()
                .enumerate()
            {
                let (lo, hi) = (s.min_n[j], s.max_n[j]);
                println!(
                    "  {fig}: seeds {lo:.1} · p10–p90 {:.1}–{:.1} · {hi:.1}, paper {paper}",
                    s.p10_n[j], s.p90_n[j]
                );
                assert!(lo <= s.p10_n[j] && s.p10_n[j] <= s.p50_n[j]);
                assert!(s.p50_n[j] <= s.p90_n[j] && s.p90_n[j] <= hi);
                if !(s.p10_n[j]..=s.p90_n[j]).contains(&paper) {
                    bad.push(format!(
                        "{law} {name} {fig}: paper {paper} outside the seeds' 10th–90th percentiles {:.1}…{:.1}",
                        s.p10_n[j], s.p90_n[j]
                    ));
                }
            }
            if rel(s.mean_n, mean).abs() > 0.15
                || rel(s.sd_n, sd).abs() > 0.15
                || rel(s.p2p_n, p2p).abs() > 0.15
            {
                bad.push(line);
            }
        }
    }
    assert!(bad.is_empty(), "Table 5 not met: {bad:#?}");
}
