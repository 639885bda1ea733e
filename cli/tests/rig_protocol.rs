//! `hilc rig serve` as a separate process: a `UdpRig` in this process gets,
//! bit for bit, what the same simulated rig gives in process; a killed
//! server is `Lost` within the configured time; Ctrl-C and `--sessions`
//! end it cleanly; bad arguments exit 2 with a hint.

use hilc_runtime::rig::sim::{self, SimKind, SimOptions};
use hilc_runtime::rig::udp::{UdpRig, UdpRigOptions};
use hilc_runtime::rig::{Channel, Command, Exchange, Measurement, Rig, RigSetup, StopCode};
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command as Process, Stdio};
use std::time::{Duration, Instant};

/// A running `hilc rig serve`; killed when dropped.
struct Server {
    child: Child,
    addr: SocketAddr,
}

impl Server {
    fn start(args: &[&str]) -> Server {
        let mut child = Process::new(env!("CARGO_BIN_EXE_hilc"))
            .args(["rig", "serve", "--listen", "127.0.0.1:0"])
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("hilc starts");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .expect("the first line");
        let addr = line
            .trim()
            .strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("first line: {line:?}"));
        Server {
            addr: addr.parse().expect("an address"),
            child,
        }
    }

    /// Waits for the process to end by itself; returns its status and stderr.
    fn wait(mut self) -> (i32, String) {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                let mut err = String::new();
                std::io::Read::read_to_string(self.child.stderr.as_mut().unwrap(), &mut err)
                    .unwrap();
                return (status.code().unwrap_or(-1), err);
            }
            assert!(Instant::now() < deadline, "hilc rig serve did not end");
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn hip() -> RigSetup {
    RigSetup {
        cycle: 0.002,
        position: ["flexion", "adduction", "rotation"]
            .iter()
            .map(|n| Channel::new(*n, "rad"))
            .collect(),
        force: ["x", "y", "z"]
            .iter()
            .map(|n| Channel::new(*n, "m"))
            .collect(),
        torque_feedback: true,
    }
}

fn oscillator() -> RigSetup {
    RigSetup {
        cycle: 0.001,
        position: vec![],
        force: vec![Channel::new("z", "m")],
        torque_feedback: false,
    }
}

/// The command of cycle `tick`: a slow swing under a varying load.
fn command_for(tick: u64, cycle: f64, c: &mut Command) {
    let t = tick as f64 * cycle;
    c.tick = tick;
    c.time = t;
    for (i, (p, r)) in c.positions.iter_mut().zip(c.rates.iter_mut()).enumerate() {
        let w = 2.0 + i as f64;
        *p = 0.2 * (w * t).sin();
        *r = 0.2 * w * (w * t).cos();
    }
    let n = c.forces.len();
    for (k, f) in c.forces.iter_mut().enumerate() {
        *f = if k + 1 == n {
            800.0 + 400.0 * (3.0 * t).sin()
        } else {
            20.0 * (5.0 * t + k as f64).sin()
        };
    }
}

fn client(addr: SocketAddr, setup: &RigSetup) -> UdpRig {
    let mut rig = UdpRig::new(
        addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(100)),
            lost_after: Duration::from_millis(300),
            ..UdpRigOptions::default()
        },
    );
    rig.connect(setup).expect("the session opens");
    rig
}

fn bits(m: &Measurement) -> Vec<u64> {
    let mut v = vec![m.tick_echo, m.time.to_bits(), u64::from(m.status)];
    v.extend(
        m.displacements
            .iter()
            .chain(&m.torques)
            .map(|x| x.to_bits()),
    );
    v
}

