//! `hilc rig serve`: a simulated rig behind the UDP protocol of
//! `docs/protocol.md`, for trying a model's link without a robot and as
//! the reference an adapter for a real robot can be checked against.
//!
//! The first line on stdout is `listening on ADDR` (the bound address, so
//! `--listen 127.0.0.1:0` picks a free port and tells it); everything else
//! goes to stderr. Listens on loopback unless `--allow-remote`, and then
//! only with a key (`--key FILE`): every packet is authenticated with it,
//! and the rig answers nothing else. Ends on Ctrl-C (the open session is
//! sent a stop) or after `--sessions N` sessions.

use crate::{Failure, key, parse_sets, print_out};
use clap::{Args, Subcommand};
use hilc_runtime::rig::protocol;
use hilc_runtime::rig::sim::{self, SimKind, SimOptions};
use hilc_runtime::rig::udp::{ServeOptions, serve};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Subcommand, Debug)]
pub enum RigCommand {
    /// Serve a simulated rig over UDP until Ctrl-C.
    ///
    /// The first line on stdout is `listening on ADDR`, the bound address
    /// (`--listen 127.0.0.1:0` picks a free port); a model drives the rig
    /// with `hilc run MODEL --rig udp://ADDR`.
    #[command(
        after_help = "Examples:\n  hilc rig serve --sim oscillator --listen 127.0.0.1:5005 --sessions 1\n  hilc rig serve --sim thr --set head_diameter=0.032\n  hilc rig serve --sim thr --listen 192.0.2.10:5005 --allow-remote --key rig.key"
    )]
    Serve(ServeArgs),
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// The simulated implant: `thr`, `tkr` or `oscillator`.
    #[arg(long)]
    sim: String,
    /// The address to listen on (port 0: any free port).
    #[arg(long, default_value = "127.0.0.1:5005")]
    listen: String,
    /// The seed of the sim's sensor noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Override a parameter of the sim or its robot, SI units: `--set head_diameter=0.032`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Listen on an address other than loopback; needs `--key`.
    #[arg(long)]
    allow_remote: bool,
    /// The pre-shared key: only packets authenticated with it are taken or
    /// answered (HMAC-SHA-256, `docs/protocol.md` §6). A file of at least
    /// 32 bytes that only its owner may read; the model (`hilc run --key`)
    /// uses the same file. Required beyond loopback.
    #[arg(long, value_name = "FILE")]
    key: Option<std::path::PathBuf>,
    /// Return after this many sessions instead of serving until Ctrl-C.
    #[arg(long, value_name = "N")]
    sessions: Option<u64>,
}

pub fn rig(command: RigCommand) -> Result<(), Failure> {
    match command {
        RigCommand::Serve(args) => serve_sim(args),
    }
}

fn serve_sim(args: ServeArgs) -> Result<(), Failure> {
    let kind = SimKind::from_name(&args.sim).ok_or_else(|| {
        Failure::usage(format!(
            "error: there is no simulated rig `{}`\n  = hint: choose one of {}",
            args.sim,
            SimKind::NAMES
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ))
    })?;
    let addr: SocketAddr = args.listen.parse().map_err(|_| {
        Failure::usage(format!(
            "error: `--listen {}` is not an address with a port\n  = hint: for example `--listen 127.0.0.1:5005`",
            args.listen
        ))
    })?;
    if !addr.ip().is_loopback() && !args.allow_remote {
        return Err(Failure::usage(format!(
            "error: `{addr}` is not a loopback address\n  = hint: add `--allow-remote --key FILE` to listen beyond loopback, authenticated with a pre-shared key"
        )));
    }
    if !addr.ip().is_loopback() && args.key.is_none() {
        return Err(Failure::usage(format!(
            "error: listening on `{addr}`, beyond loopback, needs a key\n  = hint: add `--key FILE` (make one with `head -c 32 /dev/urandom > rig.key && chmod 600 rig.key`) and give the model the same file"
        )));
    }
    let key = args.key.as_deref().map(key::read_key).transpose()?;
    let mut params = Vec::new();
    for (name, value) in parse_sets(&args.sets)? {
        let v: f64 = value.parse().map_err(|_| {
            Failure::usage(format!(
                "error: `--set {name}={value}`: expected a number in SI units, found `{value}`\n  = hint: for example `--set {name}=0.032`"
            ))
        })?;
        params.push((name, v));
    }
    let options = SimOptions {
        seed: args.seed,
        params,
        ..SimOptions::default()
    };
    let rig = sim::create(kind, &options).map_err(|e| Failure::usage(format!("error: {e}")))?;
    let socket = UdpSocket::bind(addr)
        .map_err(|e| Failure::usage(format!("error: cannot listen on {addr}: {e}")))?;
    let bound = socket
        .local_addr()
        .map_err(|e| Failure::usage(format!("error: cannot listen on {addr}: {e}")))?;

    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed)) {
        eprintln!("warning: cannot catch Ctrl-C ({e}); stop the server by ending the process");
    }
    print_out(&format!("listening on {bound}"))?;
    eprintln!(
        "serving sim:{} (seed {}) over UDP protocol version {}{}; Ctrl-C stops",
        kind.name(),
        args.seed,
        protocol::VERSION,
        if key.is_some() {
            ", packets authenticated with the key"
        } else {
            ", unauthenticated (loopback)"
        }
    );

    let serve_options = ServeOptions {
        max_sessions: args.sessions,
        key,
        ..ServeOptions::default()
    };
    let summary = serve(socket, rig, serve_options, &stop)
        .map_err(|e| Failure::usage(format!("error: {e}")))?;
    let c = summary.counters;
    eprintln!(
        "served {} session(s), {} command(s); received {}, sent {}; dropped: {} bad CRC, {} bad length, {} wrong session, {} old, {} stranger, {} other, {} beyond the window, {} unauthenticated",
        summary.sessions,
        summary.commands,
        c.received,
        c.sent,
        c.bad_crc,
        c.bad_length,
        c.wrong_session,
        c.old_sequence,
        c.stranger,
        c.other,
        c.out_of_window,
        c.unauthenticated
    );
    Ok(())
}
