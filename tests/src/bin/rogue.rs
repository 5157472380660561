//! A hostile process of the same user, for the tests (issue 11): it joins a running
//! stack's services with the documented message layouts and tries to drive a joint.
//!
//! `rogue RUN_ID --joint J --instance-id ID --value V --seconds S [--replay]`: answers
//! every state it sees with `V` volts, claiming instance `ID` (the registered one, or any
//! other) — with no key, so its tags are guesses; with `--replay` it also re-sends every
//! legitimate command it reads off the command service, once unchanged for the next
//! period and once with its value replaced. Prints how many commands it sent.

use ipc_types::messages::{JointState, VoltageCommand};
use ipc_types::services;
use std::time::{Duration, Instant};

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
    let node = services::node(&run, &format!("rogue-{}", std::process::id()))?;
    let states = services::subscriber(&services::state(&node, &run)?, 64, "rogue state")?;
    let cmd_svc = services::commands(&node, &run)?;
    let publisher = services::publisher(&cmd_svc, "rogue command")?;
    let spy = services::subscriber(&cmd_svc, 64, "rogue spy")?;
    let wake = services::notifier(
        &services::wake(&node, &run, services::Wake::Supervisor)?,
        "rogue supervisor",
    )?;
    let until = Instant::now() + Duration::from_secs_f64(seconds);
    let mut sent = 0u64;
    let mut guess = 0x9e37_79b9_7f4a_7c15u64;
    while Instant::now() < until {
        let mut busy = false;
        while let Some(s) = states.receive()? {
            let s: JointState = *s;
            busy = true;
            guess = guess.rotate_left(7) ^ s.seq;
            let c = VoltageCommand {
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
            let c: VoltageCommand = *sample;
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
            let _ = wake.notify();
        } else {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    println!("rogue: sent {sent} commands");
    Ok(())
}