/// Runs `cycles` cycles over the served sim and in process; compares.
fn compare(kind: SimKind, args: &[&str], options: SimOptions, setup: RigSetup, cycles: u64) {
    let server = Server::start(args);
    let mut remote = client(server.addr, &setup);
    assert_eq!(remote.rig_name(), format!("sim:{}", kind.name()));
    let mut local = sim::create(kind, &options).unwrap();
    local.connect(&setup).unwrap();
    let (mut c, mut m_remote, mut m_local) = (
        Command::new(&setup),
        Measurement::new(&setup),
        Measurement::new(&setup),
    );
    for tick in 0..cycles {
        command_for(tick, setup.cycle, &mut c);
        let r = remote.exchange(&c, &mut m_remote);
        let l = local.exchange(&c, &mut m_local);
        assert_eq!((r, l), (Exchange::Fresh, Exchange::Fresh), "tick {tick}");
        assert_eq!(
            bits(&m_remote),
            bits(&m_local),
            "tick {tick}: over UDP {m_remote:?}, in process {m_local:?}"
        );
    }
    let counters = remote.counters();
    assert_eq!(counters.received, cycles + 1, "{counters:?}");
    remote.disconnect(StopCode::Completed);
}

#[test]
fn a_served_thr_is_bit_identical_to_the_thr_in_process() {
    let options = SimOptions {
        seed: 7,
        ..SimOptions::default()
    };
    compare(
        SimKind::Thr,
        &["--sim", "thr", "--seed", "7"],
        options,
        hip(),
        300,
    );
}

#[test]
fn a_served_oscillator_with_overrides_is_bit_identical() {
    let options = SimOptions {
        seed: 3,
        params: vec![("stiffness".into(), 800.0)],
        ..SimOptions::default()
    };
    compare(
        SimKind::Oscillator,
        &[
            "--sim",
            "oscillator",
            "--seed",
            "3",
            "--set",
            "stiffness=800",
        ],
        options,
        oscillator(),
        300,
    );
}

#[test]
fn a_killed_server_is_lost_within_the_configured_time() {
    let mut server = Server::start(&["--sim", "tkr"]);
    let setup = RigSetup {
        cycle: 0.002,
        position: ["flexion", "rotation"]
            .iter()
            .map(|n| Channel::new(*n, "rad"))
            .collect(),
        force: vec![
            Channel::new("x", "m"),
            Channel::new("y", "m"),
            Channel::new("z", "m"),
            Channel::new("varus", "rad"),
        ],
        torque_feedback: false,
    };
    let mut rig = client(server.addr, &setup);
    let (mut c, mut m) = (Command::new(&setup), Measurement::new(&setup));
    for tick in 0..100 {
        command_for(tick, setup.cycle, &mut c);
        assert_eq!(rig.exchange(&c, &mut m), Exchange::Fresh, "tick {tick}");
    }
    server.child.kill().unwrap();
    server.child.wait().unwrap();
    let killed = Instant::now();
    let mut tick = 100;
    loop {
        command_for(tick, setup.cycle, &mut c);
        match rig.exchange(&c, &mut m) {
            Exchange::Lost => break,
            Exchange::Late => {}
            Exchange::Fresh => panic!("tick {tick}: fresh from a killed server"),
        }
        assert!(killed.elapsed() < Duration::from_secs(2), "never lost");
        tick += 1;
    }
    // `lost_after` is 300 ms; the closed port is usually reported at once
    assert!(
        killed.elapsed() < Duration::from_millis(300 + 150),
        "lost after {:?}",
        killed.elapsed()
    );
}

#[test]
fn sessions_end_the_server_cleanly() {
    let server = Server::start(&["--sim", "oscillator", "--sessions", "1"]);
    let mut rig = client(server.addr, &oscillator());
    let (mut c, mut m) = (Command::new(&oscillator()), Measurement::new(&oscillator()));
    for tick in 0..20 {
        command_for(tick, 0.001, &mut c);
        assert_eq!(rig.exchange(&c, &mut m), Exchange::Fresh);
    }
    rig.disconnect(StopCode::Completed);
    let (status, err) = server.wait();
    assert_eq!(status, 0, "{err}");
    assert!(err.contains("served 1 session(s), 20 command(s)"), "{err}");
}

