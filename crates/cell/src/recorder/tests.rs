//! The recorder's tests: round trips, the ring under load, crash loss, bad files.

use super::*;
use std::fs::File;
use std::io::Read;
use std::time::{Duration, Instant};

fn cols() -> Vec<String> {
    vec!["a".into(), "b".into(), "c".into()]
}

#[test]
fn both_formats_roundtrip_exactly() {
    let dir = std::env::temp_dir().join(format!("railmill-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for fmt in [LogFormat::Bin, LogFormat::Csv, LogFormat::Mcap] {
        let p = dir.join(match fmt {
            LogFormat::Csv => "x.csv",
            LogFormat::Bin => "x.bin",
            LogFormat::Mcap => "x.mcap",
        });
        assert_eq!(LogFormat::from_path(&p), fmt);
        let rows = [
            [0.1 + 0.2, -0.0, f64::MIN_POSITIVE],
            [1e300, 1.0 / 3.0, 123456789.0],
        ];
        {
            let mut r =
                Recorder::create(&p, fmt, 7, "a = 1\n\n[b]\nc = \"x\"\n", &cols(), 10).unwrap();
            for row in &rows {
                r.write(row).unwrap();
            }
            assert!(matches!(r.write(&[1.0]), Err(LogError::RowWidth { .. })));
        }
        let log = Log::read(&p).unwrap();
        assert_eq!(log.joints, 7);
        assert_eq!(log.config_toml, "a = 1\n\n[b]\nc = \"x\"\n");
        assert_eq!(log.columns, cols());
        assert_eq!(log.rows(), 2);
        for (i, row) in rows.iter().enumerate() {
            for (a, b) in row.iter().zip(log.row(i)) {
                assert_eq!(a.to_bits(), b.to_bits(), "{fmt:?}");
            }
        }
    }
}

#[test]
fn a_partial_last_row_is_reported_and_a_partial_inner_row_is_an_error() {
    let dir = std::env::temp_dir().join(format!("railmill-part-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["p.bin", "p.csv"] {
        let p = dir.join(name);
        {
            let fmt = LogFormat::from_path(&p);
            let mut r = Recorder::create(&p, fmt, 7, "", &cols(), 10).unwrap();
            for i in 0..3 {
                r.write(&[i as f64, 1.5, -2.0]).unwrap();
            }
        }
        let whole = Log::read(&p).unwrap();
        assert_eq!((whole.rows(), whole.partial_last_row), (3, false), "{name}");
        // cut the file inside its last row
        let bytes = std::fs::read(&p).unwrap();
        let cut = if name.ends_with(".bin") {
            bytes.len() - 5
        } else {
            bytes.len() - 4
        };
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let part = Log::read(&p).unwrap();
        assert_eq!((part.rows(), part.partial_last_row), (2, true), "{name}");
        assert_eq!(part.row(1), whole.row(1));
    }
    // a short line with lines after it is not a crash's tail: an error naming the line
    let p = dir.join("inner.csv");
    {
        let mut r = Recorder::create(&p, LogFormat::Csv, 7, "", &cols(), 10).unwrap();
        for i in 0..3 {
            r.write(&[i as f64, 1.5, -2.0]).unwrap();
        }
    }
    let text = std::fs::read_to_string(&p).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let n = lines.len();
    let short = lines[n - 2].rsplit_once(',').unwrap().0.to_string();
    let mut broken: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    broken[n - 2] = short;
    std::fs::write(&p, broken.join("\n") + "\n").unwrap();
    let e = Log::read(&p).unwrap_err().to_string();
    assert!(
        e.contains(&format!(
            "line {}: 2 values where the header has 3 columns",
            n - 1
        )),
        "{e}"
    );
    // and a complete last line with too few values is not a cut: an error too
    let mut broken: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    broken[n - 1] = lines[n - 1].rsplit_once(',').unwrap().0.to_string();
    std::fs::write(&p, broken.join("\n") + "\n").unwrap();
    let e = Log::read(&p).unwrap_err().to_string();
    assert!(e.contains(&format!("line {n}: 2 values")), "{e}");
}

/// The child half of the crash test: writes rows, notes how many the recorder
/// accepted, and aborts the process (no destructors, no flush). Does nothing unless the
/// parent test started this binary for it.
#[test]
fn crash_child() {
    let Ok(p) = std::env::var("RAILMILL_CRASH_LOG") else {
        return;
    };
    let p = PathBuf::from(p);
    let fmt = LogFormat::from_path(&p);
    let mut r = Recorder::with_ring(&p, fmt, 1, "", &cols(), 16, 64).unwrap();
    // this test is about the batches: no flush by time
    r.set_flush_interval(Duration::from_secs(3600));
    // paced like a loop (a batch per millisecond), so the writer normally keeps up
    for i in 0..1000 {
        r.write(&[i as f64, 0.0, 1.0]).unwrap();
        if i % 16 == 15 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    std::fs::write(
        p.with_extension("accepted"),
        format!("{} {}", r.rows(), r.dropped()),
    )
    .unwrap();
    std::process::abort();
}

#[test]
fn a_process_crash_loses_at_most_the_ring() {
    let dir = std::env::temp_dir().join(format!("railmill-crash-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["c.bin", "c.csv", "c.mcap"] {
        let p = dir.join(name);
        let st = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "recorder::tests::crash_child", "--nocapture"])
            .env("RAILMILL_CRASH_LOG", &p)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(!st.success(), "the child must crash (abort)");
        let acc = std::fs::read_to_string(p.with_extension("accepted")).unwrap();
        let mut it = acc.split(' ').map(|x| x.parse::<u64>().unwrap());
        let (accepted, dropped) = (it.next().unwrap(), it.next().unwrap());
        assert_eq!(accepted + dropped, 1000);
        let log = Log::read(&p).unwrap();
        let survived = log.rows() as u64;
        // the bound: at most the ring (64 rows) of what was accepted is lost
        assert!(
            survived + 64 >= accepted && survived <= accepted,
            "{name}: {survived} rows survive of {accepted} accepted, bound 64"
        );
        // the writer hands whole batches of 16 to the OS: the unflushed tail was lost
        assert!(
            survived < accepted && survived % 16 == 0,
            "{name}: {survived}"
        );
        let vals: Vec<f64> = (0..log.rows()).map(|i| log.row(i)[0]).collect();
        assert!(
            vals.windows(2).all(|w| w[1] > w[0]),
            "{name}: rows in order"
        );
        if dropped == 0 {
            assert!(vals.iter().enumerate().all(|(i, v)| *v == i as f64));
        }
    }
}

/// Rows that do not fill a batch are written once the flush interval has passed, with no
/// flush and no close: a crash then loses at most about one interval of rows.
#[test]
fn rows_short_of_a_batch_are_written_after_the_flush_interval() {
    let p = std::env::temp_dir().join(format!("railmill-timed-{}.bin", std::process::id()));
    let mut r = Recorder::with_ring(&p, LogFormat::Bin, 1, "", &cols(), 1000, 4000).unwrap();
    assert_eq!(r.flush_interval(), DEFAULT_FLUSH_INTERVAL);
    for i in 0..3 {
        r.write(&[i as f64, 0.0, 1.0]).unwrap();
    }
    let t0 = Instant::now();
    let mut on_disk = 0;
    while t0.elapsed() < Duration::from_secs(5) {
        on_disk = Log::read(&p).unwrap().rows();
        if on_disk == 3 {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let waited = t0.elapsed();
    assert_eq!(
        on_disk, 3,
        "3 rows of a 1000-row batch not written in {waited:?}"
    );
    // a longer interval holds them back (the batch rule alone)
    r.set_flush_interval(Duration::from_secs(3600));
    std::thread::sleep(Duration::from_millis(30));
    r.write(&[3.0, 0.0, 1.0]).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(Log::read(&p).unwrap().rows(), 3);
    drop(r);
    assert_eq!(
        Log::read(&p).unwrap().rows(),
        4,
        "the close writes the rest"
    );
    let _ = std::fs::remove_file(&p);
}

/// The writer thread blocked in `write` (a pipe nobody reads): the loop's writes still
/// return at once; what does not fit the ring is dropped and counted, not waited for.
#[test]
fn a_stuck_writer_never_blocks_the_loop() {
    use std::os::unix::fs::OpenOptionsExt;
    let p = std::env::temp_dir().join(format!("railmill-fifo-{}", std::process::id()));
    let _ = std::fs::remove_file(&p);
    let ok = std::process::Command::new("mkfifo")
        .arg(&p)
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "mkfifo");
    // the read end, opened first (non-blocking) so the writer's open does not wait
    let mut rd = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(&p)
        .unwrap();
    let mut r = Recorder::with_ring(&p, LogFormat::Bin, 1, "", &cols(), 1, 8).unwrap();
    // 2.4 MB of rows against a 64 KiB pipe: the writer blocks early
    for i in 0..100_000 {
        r.write(&[i as f64, 0.0, 1.0]).unwrap();
    }
    assert_eq!(r.rows() + r.dropped(), 100_000);
    assert!(r.dropped() > 90_000, "dropped {}", r.dropped());
    // unblock: drain the pipe until the writer closes it
    let drain = std::thread::spawn(move || {
        let mut buf = vec![0u8; 1 << 16];
        let mut total = 0usize;
        let end = Instant::now() + Duration::from_secs(20);
        while Instant::now() < end {
            match rd.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => total += n,
                Err(_) => std::thread::sleep(Duration::from_millis(1)),
            }
        }
        total
    });
    let accepted = r.rows();
    drop(r);
    let total = drain.join().unwrap();
    let header = 8 + 12 + 3 * 3;
    assert_eq!(total, header + accepted as usize * 24);
    let _ = std::fs::remove_file(&p);
}

/// The child half of the failing-close test: a log whose rows can no longer reach the
/// file (the process's file-size limit set just above the header: EFBIG) after the
/// header did. Writes what `close` returned, twice, and what a later write returned.
/// Does nothing unless the parent test started this binary for it.
#[test]
fn full_disk_child() {
    let Ok(p) = std::env::var("RAILMILL_FULL_LOG") else {
        return;
    };
    let p = PathBuf::from(p);
    let fmt = LogFormat::from_path(&p);
    // the rows wait for their batch of 1000 (no timed flush): only the close writes them
    let mut r = Recorder::with_ring(&p, fmt, 1, "", &cols(), 1000, 4000).unwrap();
    r.set_flush_interval(Duration::from_secs(3600));
    let header = std::fs::metadata(&p).unwrap().len();
    let lim = libc::rlimit {
        rlim_cur: header + 8,
        rlim_max: libc::RLIM_INFINITY,
    };
    // SAFETY: SIG_IGN for SIGXFSZ (a write past the limit then fails with EFBIG instead
    // of killing the process) and setrlimit on a valid struct: plain system calls, in a
    // process of its own that writes nothing else.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
        assert_eq!(libc::setrlimit(libc::RLIMIT_FSIZE, &lim), 0);
    }
    for i in 0..10 {
        r.write(&[i as f64, 0.5, -1.0]).unwrap();
    }
    let first = format!("{:?}", r.close());
    let again = format!("{:?}", r.close());
    let later = format!("{:?}", r.write(&[0.0, 0.0, 0.0]));
    // SAFETY: as above; the limit lifted again for the report file
    let inf = libc::rlimit {
        rlim_cur: libc::RLIM_INFINITY,
        rlim_max: libc::RLIM_INFINITY,
    };
    unsafe { libc::setrlimit(libc::RLIMIT_FSIZE, &inf) };
    std::fs::write(
        p.with_extension("closed"),
        format!("{first}\n{again}\n{later}\n"),
    )
    .unwrap();
}

/// The last rows fail to reach the file after the header did: `close` returns that
/// failure as a typed error, in every format, and keeps returning it; a row after the
/// close is refused.
#[test]
fn a_failing_final_write_is_reported_by_close() {
    let dir = std::env::temp_dir().join(format!("railmill-full-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["f.bin", "f.csv", "f.mcap"] {
        let p = dir.join(name);
        let st = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "recorder::tests::full_disk_child", "--nocapture"])
            .env("RAILMILL_FULL_LOG", &p)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(st.success(), "{name}: the child ran");
        let got = std::fs::read_to_string(p.with_extension("closed")).unwrap();
        let lines: Vec<&str> = got.lines().collect();
        assert_eq!(lines.len(), 3, "{got}");
        for l in &lines[..2] {
            assert!(
                l.starts_with("Err(Writer") && l.contains("too large"),
                "{name}: {l}"
            );
        }
        assert!(lines[2].starts_with("Err("), "{name}: {}", lines[2]);
    }
    // and a close that succeeds: every row on disk, MCAP's footer written, then refused
    let p = std::env::temp_dir().join(format!("railmill-close-{}.mcap", std::process::id()));
    let mut r = Recorder::with_ring(&p, LogFormat::Mcap, 1, "", &cols(), 1000, 4000).unwrap();
    r.set_flush_interval(Duration::from_secs(3600));
    for i in 0..10 {
        r.write(&[i as f64, 0.5, -1.0]).unwrap();
    }
    r.close().unwrap();
    r.close().unwrap();
    assert!(matches!(
        r.write(&[0.0, 0.0, 0.0]),
        Err(LogError::Closed { .. })
    ));
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(&bytes[bytes.len() - 8..], crate::mcap_log::MAGIC, "footer");
    assert_eq!(Log::read(&p).unwrap().rows(), 10);
    let _ = std::fs::remove_file(&p);
}

