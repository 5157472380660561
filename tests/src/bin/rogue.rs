//! A hostile process of the same user, for the tests (issue 11): it joins a running
//! stack's services with the documented message layouts and tries to drive a joint.
//!
//! `rogue RUN_ID --joint J --instance-id ID --value V --seconds S [--replay]`: answers
//! every state it sees with `V` volts, claiming instance `ID` (the registered one, or any
//! other) — with no key, so its tags are guesses; with `--replay` it also re-sends every
//! legitimate command it reads off the command service, once unchanged for the next
//! period and once with its value replaced. Prints how many commands it sent.
//!
//! `rogue RUN_ID --plant`: tries to publish plant commands itself (with a guessed
//! tag), as only the supervisor may; prints `plant: refused: WHY` when the service
//! will not take its publisher, or `plant: sent N` when it could send.
//!
//! `rogue RUN_ID --control CASE`: sends one malformed or hostile control request, as
//! no honest client would (the `supervisor swap` client refuses these itself), and
//! prints the answer as `ok=0|1 TEXT`. CASE: `not-executable` (of `--path P`), `unterminated`,
//! `bad-utf8`, `huge-gains`, `unstable-gains`, `bad-joint`, `bad-law`, `unknown-kind`.

use ipc_types::services;
use std::time::{Duration, Instant};
use wire::messages::{ControlKind, ControlRequest, JointCommand, JointState};

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.windows(2)
        .find(|w| w[0] == name)
        .and_then(|w| w[1].parse().ok())
        .unwrap_or(default)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let run = args
        .get(1)
        .ok_or("usage: rogue RUN_ID [--joint J] …")?
        .clone();
    let joint: u32 = arg(&args, "--joint", 0);
    let id: u64 = arg(&args, "--instance-id", 1);
    let value: f64 = arg(&args, "--value", 40.0);
    let seconds: f64 = arg(&args, "--seconds", 2.0);
    let replay = args.iter().any(|a| a == "--replay");
    if let Some(case) = args.windows(2).find(|w| w[0] == "--control") {
        let path: String = arg(&args, "--path", "/etc/hostname".to_string());
        return control(&run, &case[1], &path);
    }
    let node = services::node(&run, &format!("rogue-{}", std::process::id()))?;
    if args.iter().any(|a| a == "--plant") {
        return plant(&node, &run, value, seconds);
    }
    let states = services::subscriber(&services::state(&node, &run)?, 64, "rogue state")?;
    let cmd_svc = services::commands(&node, &run)?;
    let publisher = services::publisher(&cmd_svc, "rogue command")?;
    let spy = services::subscriber(&cmd_svc, 64, "rogue spy")?;
    let bells = ipc_types::bells::Bells::open(&run)?;
    // The first line: its ports are open (a test waits for it, not for the run's
    // events.log, which a loaded host writes late).
    {
        use std::io::Write as _;
        let mut out = std::io::stdout().lock();
        writeln!(out, "rogue: publishing as instance {id}")?;
        out.flush()?;
    }
    let until = Instant::now() + Duration::from_secs_f64(seconds);
    let mut sent = 0u64;
    let mut guess = 0x9e37_79b9_7f4a_7c15u64;
    // It also leaves (cleanly) once the run's states stopped for a second: the run is over.
    let mut last_state: Option<Instant> = None;
    while Instant::now() < until && last_state.is_none_or(|t| t.elapsed() < Duration::from_secs(1))
    {
        let mut busy = false;
        while let Some(s) = states.receive()? {
            let s: JointState = *s;
            last_state = Some(Instant::now());
            busy = true;
            guess = guess.rotate_left(7) ^ s.seq;
            let c = JointCommand {
                seq: s.seq,
                instance_id: id,
                joint,
                law: 1,
                value,
                law_state: [0.0; 4],
                state_publish_ns: s.publish_ns,
                recv_ns: 0,
                compute_ns: 0,
                publish_ns: 0,
                tag: guess,
            };
            services::send(&publisher, c, &mut 0)?;
            sent += 1;
        }
        while let Some(sample) = spy.receive()? {
            // Its own commands come back through the spy: skip them (and stop in time).
            if sample.header().publisher_id() == publisher.id() || Instant::now() >= until {
                continue;
            }
            let c: JointCommand = *sample;
            busy = true;
            if !replay {
                continue;
            }
            let mut next = c;
            next.seq += 1;
            let mut changed = c;
            changed.value = value;
            for m in [next, changed] {
                services::send(&publisher, m, &mut 0)?;
                sent += 1;
            }
        }
        if busy {
            bells.ring(ipc_types::bells::Wake::Supervisor);
        } else {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    // Its reader may be gone (a test that read the first line only): not an error.
    let _ = std::io::Write::write_all(
        &mut std::io::stdout(),
        format!("rogue: sent {sent} commands\n").as_bytes(),
    );
    Ok(())
}

/// Tries to drive the plant directly: opens a publisher on the plant's command service
/// and sends an `Apply` of `value` for each of the next periods for `seconds`.
fn plant(
    node: &services::StackNode,
    run: &str,
    value: f64,
    seconds: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    use edrm_config::MAX_JOINTS;
    use wire::messages::{PlantCommand, PlantKind};
    let svc = services::plant_command(node, run)?;
    let publisher = match svc.publisher_builder().create() {
        Ok(p) => p,
        Err(e) => {
            println!("plant: refused: {e:?}");
            return Ok(());
        }
    };
    let until = Instant::now() + Duration::from_secs_f64(seconds);
    let mut sent = 0u64;
    while Instant::now() < until {
        let c = PlantCommand {
            kind: PlantKind::Apply.code(),
            answered_mask: u32::MAX,
            seq: sent,
            values: [value; MAX_JOINTS],
            start_ns: 0,
            last_cmd_recv_ns: 0,
            publish_ns: 0,
            tag: 0x5eed ^ sent,
        };
        services::send(&publisher, c, &mut 0)?;
        sent += 1;
        std::thread::sleep(Duration::from_millis(1));
    }
    println!("plant: sent {sent}");
    Ok(())
}

/// Sends one control request built for `case` and prints the answer.
fn control(run: &str, case: &str, path: &str) -> Result<(), Box<dyn std::error::Error>> {
    let mut req = ControlRequest {
        law: wire::messages::law_code(edrm_config::config::LawKind::Pbvc1),
        ..ControlRequest::empty(ControlKind::Swap)
    };
    let text = |field: &mut [u8; 256], len: &mut u32, t: &[u8]| {
        field[..t.len()].copy_from_slice(t);
        *len = t.len() as u32;
    };
    match case {
        "not-executable" => text(&mut req.exec, &mut req.exec_len, path.as_bytes()),
        "unterminated" => {
            req.exec = [b'x'; 256];
            req.exec_len = 300;
        }
        "bad-utf8" => text(&mut req.gains, &mut req.gains_len, b"k=\xff\xfe"),
        "huge-gains" => text(&mut req.gains, &mut req.gains_len, b"k=1e300"),
        "unstable-gains" => {
            req.law = wire::messages::law_code(edrm_config::config::LawKind::Pbvc2);
            text(&mut req.gains, &mut req.gains_len, b"k1=1,k2=1,k3=2")
        }
        "bad-joint" => req.joint = 7,
        "bad-law" => req.law = 99,
        "unknown-kind" => req.kind = 99,
        other => return Err(format!("unknown case {other:?}").into()),
    }
    let node = services::node(run, &format!("rogue-{}", std::process::id()))?;
    let client = services::control(&node, run, false)?
        .client_builder()
        .create()
        .map_err(|e| format!("creating the control client: {e:?}"))?;
    let pending = client
        .send_copy(req)
        .map_err(|e| format!("sending: {e:?}"))?;
    let until = Instant::now() + Duration::from_secs(20);
    while Instant::now() < until {
        if let Some(r) = pending.receive().map_err(|e| format!("receiving: {e:?}"))? {
            let len = (r.len as usize).min(r.text.len());
            println!("ok={} {}", r.ok, String::from_utf8_lossy(&r.text[..len]));
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Err("no answer within 20 s".into())
}