#[test]
fn ctrl_c_ends_the_server_cleanly() {
    let server = Server::start(&["--sim", "oscillator"]);
    let mut rig = client(server.addr, &oscillator());
    let (mut c, mut m) = (Command::new(&oscillator()), Measurement::new(&oscillator()));
    command_for(0, 0.001, &mut c);
    assert_eq!(rig.exchange(&c, &mut m), Exchange::Fresh);
    let pid = server.child.id().to_string();
    let sent = Process::new("kill")
        .args(["-INT", &pid])
        .status()
        .expect("kill runs");
    assert!(sent.success());
    let (status, err) = server.wait();
    assert_eq!(status, 0, "{err}");
    // the open session was told
    let mut lost = false;
    for tick in 1..100 {
        command_for(tick, 0.001, &mut c);
        if rig.exchange(&c, &mut m) == Exchange::Lost {
            lost = true;
            break;
        }
    }
    assert!(lost);
    assert_eq!(
        rig.stop_received().map(|s| s.0),
        Some(StopCode::Interrupted)
    );
}

fn usage_error(args: &[&str]) -> String {
    let out = Process::new(env!("CARGO_BIN_EXE_hilc"))
        .args(args)
        .output()
        .expect("hilc runs");
    assert_eq!(out.status.code(), Some(2), "{args:?}");
    assert!(out.stdout.is_empty());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn bad_arguments_exit_2_with_a_hint() {
    let err = usage_error(&["rig", "serve", "--sim", "hip", "--listen", "127.0.0.1:0"]);
    assert!(
        err.contains("there is no simulated rig `hip`")
            && err.contains("`thr`, `tkr`, `oscillator`"),
        "{err}"
    );
    let err = usage_error(&["rig", "serve", "--sim", "thr", "--listen", "0.0.0.0:0"]);
    assert!(
        err.contains("not a loopback address") && err.contains("--allow-remote"),
        "{err}"
    );
    let err = usage_error(&["rig", "serve", "--sim", "thr", "--listen", "localhost"]);
    assert!(err.contains("not an address with a port"), "{err}");
    let err = usage_error(&[
        "rig",
        "serve",
        "--sim",
        "thr",
        "--listen",
        "127.0.0.1:0",
        "--set",
        "stiffness=soft",
    ]);
    assert!(err.contains("expected a number in SI units"), "{err}");
    let err = usage_error(&[
        "rig",
        "serve",
        "--sim",
        "thr",
        "--listen",
        "127.0.0.1:0",
        "--set",
        "no_such_parameter=1",
    ]);
    assert!(
        err.contains("unknown parameter `no_such_parameter`"),
        "{err}"
    );
}

/// `hilc run` against the simulated THR in process and against the same
/// sim served by `hilc rig serve` over UDP records the same run: every
/// topic equal bit for bit but the wall-clock fields (step and round-trip
/// times, the missed-deadline flag). A cycle whose answer came late over
/// UDP (a loaded machine) legitimately differs from then on: the records
/// are compared up to it, and it must be rare.
#[test]
fn a_run_over_the_protocol_records_what_the_in_process_rig_records() {
    const LATE: u64 = 1;
    const DEADLINE_MISS: u64 = 64;
    let dir = std::env::temp_dir().join(format!("hilc-rig-identity-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/thr_hip.hil");
    let run = |rig: &str, out: &str| {
        let o = Process::new(env!("CARGO_BIN_EXE_hilc"))
            .args([
                "run",
                model,
                "--scenario",
                "walk_single_support",
                "--rig",
                rig,
                "--out",
            ])
            .arg(dir.join(out))
            .output()
            .expect("hilc runs");
        let (stdout, stderr) = (
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr),
        );
        assert!(o.status.success(), "--rig {rig}: {stdout}{stderr}");
        // Only a run paced by the robot's clock takes the real-time
        // settings, and it says which it got; what was refused is warned.
        let line = stdout.lines().find(|l| l.starts_with("real time: "));
        if rig.starts_with("udp://") {
            let line = line.unwrap_or_else(|| panic!("no `real time:` line in\n{stdout}"));
            assert_eq!(
                line.contains("SCHED_FIFO priority 80"),
                !stderr.contains("warning: no real-time priority"),
                "{line}\n{stderr}"
            );
            assert_eq!(
                line.contains("memory locked"),
                !stderr.contains("warning: memory not locked"),
                "{line}\n{stderr}"
            );
            // With two CPUs or more the loop has one to itself.
            let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
            assert_eq!(line.contains(" on CPU "), cpus >= 2, "{line}");
            // `--spin auto`: a loop under SCHED_FIFO on a CPU of its own
            // sleeps a tenth of each 8 ms cycle and spins the rest.
            let long = line.contains("SCHED_FIFO") && line.contains(" on CPU ");
            let spin = if long { 7200 } else { 150 };
            assert!(
                line.ends_with(&format!(
                    ", spinning the last {spin} µs of each 8000 µs cycle"
                )),
                "{line}"
            );
            // Locking must not make resident what the process only maps
            // (the checker's deep stack): the run stays as small as offline.
            let peak: f64 = stdout
                .lines()
                .find_map(|l| {
                    l.strip_prefix("peak resident memory: ")?
                        .strip_suffix(" MB")?
                        .parse()
                        .ok()
                })
                .unwrap_or_else(|| panic!("no peak memory in\n{stdout}"));
            assert!(
                peak < 64.0,
                "peak resident memory {peak} MB with the real-time settings"
            );
        } else {
            assert!(
                line.is_none(),
                "an offline run took real-time settings: {stdout}"
            );
        }
        let csv = dir.join(format!("{out}.csv.d"));
        let e = Process::new(env!("CARGO_BIN_EXE_hilc"))
            .arg("export")
            .arg(dir.join(out))
            .arg("--csv")
            .arg(&csv)
            .output()
            .unwrap();
        assert!(e.status.success());
        csv
    };
    let local = run("sim", "local.mcap");
    let server = Server::start(&["--sim", "thr", "--sessions", "1"]);
    let remote = run(&format!("udp://{}", server.addr), "remote.mcap");
    let (status, err) = server.wait();
    assert_eq!(status, 0, "{err}");
    let table = |dir: &std::path::Path, name: &str| -> (Vec<String>, Vec<Vec<String>>) {
        let text =
            std::fs::read_to_string(dir.join(name)).unwrap_or_else(|_| panic!("{name} missing"));
        let mut lines = text.lines();
        let header = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_string)
            .collect();
        // The link's own statistics (packets sent and received) and missed
        // deadlines are the wall clock's.
        let rows = lines
            .filter(|l| !l.contains("rig link:") && !l.contains("deadline"))
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        (header, rows)
    };
    // The first run cycle whose answer came late over UDP, if any.
    let (rig_header, rig_rows) = table(&remote, "rig.csv");
    let flags_at = rig_header
        .iter()
        .position(|h| h.starts_with("flags"))
        .unwrap();
    let late: Vec<usize> = (0..rig_rows.len())
        .filter(|&i| rig_rows[i][flags_at].parse::<f64>().unwrap() as u64 & LATE != 0)
        .collect();
    assert!(
        late.len() * 20 <= rig_rows.len(),
        "{} of {} cycles late over loopback",
        late.len(),
        rig_rows.len()
    );
    let cut = late
        .first()
        .map_or(f64::INFINITY, |&i| rig_rows[i][0].parse::<f64>().unwrap());
    if cut.is_finite() {
        eprintln!("a late answer at t = {cut} s; comparing the run up to it");
    }
    let mut compared = 0;
    for entry in std::fs::read_dir(&local).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        let ((header, a), (_, b)) = (table(&local, &name), table(&remote, &name));
        let wall_clock = |h: &String| h.starts_with("round_trip") || h.starts_with("step_time");
        let flags = header.iter().position(|h| h.starts_with("flags"));
        // Rows of the run's clock before the first late cycle (all rows of
        // the start-up's own clock when nothing was late).
        let keep = |rows: &[Vec<String>]| -> Vec<Vec<String>> {
            rows.iter()
                .filter(|r| {
                    name == "rig_sequence.csv" && cut.is_infinite()
                        || name != "rig_sequence.csv"
                            && r[0].parse::<f64>().map_or(true, |t| t < cut)
                })
                .map(|r| {
                    r.iter()
                        .enumerate()
                        .filter(|(i, _)| !wall_clock(&header[*i]))
                        .map(|(i, c)| match (Some(i) == flags, c.parse::<f64>()) {
                            (true, Ok(v)) => format!("{}", v as u64 & !DEADLINE_MISS),
                            _ => c.clone(),
                        })
                        .collect()
                })
                .collect()
        };
        assert_eq!(
            keep(&a),
            keep(&b),
            "{name} differs between the in-process and the UDP rig"
        );
        compared += 1;
    }
    assert!(compared >= 10, "only {compared} CSV files");
}