#[test]
fn writing_a_row_does_not_allocate() {
    let p = std::env::temp_dir().join(format!("railmill-noalloc-{}.csv", std::process::id()));
    let mut r = Recorder::create(&p, LogFormat::Csv, 1, "", &cols(), 50).unwrap();
    let mut rb =
        Recorder::create(&p.with_extension("bin"), LogFormat::Bin, 1, "", &cols(), 50).unwrap();
    assert_no_alloc::assert_no_alloc(|| {
        for i in 0..500 {
            r.write(&[i as f64 * 0.1, -1.5e-7, 3.0]).unwrap();
            rb.write(&[i as f64 * 0.1, -1.5e-7, 3.0]).unwrap();
        }
    });
}

#[test]
fn garbage_is_a_typed_error() {
    let p = std::env::temp_dir().join(format!("railmill-garbage-{}.csv", std::process::id()));
    std::fs::write(&p, "# railmill cell log v1 joints=1\na,b\n1,zz\n").unwrap();
    let e = Log::read(&p).unwrap_err().to_string();
    assert!(e.contains("line 3, column 2"), "{e}");
    // a file that is not a log says so (it was read as a CSV log with a bad row)
    std::fs::write(&p, "a,b\n1,2\n").unwrap();
    let e = Log::read(&p).unwrap_err().to_string();
    assert!(e.contains("not a railmill cell log"), "{e}");
    // also one that starts as the CSV log's line does (a Markdown title), and a short one
    for text in ["# railmill\n\nrailmill is a Rust library\n", "# rail"] {
        std::fs::write(&p, text).unwrap();
        let e = Log::read(&p).unwrap_err().to_string();
        assert!(e.contains("not a railmill cell log"), "{text:?}: {e}");
    }
    // an MCAP record that is not a cell log (a trace's columns) says so
    let pm = p.with_extension("mcap");
    let mut w = crate::mcap_log::McapRowWriter::new(
        std::io::BufWriter::new(File::create(&pm).unwrap()),
        7,
        "",
        &["t_s".to_string(), "f_n_n".to_string()],
        crate::mcap_log::Layout {
            schema_prefix: "railmill.sim",
            ..CELL_MCAP
        },
    )
    .unwrap();
    w.write_row(&[0.0, 1.0]).unwrap();
    w.finish().unwrap();
    let e = Log::read(&pm).unwrap_err().to_string();
    assert!(
        e.contains("not a cell log") && e.contains("simulated trace"),
        "{e}"
    );
    let p2 = p.with_extension("bin");
    let mut b = MAGIC.to_vec();
    b.extend_from_slice(&[7, 0, 0, 0, 3, 0]);
    std::fs::write(&p2, b).unwrap();
    assert!(
        Log::read(&p2)
            .unwrap_err()
            .to_string()
            .contains("truncated")
    );
}
