use super::*;

fn row(k: usize) -> Row {
    let mut r = Row {
        t_s: k as f64 * 1e-3,
        ..Row::default()
    };
    r.q_rad[0] = k as f64;
    r.applied[1] = -(k as f64) / 3.0;
    r
}

fn setup(tag: &str) -> Setup {
    Setup {
        run_id: format!("stream-{tag}-{}", std::process::id()),
        progress_interval: PROGRESS_INTERVAL,
        samples: crate::telemetry::tap(1, 1000.0).1,
        recorder: None,
        wait_for_room: false,
    }
}

fn scratch(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!(
        "edrm-stream-{tag}-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn streamed_trace_is_byte_identical_to_the_one_written_at_the_end() {
    let dir = scratch("same");
    let (mut s, mut ev) = Stream::start(&dir, 2, true, 1000.0, setup("same"), || {}).unwrap();
    let mut trace = trace::Trace {
        joints: 2,
        voltage: true,
        rows: Vec::new(),
    };
    let t0 = Instant::now();
    for k in 0..10_000 {
        // Wait for room (the loop does not; this test is about the bytes).
        while s.rows.slots() == 0 && t0.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(1));
        }
        s.push_row(&row(k));
        trace.rows.push(row(k));
        if k % 3000 == 0 {
            ev.push(
                Severity::Info,
                EventTags::default(),
                &format!("event at {k}"),
            );
            s.push_progress(Progress {
                joints: 2,
                periods_recorded: k as u64,
                ..Progress::default()
            });
        }
        if k % 2000 == 0 {
            // Let the writer run while rows keep coming.
            std::thread::sleep(Duration::from_millis(3));
        }
    }
    let r = s.finish(Duration::from_secs(10));
    assert!(r.finished && r.errors.is_empty(), "{r:?}");
    assert_eq!(
        (r.rows_written, r.rows_not_streamed, r.rows_lost),
        (10_000, 0, 0)
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("trace.csv")).unwrap(),
        trace.to_csv()
    );
    let events = std::fs::read_to_string(dir.join("events.log")).unwrap();
    assert_eq!(events.lines().count(), 4, "{events}");
    assert!(events.lines().all(|l| l.contains(" event at ")), "{events}");
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("progress.json")).unwrap()).unwrap();
    assert_eq!(p["periods_recorded"], 9000);
    assert_eq!(p["clamped_samples"].as_array().unwrap().len(), 2);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failing_write_keeps_whole_lines_reports_once_and_counts_the_rest() {
    let dir = scratch("fail");
    let mut sink = Sink::create(&dir, "t.csv").unwrap();
    sink.buf.push_str("a,1\nb,2\n");
    sink.lines_in_buf = 2;
    sink.flush();
    assert_eq!((sink.lines_written, sink.on_disk), (2, 8));
    // A file that accepts nothing more: /dev/full fails every write with ENOSPC.
    sink.file = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    sink.buf.push_str("c,3\nd,4\n");
    sink.lines_in_buf = 2;
    sink.flush();
    let failed = sink.failed.clone().expect("the error is kept");
    assert!(failed.contains("after 2 lines"), "{failed}");
    assert_eq!((sink.lines_written, sink.lines_lost), (2, 2));
    sink.buf.push_str("e,5\n");
    sink.lines_in_buf = 1;
    sink.flush();
    assert_eq!(sink.lines_lost, 3, "later lines are counted, not written");
    assert_eq!(
        sink.failed.as_deref(),
        Some(failed.as_str()),
        "reported once"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("t.csv")).unwrap(),
        "a,1\nb,2\n"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_full_ring_counts_the_rows_it_could_not_take() {
    let dir = scratch("ring");
    // A writer that is not running: stop it, then fill the ring.
    let (mut s, _ev) = Stream::start(&dir, 1, true, 1000.0, setup("ring"), || {
        std::thread::sleep(Duration::from_millis(300))
    })
    .unwrap();
    let cap = row_capacity(1000.0);
    for k in 0..cap + 5 {
        s.push_row(&row(k));
    }
    let r = s.finish(Duration::from_secs(10));
    assert_eq!(r.rows_not_streamed, 5, "{r:?}");
    assert_eq!(r.rows_written, cap as u64);
    std::fs::remove_dir_all(&dir).unwrap();
}