/// A key file in the test's temporary directory with `bytes` and `mode`.
fn key_file(name: &str, bytes: &[u8], mode: u32) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::env::temp_dir().join(format!("hilc-keys-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
    path
}

#[test]
fn beyond_loopback_a_key_is_needed_and_a_key_file_must_be_private_and_long_enough() {
    let err = usage_error(&[
        "rig",
        "serve",
        "--sim",
        "thr",
        "--listen",
        "0.0.0.0:0",
        "--allow-remote",
    ]);
    assert!(
        err.contains("beyond loopback, needs a key") && err.contains("--key FILE"),
        "{err}"
    );
    // every refusal of a key file, checked on loopback
    let open = key_file("open.key", &[7; 32], 0o644);
    let shown = open.display().to_string();
    let serve_with = |key: &str| {
        usage_error(&[
            "rig",
            "serve",
            "--sim",
            "thr",
            "--listen",
            "127.0.0.1:0",
            "--key",
            key,
        ])
    };
    let err = serve_with(&shown);
    assert!(
        err.contains("is open to its group or others (mode 644)")
            && err.contains(&format!("hint: `chmod 600 {shown}`")),
        "{err}"
    );
    let group = key_file("group.key", &[7; 32], 0o640);
    assert!(serve_with(&group.display().to_string()).contains("mode 640"));
    let short = key_file("short.key", b"0123456789", 0o600);
    let err = serve_with(&short.display().to_string());
    assert!(
        err.contains("has 10 bytes, expected at least 32") && err.contains("/dev/urandom"),
        "{err}"
    );
    let missing = open.with_file_name("missing.key");
    let err = serve_with(&missing.display().to_string());
    assert!(err.contains("cannot read the key file"), "{err}");
    // the model side checks its key file alike, before anything else
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/thr_hip.hil");
    let err = usage_error(&[
        "run",
        model,
        "--scenario",
        "walk_single_support",
        "--rig",
        "udp://127.0.0.1:9",
        "--key",
        &shown,
    ]);
    assert!(err.contains(&format!("`chmod 600 {shown}`")), "{err}");
}

#[test]
fn a_keyed_server_serves_a_model_with_its_key_and_nothing_else() {
    let bytes = b"a key of more than thirty-two bytes, with its newline\n";
    let path = key_file("good.key", bytes, 0o600);
    let server = Server::start(&[
        "--sim",
        "oscillator",
        "--sessions",
        "1",
        "--key",
        &path.display().to_string(),
    ]);
    // without the key: no session, and a hint at the key
    let mut stranger = UdpRig::new(
        server.addr,
        UdpRigOptions {
            connect_timeout: Duration::from_millis(300),
            ..UdpRigOptions::default()
        },
    );
    let err = stranger.connect(&oscillator()).expect_err("no session");
    assert!(err.message.contains("--key FILE"), "{err}");
    // with it: the session runs
    let key = hilc_runtime::rig::protocol::Key::new(bytes).unwrap();
    let mut rig = UdpRig::new(
        server.addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(100)),
            key: Some(key),
            ..UdpRigOptions::default()
        },
    );
    rig.connect(&oscillator()).expect("the session opens");
    let (mut c, mut m) = (Command::new(&oscillator()), Measurement::new(&oscillator()));
    for tick in 0..20 {
        command_for(tick, 0.001, &mut c);
        assert_eq!(rig.exchange(&c, &mut m), Exchange::Fresh, "tick {tick}");
    }
    rig.disconnect(StopCode::Completed);
    let (status, err) = server.wait();
    assert_eq!(status, 0, "{err}");
    assert!(err.contains("packets authenticated with the key"), "{err}");
    assert!(err.contains("served 1 session(s), 20 command(s)"), "{err}");
    // the stranger's hellos were counted, never answered
    let unauthenticated: u64 = err
        .lines()
        .find(|l| l.starts_with("served "))
        .and_then(|l| l.strip_suffix(" unauthenticated"))
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{err}"));
    assert!(unauthenticated >= 1, "{err}");
}
