//! Measured motions: the example OpenSim files parse as their headers say,
//! both header styles and CSV are read, every malformed input is an error
//! naming its line, the zero-phase Butterworth filter has the frequency
//! response of its closed form, derivatives of a smooth analytic motion
//! match the analytic ones, resampling, cycle normalisation and
//! `Motion::sample` agree with hand-computed values, a motion's samples are
//! its splines at the grid times (and those splines an independently
//! computed natural spline), and what a motion holds depends on the file's
//! rows, not on the model step.

use std::f64::consts::PI;

use hilc_runtime::motion::spline::UniformSpline;
use hilc_runtime::motion::{
    Butterworth, ColumnMap, DEGREE, Motion, MotionError, SampleAt, Smoothing, Table, TableFormat,
    Trajectory,
};

const IK: &str = include_str!("data/motion/subject01_walk1_ik.mot");
const GRF: &str = include_str!("data/motion/subject01_walk1_grf.mot");
const ID: &str = include_str!("data/motion/subject01_walk1_InverseDynamics.sto");

/// The value of `key=` in an OpenSim header, read with plain string
/// operations (independently of the parser under test).
fn header_number(text: &str, key: &str) -> usize {
    text.lines()
        .take_while(|l| l.trim() != "endheader")
        .find_map(|l| l.trim().strip_prefix(&format!("{key}=")))
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

// ---------------------------------------------------------------- files

#[test]
fn example_files_parse_as_their_headers_say() {
    struct Case {
        text: &'static str,
        name: &'static str,
        in_degrees: bool,
        first_label: &'static str,
        last_label: &'static str,
        first_time: f64,
        last_time: f64,
    }
    let cases = [
        Case {
            text: IK,
            name: "Coordinates",
            in_degrees: true,
            first_label: "pelvis_tilt",
            last_label: "lumbar_rotation",
            first_time: 0.5,
            last_time: 4.0,
        },
        Case {
            text: GRF,
            name: "subject01_walk1_grf.mot",
            in_degrees: true,
            first_label: "ground_force_vx",
            last_label: "1_ground_torque_z",
            first_time: 0.0,
            last_time: 2.5,
        },
        Case {
            text: ID,
            name: "Inverse Dynamics",
            in_degrees: false,
            first_label: "pelvis_tilt_moment",
            last_label: "lumbar_rotation_moment",
            first_time: 0.39999934,
            last_time: 1.59999886,
        },
    ];
    for c in &cases {
        let t = Table::parse(c.text).unwrap_or_else(|e| panic!("{}: {e}", c.name));
        assert_eq!(t.format(), TableFormat::OpenSim);
        assert_eq!(t.name(), Some(c.name));
        assert_eq!(t.version(), Some(1));
        assert_eq!(t.n_rows(), header_number(c.text, "nRows"), "{}", c.name);
        assert_eq!(
            t.n_columns(),
            header_number(c.text, "nColumns"),
            "{}",
            c.name
        );
        assert_eq!(t.in_degrees(), Some(c.in_degrees));
        assert_eq!(t.labels()[0], "time");
        assert_eq!(t.data_labels()[0], c.first_label);
        assert_eq!(t.data_labels().last().unwrap(), c.last_label);
        assert_eq!(t.times()[0], c.first_time);
        assert_eq!(*t.times().last().unwrap(), c.last_time);
    }
    // Spot values, copied from the files by eye.
    let ik = Table::parse(IK).unwrap();
    assert_eq!((ik.n_rows(), ik.n_columns()), (211, 24));
    assert_eq!(ik.column("knee_angle_r").unwrap()[0], -19.85408256);
    assert_eq!(
        *ik.column("knee_angle_r").unwrap().last().unwrap(),
        -69.16987050
    );
    let grf = Table::parse(GRF).unwrap();
    assert_eq!((grf.n_rows(), grf.n_columns()), (1501, 19));
    assert_eq!(grf.times()[1], 0.0017);
    assert_eq!(grf.column("ground_force_vy").unwrap()[0], 745.4661142);
    let id = Table::parse(ID).unwrap();
    assert_eq!((id.n_rows(), id.n_columns()), (73, 24));
    assert_eq!(id.column("knee_angle_r_moment").unwrap()[0], 21.14172236);
}

#[test]
fn opensim4_header_parses() {
    let text = "DataRate=100.000000\nDataType=double\nversion=3\nOpenSimVersion=4.1\ninDegrees=no\nendheader\n\
                time\tknee_angle_r\thip_flexion_r\n\
                0.00\t0.10\t-0.20\n0.01\t0.11\t-0.19\n0.02\t0.12\t-0.18\n";
    let t = Table::parse(text).unwrap();
    assert_eq!(t.format(), TableFormat::OpenSim);
    assert_eq!(t.name(), None);
    assert_eq!(t.version(), Some(3));
    assert_eq!(t.data_rate(), Some(100.0));
    assert_eq!(t.header_value("OpenSimVersion"), Some("4.1"));
    assert_eq!(t.in_degrees(), Some(false));
    assert_eq!(t.labels(), ["time", "knee_angle_r", "hip_flexion_r"]);
    assert_eq!(t.times(), [0.0, 0.01, 0.02]);
    assert_eq!(t.column("hip_flexion_r").unwrap(), [-0.20, -0.19, -0.18]);
}

#[test]
fn csv_with_comments_crlf_and_units_parses() {
    let text = "# exported knee bend\r\n# second comment\r\nt [s], knee [rad] ,hip [rad]\r\n0,1,2\r\n\r\n0.5, 1.5 ,2.5\r\n1.0,2,3,\r\n";
    assert_eq!(TableFormat::detect(text), TableFormat::Csv);
    let t = Table::parse(text).unwrap();
    assert_eq!(t.format(), TableFormat::Csv);
    assert_eq!(t.in_degrees(), None);
    assert_eq!(t.labels(), ["t [s]", "knee [rad]", "hip [rad]"]);
    assert_eq!(t.times(), [0.0, 0.5, 1.0]);
    assert_eq!(t.column("knee [rad]").unwrap(), [1.0, 1.5, 2.0]);
    assert_eq!(t.label_line(), 3);
    assert_eq!(
        TableFormat::from_extension("a/b.CSV"),
        Some(TableFormat::Csv)
    );
    assert_eq!(
        TableFormat::from_extension("x.sto"),
        Some(TableFormat::OpenSim)
    );
    assert_eq!(TableFormat::from_extension("x.txt"), None);
}

// ------------------------------------------------------- malformed input

/// Parses `text` and returns the error exactly as a user sees it.
fn error_of(text: &str) -> String {
    match Table::parse(text) {
        Ok(t) => panic!("parsed, expected an error: {} rows", t.n_rows()),
        Err(e) => e.to_string(),
    }
}

const OLD_HEADER: &str =
    "Coordinates\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\nendheader\ntime\ta\tb\n";

#[test]
fn every_malformed_input_names_its_line() {
    let cases: &[(String, &str)] = &[
        (
            format!("{OLD_HEADER}0.0\t1\t2\n0.1\t1\n0.2\t1\t2\n"),
            "line 9: expected 3 cells as in the label row, found 2",
        ),
        (
            format!("{OLD_HEADER}0.0\t1\t2\n0.1\t1\t2\t3\n0.2\t1\t2\n"),
            "line 9: expected 3 cells as in the label row, found 4",
        ),
        (
            format!("{OLD_HEADER}0.0\t1\t2\n0.1\t1\tabc\n0.2\t1\t2\n"),
            "line 9, column 7: expected a number in column `b`, found `abc`",
        ),
        (
            format!("{OLD_HEADER}0.0\t1\t2\n0.1\t1\t2\n0.05\t1\t2\n"),
            "line 10, column 1: expected a time after 0.1 s, found 0.05 s",
        ),
        (
            format!("{OLD_HEADER}0.0\t1\t2\n0.1\t1\t2\n0.1\t1\t2\n"),
            "line 10, column 1: duplicate time 0.1 s: times must increase strictly",
        ),
        (
            format!("{OLD_HEADER}0.0\t1\t2\n0.1\tNaN\t2\n0.2\t1\t2\n"),
            "line 9, column 5: expected a finite number in column `a`, found `NaN`",
        ),
        (
            format!("{OLD_HEADER}0.0\t1\t2\n0.1\t1\tinf\n0.2\t1\t2\n"),
            "line 9, column 7: expected a finite number in column `b`, found `inf`",
        ),
        (
            "Coordinates\nversion=1\nnRows=1\nnColumns=3\ninDegrees=yes\ntime\ta\tb\n0\t1\t2\n"
                .into(),
            "line 6: expected `endheader` to close the header, found the column labels\n\
             hint: OpenSim files end their header with a line `endheader`",
        ),
        (
            "Coordinates\nversion=1\ninDegrees=yes\n".into(),
            "line 3: expected `endheader` to close the header, found the end of the file\n\
             hint: OpenSim files end their header with a line `endheader`",
        ),
        (
            format!("{OLD_HEADER}\n\n"),
            "line 7: expected data rows after the labels, found none",
        ),
        (
            "Coordinates\nversion=1\nendheader\n".into(),
            "line 3: expected a label row starting with `time`, found the end of the file",
        ),
        (
            "Coordinates\nversion=1\ninDegrees=maybe\nendheader\ntime\ta\n0\t1\n".into(),
            "line 3, column 11: expected `yes` or `no` for `inDegrees`, found `maybe`",
        ),
        (
            "Coordinates\nversion=1\nnRows= two\nendheader\ntime\ta\n0\t1\n".into(),
            "line 3, column 8: expected a number for `nRows`, found `two`",
        ),
        (
            "Coordinates\nversion=1\nnRows=2\nendheader\ntime\ta\n0\t1\n".into(),
            "line 3: `nRows=2` in the header, but found 1 data rows",
        ),
        (
            "Coordinates\nnColumns=3\nendheader\ntime\ta\n0\t1\n".into(),
            "line 2: `nColumns=3` in the header, but found 2 labels",
        ),
        (
            "Coordinates\nendheader\nframe\ta\n0\t1\n".into(),
            "line 3, column 1: expected `time` as the first label, found `frame`",
        ),
        (
            "Coordinates\nendheader\ntime\ta\ta\n0\t1\t2\n".into(),
            "line 3, column 8: duplicate column label `a`",
        ),
        (
            "\n  \n".into(),
            "line 2: expected a motion table, found an empty file",
        ),
        (
            "# only\ntime,a,b\n0,1,2\n0.1,,2\n".into(),
            "line 4, column 5: expected a number in column `a`, found an empty cell",
        ),
        (
            "time,a\n0,1\n0.1,2,3\n".into(),
            "line 3: expected 2 cells as in the label row, found 3",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(error_of(text), *expected, "input:\n{text}");
    }
}

#[test]
fn unknown_column_suggests_a_label_of_the_file() {
    let ik = Table::parse(IK).unwrap();
    let maps = [ColumnMap::new(0, "knee_angel_r", -DEGREE)];
    let e = Trajectory::new(&ik, &maps, 1, Smoothing::None).unwrap_err();
    assert_eq!(
        e.to_string(),
        "line 11: no column `knee_angel_r` in the motion file\nhint: did you mean `knee_angle_r`?"
    );
    let maps = [ColumnMap::new(0, "elbow_flexion", DEGREE)];
    let e = Trajectory::new(&ik, &maps, 1, Smoothing::None).unwrap_err();
    assert_eq!(e.hint(), None);
}

#[test]
fn bad_maps_and_settings_are_errors() {
    let ik = Table::parse(IK).unwrap();
    let msg = |maps: &[ColumnMap], n: usize, s: Smoothing| -> String {
        Trajectory::new(&ik, maps, n, s).unwrap_err().message()
    };
    let knee = ColumnMap::new(0, "knee_angle_r", -DEGREE);
    assert_eq!(
        msg(
            &[ColumnMap::new(3, "knee_angle_r", 1.0)],
            2,
            Smoothing::None
        ),
        "coordinate index 3 out of range: the model has 2 coordinates"
    );
    assert_eq!(
        msg(
            &[knee.clone(), ColumnMap::new(0, "hip_flexion_r", DEGREE)],
            2,
            Smoothing::None
        ),
        "coordinate 0 is mapped from two columns"
    );
    assert_eq!(
        msg(
            &[ColumnMap::new(0, "knee_angle_r", 0.0)],
            1,
            Smoothing::None
        ),
        "expected a finite non-zero scale for column `knee_angle_r`, found 0"
    );
    let e = Trajectory::new(
        &ik,
        std::slice::from_ref(&knee),
        1,
        Smoothing::Butterworth { cutoff_hz: 40.0 },
    )
    .unwrap_err();
    assert!(
        e.message()
            .starts_with("expected a cut-off between 0 and the Nyquist frequency 30"),
        "{e}"
    );
    let short = Table::parse("time,a\n0,1\n1,2\n2,3\n").unwrap();
    assert_eq!(
        Trajectory::new(&short, &[ColumnMap::new(0, "a", 1.0)], 1, Smoothing::None)
            .unwrap_err()
            .message(),
        "expected at least 4 samples, found 3"
    );
    let tr = Trajectory::new(&ik, &[knee], 1, Smoothing::None).unwrap();
    assert_eq!(
        tr.resample(0.0).unwrap_err().message(),
        "expected a positive step, found 0 s"
    );
    assert_eq!(
        tr.resample_span(0.2, 1.0, 0.001).unwrap_err().message(),
        "expected a span inside the data 0.5..4 s, found 0.2..1 s"
    );
    assert!(tr.normalise_cycle(1.0, 1.0, 101).is_err());
    assert_eq!(
        tr.normalise_cycle(1.0, 2.0, 1).unwrap_err().message(),
        "expected at least 2 points per cycle, found 1"
    );
}

// ------------------------------------------------------------- the filter

/// Amplitude and phase of the `freq` component of `y` over samples
/// `range` (least squares on sin and cos; exact for a pure sinusoid over
/// whole periods).
fn component(y: &[f64], rate: f64, freq: f64, range: std::ops::Range<usize>) -> (f64, f64) {
    let (mut s, mut c, mut ss, mut cc, mut sc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in range {
        let w = 2.0 * PI * freq * i as f64 / rate;
        let (sw, cw) = w.sin_cos();
        s += y[i] * sw;
        c += y[i] * cw;
        ss += sw * sw;
        cc += cw * cw;
        sc += sw * cw;
    }
    // Solve [ss sc; sc cc] [a; b] = [s; c] for y ≈ a sin + b cos.
    let det = ss * cc - sc * sc;
    let a = (s * cc - c * sc) / det;
    let b = (c * ss - s * sc) / det;
    (a.hypot(b), b.atan2(a))
}

/// Combined forward-backward gain of the 4th-order Butterworth at `f`,
/// from the closed form of the bilinear-transformed prototype.
fn reference_gain(f: f64, fc: f64, fs: f64) -> f64 {
    let ratio = (PI * f / fs).tan() / (PI * fc / fs).tan();
    1.0 / (1.0 + ratio.powi(8))
}

#[test]
fn filtfilt_has_zero_phase_and_unit_gain_well_below_the_cutoff() {
    let (fs, fc, f) = (60.0, 6.0, 0.5);
    let n = 601; // 10 s
    let x: Vec<f64> = (0..n)
        .map(|i| (2.0 * PI * f * i as f64 / fs + 0.3).sin())
        .collect();
    let y = Butterworth::low_pass(fc, fs).unwrap().filtfilt(&x);
    assert_eq!(y.len(), n);
    // Interior: a second in from each end.
    let worst = (60..n - 60)
        .map(|i| (y[i] - x[i]).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-3, "largest deviation {worst}");
    // And, because the filter's phase is zero, even at the edges (the
    // reflection continues a sinusoid well) it stays close.
    let edge = (0..n).map(|i| (y[i] - x[i]).abs()).fold(0.0, f64::max);
    assert!(edge < 2e-2, "largest deviation at the edges {edge}");
}

#[test]
fn filtfilt_gain_matches_the_closed_form_minus_6_db_at_the_cutoff() {
    let (fs, fc) = (60.0, 6.0);
    let filter = Butterworth::low_pass(fc, fs).unwrap();
    let n = 6001; // 100 s, so the interior holds whole periods of each test frequency
    for f in [1.0, 3.0, 5.0, 6.0, 7.5, 9.0, 12.0, 24.0] {
        let x: Vec<f64> = (0..n)
            .map(|i| (2.0 * PI * f * i as f64 / fs).sin())
            .collect();
        let y = filter.filtfilt(&x);
        let (gain, phase) = component(&y, fs, f, 600..n - 601);
        let expected = reference_gain(f, fc, fs);
        assert!(
            close(gain, expected, 1e-4),
            "{f} Hz: gain {gain}, expected {expected}"
        );
        if gain > 1e-6 {
            assert!(phase.abs() < 1e-4, "{f} Hz: phase {phase} rad");
        }
        if f == fc {
            let db = 20.0 * gain.log10();
            assert!(close(db, -6.0206, 0.01), "{db} dB at the cut-off");
        }
        if f >= 2.0 * fc {
            assert!(
                gain < 2e-3,
                "{f} Hz: gain {gain}, expected strong attenuation"
            );
        }
    }
    // One forward pass alone is −3 dB at the cut-off.
    let mut x: Vec<f64> = (0..n)
        .map(|i| (2.0 * PI * fc * i as f64 / fs).sin())
        .collect();
    filter.filter_in_place(&mut x);
    let (gain, _) = component(&x, fs, fc, 600..n - 601);
    assert!(
        close(20.0 * gain.log10(), -3.0103, 0.01),
        "one pass: {gain}"
    );
}

#[test]
fn filtfilt_keeps_a_constant_and_a_straight_line() {
    let filter = Butterworth::low_pass(6.0, 60.0).unwrap();
    let constant = filter.filtfilt(&[2.5; 200]);
    assert!(constant.iter().all(|&v| close(v, 2.5, 1e-12)));
    let line: Vec<f64> = (0..200).map(|i| 1.0 - 0.01 * i as f64).collect();
    let y = filter.filtfilt(&line);
    let worst = y
        .iter()
        .zip(&line)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // The start-up transient of a ramp (the passes start from a constant's
    // steady state) has decayed by e⁻¹⁴ over the padding.
    assert!(worst < 1e-7, "straight line off by {worst}");
}

// --------------------------------------------------------- differentiation

/// A CSV table of `f(t)` sampled at `rate` from `t0` to `t1`.
fn csv_of(f: impl Fn(f64) -> f64, rate: f64, t0: f64, t1: f64) -> Table {
    let mut text = String::from("time,x\n");
    let n = ((t1 - t0) * rate).round() as usize + 1;
    for i in 0..n {
        let t = t0 + i as f64 / rate;
        text.push_str(&format!("{t:.10},{:.12}\n", f(t)));
    }
    Table::parse(&text).unwrap()
}

/// sin(2π·0.5 t) sampled at 60 Hz like the IK file, smoothed at 6 Hz,
/// resampled at 1 ms: q, q̇, q̈ match the analytic ones within 1e-6 rad,
/// 1e-5 rad/s and 5e-3 rad/s² (0.05 % of the amplitude π² of q̈; the cubic
/// spline's own error h²ω⁴/12 is 2.3e-3 on a 60 Hz grid) at least a second
/// from either end, with and without smoothing.
#[test]
fn derivatives_of_a_smooth_signal_match_the_analytic_ones() {
    let w = 2.0 * PI * 0.5;
    let table = csv_of(|t| (w * t).sin(), 60.0, 0.0, 6.0);
    let map = [ColumnMap::new(0, "x", 1.0)];
    for smoothing in [Smoothing::Butterworth { cutoff_hz: 6.0 }, Smoothing::None] {
        let tr = Trajectory::new(&table, &map, 1, smoothing).unwrap();
        let m = tr.resample(0.001).unwrap();
        assert_eq!(m.n_samples(), 6001);
        let (mut eq, mut eqd, mut eqdd) = (0.0f64, 0.0f64, 0.0f64);
        let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
        for i in 0..m.n_samples() {
            let t = m.time(i);
            if !(1.0..=5.0).contains(&t) {
                continue;
            }
            m.row_into(i, &mut q, &mut qd, &mut qdd);
            eq = eq.max((q[0] - (w * t).sin()).abs());
            eqd = eqd.max((qd[0] - w * (w * t).cos()).abs());
            eqdd = eqdd.max((qdd[0] + w * w * (w * t).sin()).abs());
        }
        assert!(
            eq < 1e-6 && eqd < 1e-5 && eqdd < 5e-3,
            "{smoothing:?}: errors {eq} {eqd} {eqdd}"
        );
    }
}

/// Derivatives are consistent with the positions: central differences of
/// the resampled q give q̇, of q̇ give q̈ (real IK data, hip and knee
/// flexion). q̈ of a cubic spline is piecewise linear with kinks at the
/// 60 Hz knots, and a central difference over ±1 ms averages across a kink,
/// hence the looser bound on q̈ (0.3 % of its peak).
#[test]
fn derivatives_of_measured_knee_flexion_are_consistent() {
    let ik = Table::parse(IK).unwrap();
    assert_eq!(ik.in_degrees(), Some(true));
    let maps = [
        ColumnMap::new(1, "knee_angle_r", -DEGREE),
        ColumnMap::new(0, "hip_flexion_r", DEGREE),
    ];
    let tr = Trajectory::new(&ik, &maps, 3, Smoothing::Butterworth { cutoff_hz: 6.0 }).unwrap();
    assert!(close(tr.sample_rate_hz(), 60.0, 1e-6));
    assert!(tr.prescribed(0) && tr.prescribed(1) && !tr.prescribed(2));
    let m = tr.resample(0.001).unwrap();
    assert_eq!(m.n_samples(), 3501);
    assert_eq!(m.time(0), 0.5);
    assert!(close(m.span().1, 4.0, 1e-12));
    assert_eq!(m.n_coords(), 3);
    let h = 0.001;
    let rows: Vec<_> = (0..m.n_samples()).map(|i| m.row(i)).collect();
    let (mut e1, mut e2, mut scale1, mut scale2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 1..m.n_samples() - 1 {
        let ((q0, qd0, _), (_, qd, qdd), (q1, qd1, _)) = (&rows[i - 1], &rows[i], &rows[i + 1]);
        for k in 0..2 {
            let fd = (q1[k] - q0[k]) / (2.0 * h);
            let fdd = (qd1[k] - qd0[k]) / (2.0 * h);
            e1 = e1.max((fd - qd[k]).abs());
            e2 = e2.max((fdd - qdd[k]).abs());
            scale1 = scale1.max(qd[k].abs());
            scale2 = scale2.max(qdd[k].abs());
        }
        // The unmapped coordinate is held at zero.
        assert_eq!((rows[i].0[2], qd[2], qdd[2]), (0.0, 0.0, 0.0));
    }
    assert!(
        e1 < 1e-4 * scale1 && e2 < 3e-3 * scale2,
        "{e1} of {scale1}, {e2} of {scale2}"
    );
    // Smoothing at 6 Hz moves gait kinematics by well under a degree: the
    // knee, flexion positive, against the raw file at the first sample.
    let raw = -ik.column("knee_angle_r").unwrap()[100] * DEGREE;
    let t = ik.times()[100];
    let (mut a, mut b, mut c) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    assert_eq!(m.sample(t, &mut a, &mut b, &mut c), SampleAt::Inside);
    assert!(close(a[1], raw, 0.5 * DEGREE), "{} vs {raw}", a[1]);
}

// ------------------------------------------- resampling, cycles, sampling

/// q = 2 + 3 t at 10 Hz over 0‥1 s: every stage keeps a straight line.
fn line_trajectory() -> Trajectory {
    let table = csv_of(|t| 2.0 + 3.0 * t, 10.0, 0.0, 1.0);
    Trajectory::new(&table, &[ColumnMap::new(0, "x", 1.0)], 1, Smoothing::None).unwrap()
}

#[test]
fn resampling_by_hand() {
    let tr = line_trajectory();
    let m = tr.resample(0.25).unwrap();
    assert_eq!(m.times(), [0.0, 0.25, 0.5, 0.75, 1.0]);
    for (i, &t) in m.times().iter().enumerate() {
        let (q, qd, qdd) = m.row(i);
        assert!(
            close(q[0], 2.0 + 3.0 * t, 1e-12)
                && close(qd[0], 3.0, 1e-10)
                && close(qdd[0], 0.0, 1e-8)
        );
    }
    assert_eq!(m.uniform_step(), Some(0.25));
    // An end that is not on the grid: the last sample is the last grid time before it.
    let m = tr.resample(0.3).unwrap();
    assert_eq!(m.n_samples(), 4);
    assert!(close(m.times()[3], 0.9, 1e-15));
    // A span inside the data.
    let m = tr.resample_span(0.2, 0.6, 0.1).unwrap();
    assert_eq!(m.n_samples(), 5);
    assert!(close(m.row(4).0[0], 2.0 + 3.0 * 0.6, 1e-12));
}

#[test]
fn cycle_normalisation_by_hand() {
    let tr = line_trajectory();
    let m = tr.normalise_cycle(0.2, 0.8, 5).unwrap();
    assert_eq!(m.times(), [0.0, 25.0, 50.0, 75.0, 100.0]);
    assert_eq!(m.cycle(), Some((0.2, 0.8)));
    // 0, 25, … % of the cycle are t = 0.2, 0.35, 0.5, 0.65, 0.8 s.
    for (i, t) in [0.2, 0.35, 0.5, 0.65, 0.8].into_iter().enumerate() {
        let (q, qd, _) = m.row(i);
        assert!(close(q[0], 2.0 + 3.0 * t, 1e-12), "{i}: {}", q[0]);
        // q̇ stays per second.
        assert!(close(qd[0], 3.0, 1e-10));
    }
    // Sampling a cycle takes percent: 37.5 % is t = 0.2 + 0.375 · 0.6 = 0.425 s.
    let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
    assert_eq!(m.sample(37.5, &mut q, &mut qd, &mut qdd), SampleAt::Inside);
    assert!(close(q[0], 2.0 + 3.0 * 0.425, 1e-12), "{}", q[0]);
    assert!(close(qd[0], 3.0, 1e-10));
}

/// Outside its grid a motion holds its first or last sample — the last grid
/// time, which may fall before the data's end — and says so; a cycle's
/// times are percent.
#[test]
fn a_motion_holds_its_end_samples_outside_the_grid() {
    let tr = line_trajectory();
    // Grid 0, 0.3, 0.6, 0.9 s over data to 1 s.
    let m = tr.resample(0.3).unwrap();
    let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
    assert_eq!(m.sample(0.95, &mut q, &mut qd, &mut qdd), SampleAt::After);
    assert!(close(q[0], 2.0 + 3.0 * 0.9, 1e-12), "{}", q[0]);
    assert_eq!((q.to_vec(), qd.to_vec(), qdd.to_vec()), m.row(3));
    // The last grid time is 3 · 0.3 s, just below 0.9 s.
    assert_eq!(
        m.sample(m.span().1, &mut q, &mut qd, &mut qdd),
        SampleAt::Inside
    );
    assert_eq!(m.sample(-0.1, &mut q, &mut qd, &mut qdd), SampleAt::Before);
    assert_eq!((q.to_vec(), qd.to_vec(), qdd.to_vec()), m.row(0));
    assert_eq!(
        m.sample(f64::NAN, &mut q, &mut qd, &mut qdd),
        SampleAt::Before
    );
    assert!(close(q[0], 2.0, 1e-12));
    let c = tr.normalise_cycle(0.2, 0.8, 5).unwrap();
    assert_eq!(c.sample(100.5, &mut q, &mut qd, &mut qdd), SampleAt::After);
    assert!(close(q[0], 2.0 + 3.0 * 0.8, 1e-12) && close(qd[0], 3.0, 1e-10));
    assert_eq!(c.sample(-1.0, &mut q, &mut qd, &mut qdd), SampleAt::Before);
    assert!(close(q[0], 2.0 + 3.0 * 0.2, 1e-12));
}

// ------------------------------------------------ samples from the splines

/// Hip, knee and ankle flexion of the IK file (60 Hz, 211 rows) smoothed at
/// 6 Hz, as four coordinates (the last one unmapped).
fn ik_trajectory(ik: &Table) -> Trajectory {
    let maps = [
        ColumnMap::new(0, "hip_flexion_r", DEGREE),
        ColumnMap::new(1, "knee_angle_r", -DEGREE),
        ColumnMap::new(2, "ankle_angle_r", DEGREE),
    ];
    Trajectory::new(ik, &maps, 4, Smoothing::Butterworth { cutoff_hz: 6.0 }).unwrap()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Sample i of a resampled motion is the trajectory evaluated at
/// `start + i · step`, bit for bit — the values a motion used to store for
/// every step — on the model's 1 ms, at 0.1 ms and on a span with an odd
/// step; between grid times `sample` is the splines there too, and point i
/// of a cycle is the splines at `start + i/(n − 1) · (end − start)` s.
#[test]
fn samples_are_the_splines_at_the_grid_times() {
    let ik = Table::parse(IK).unwrap();
    let tr = ik_trajectory(&ik);
    let (mut q, mut qd, mut qdd) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    let (mut eq, mut eqd, mut eqdd) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    for (start, end, step) in [(0.5, 4.0, 0.001), (0.5, 4.0, 0.0001), (1.0, 2.5, 0.0007)] {
        let m = tr.resample_span(start, end, step).unwrap();
        assert_eq!(
            m.n_samples(),
            ((end - start) / step + 1e-9).floor() as usize + 1
        );
        assert_eq!(m.uniform_step(), Some(step));
        for i in 0..m.n_samples() {
            let t = start + i as f64 * step;
            assert_eq!(m.time(i).to_bits(), t.to_bits(), "step {step}, sample {i}");
            m.row_into(i, &mut q, &mut qd, &mut qdd);
            tr.evaluate(t, &mut eq, &mut eqd, &mut eqdd);
            assert_eq!(
                (bits(&q), bits(&qd), bits(&qdd)),
                (bits(&eq), bits(&eqd), bits(&eqdd)),
                "step {step}, sample {i}"
            );
            assert_eq!((q[3], qd[3], qdd[3]), (0.0, 0.0, 0.0));
        }
        let (first, last) = m.span();
        for k in 0..1000 {
            let t = first + (last - first) * (k as f64 + 0.37) / 1000.0;
            assert_eq!(m.sample(t, &mut q, &mut qd, &mut qdd), SampleAt::Inside);
            tr.evaluate(t, &mut eq, &mut eqd, &mut eqdd);
            assert_eq!(
                (bits(&q), bits(&qd), bits(&qdd)),
                (bits(&eq), bits(&eqd), bits(&eqdd))
            );
        }
    }
    let c = tr.normalise_cycle(1.0, 2.1, 101).unwrap();
    assert_eq!(c.n_samples(), 101);
    for i in 0..101 {
        let fraction = i as f64 / 100.0;
        assert_eq!(c.time(i), 100.0 * fraction);
        c.row_into(i, &mut q, &mut qd, &mut qdd);
        tr.evaluate(1.0 + fraction * (2.1 - 1.0), &mut eq, &mut eqd, &mut eqdd);
        assert_eq!(
            (bits(&q), bits(&qd), bits(&qdd)),
            (bits(&eq), bits(&eqd), bits(&eqdd)),
            "point {i}"
        );
    }
}

/// (S, S', S'') at `t` of the natural cubic spline through `a[i]` at
/// `t0 + i h`, the textbook way (Burden & Faires, algorithm 3.4, with a
/// dense solve): `S = a_i + b_i x + c_i x² + d_i x³` on `[t_i, t_{i+1}]`,
/// `x = t − t_i`, c from `h c_{i−1} + 4h c_i + h c_{i+1} =
/// 3 (a_{i+1} − 2 a_i + a_{i−1}) / h` with `c_0 = c_{n−1} = 0`.
fn textbook_spline(t0: f64, h: f64, a: &[f64], t: f64) -> (f64, f64, f64) {
    let n = a.len();
    let mut m = vec![vec![0.0; n + 1]; n];
    m[0][0] = 1.0;
    m[n - 1][n - 1] = 1.0;
    for i in 1..n - 1 {
        m[i][i - 1] = h;
        m[i][i] = 4.0 * h;
        m[i][i + 1] = h;
        m[i][n] = 3.0 * (a[i + 1] - 2.0 * a[i] + a[i - 1]) / h;
    }
    // Gaussian elimination with partial pivoting, then back substitution.
    for col in 0..n {
        let p = (col..n)
            .max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))
            .unwrap();
        m.swap(col, p);
        for r in col + 1..n {
            let factor = m[r][col] / m[col][col];
            for j in col..=n {
                m[r][j] -= factor * m[col][j];
            }
        }
    }
    let mut c = vec![0.0; n];
    for r in (0..n).rev() {
        let tail: f64 = (r + 1..n).map(|j| m[r][j] * c[j]).sum();
        c[r] = (m[r][n] - tail) / m[r][r];
    }
    let i = (((t - t0) / h).floor() as usize).min(n - 2);
    let b = (a[i + 1] - a[i]) / h - h * (2.0 * c[i] + c[i + 1]) / 3.0;
    let d = (c[i + 1] - c[i]) / (3.0 * h);
    let x = t - (t0 + i as f64 * h);
    (
        a[i] + b * x + c[i] * x * x + d * x * x * x,
        b + 2.0 * c[i] * x + 3.0 * d * x * x,
        2.0 * c[i] + 6.0 * d * x,
    )
}

/// Unsmoothed samples at 10 Hz: every 1 ms sample and `sample` between
/// them are the natural cubic spline through the rows, computed
/// independently of the crate's spline.
#[test]
fn the_splines_are_the_textbook_natural_spline() {
    let y = [0.0, 0.8, 0.3, -0.5, 1.2, 1.0, -0.2, 0.4, 0.9];
    let mut text = String::from("time,x\n");
    for (i, v) in y.iter().enumerate() {
        text.push_str(&format!("{:.1},{v}\n", i as f64 / 10.0));
    }
    let table = Table::parse(&text).unwrap();
    let tr = Trajectory::new(&table, &[ColumnMap::new(0, "x", 1.0)], 1, Smoothing::None).unwrap();
    let m = tr.resample(0.001).unwrap();
    assert_eq!(m.n_samples(), 801);
    let near = |got: [f64; 3], want: (f64, f64, f64)| {
        let want = [want.0, want.1, want.2];
        got.iter()
            .zip(want)
            .all(|(g, w)| (g - w).abs() <= 1e-11 * (1.0 + w.abs()))
    };
    let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
    for i in 0..m.n_samples() {
        m.row_into(i, &mut q, &mut qd, &mut qdd);
        let want = textbook_spline(0.0, 0.1, &y, m.time(i));
        assert!(
            near([q[0], qd[0], qdd[0]], want),
            "sample {i}: {:?} vs {want:?}",
            [q[0], qd[0], qdd[0]]
        );
    }
    for k in 0..997 {
        let t = 0.8 * k as f64 / 997.0;
        m.sample(t, &mut q, &mut qd, &mut qdd);
        let want = textbook_spline(0.0, 0.1, &y, t);
        assert!(
            near([q[0], qd[0], qdd[0]], want),
            "t = {t}: {:?} vs {want:?}",
            [q[0], qd[0], qdd[0]]
        );
    }
    // The knots are the rows.
    for (i, v) in y.iter().enumerate() {
        assert!(close(m.row(100 * i).0[0], *v, 1e-12));
    }
}

/// What a motion holds is its splines' knots — 16 B (a value and a second
/// derivative) per file row and padding row and prescribed coordinate,
/// plus a slot per coordinate — whatever the model step: at 1 ms, 0.1 ms
/// and as a cycle it holds the same bytes, and a file with twice the rows
/// holds twice the knots.
#[test]
fn a_motion_holds_the_files_rows_not_its_steps() {
    let slot = size_of::<Option<UniformSpline>>();
    let ik = Table::parse(IK).unwrap();
    let tr = ik_trajectory(&ik);
    let pad = Butterworth::low_pass(6.0, tr.sample_rate_hz())
        .unwrap()
        .pad_length(ik.n_rows());
    assert!(pad > 0 && pad < ik.n_rows());
    let expected = 4 * slot + 3 * 16 * (ik.n_rows() + 2 * pad);
    assert_eq!(tr.heap_bytes(), expected);
    let (coarse, fine) = (tr.resample(0.001).unwrap(), tr.resample(0.0001).unwrap());
    assert_eq!((coarse.n_samples(), fine.n_samples()), (3501, 35001));
    assert_eq!(coarse.heap_bytes(), expected);
    assert_eq!(fine.heap_bytes(), expected);
    assert_eq!(
        tr.normalise_cycle(1.0, 2.1, 101).unwrap().heap_bytes(),
        expected
    );
    // Samples stored at 0.1 ms would be q, q̇, q̈ of four coordinates per step.
    assert!(100 * fine.heap_bytes() < fine.n_samples() * 3 * 4 * size_of::<f64>());
    let mut sizes = Vec::new();
    for seconds in [6.0, 12.0] {
        let table = csv_of(|t| (3.0 * t).sin(), 60.0, 0.0, seconds);
        let rows = table.n_rows();
        assert_eq!(rows, (60.0 * seconds) as usize + 1);
        let smoothing = Smoothing::Butterworth { cutoff_hz: 6.0 };
        let tr = Trajectory::new(&table, &[ColumnMap::new(0, "x", 1.0)], 2, smoothing).unwrap();
        let pad = Butterworth::low_pass(6.0, tr.sample_rate_hz())
            .unwrap()
            .pad_length(rows);
        for step in [0.001, 0.0001] {
            let m = tr.resample(step).unwrap();
            assert_eq!(
                m.heap_bytes(),
                2 * slot + 16 * (rows + 2 * pad),
                "{seconds} s at {step} s"
            );
        }
        sizes.push(tr.heap_bytes() - 2 * slot);
    }
    assert_eq!(sizes[1] - sizes[0], 16 * 360, "{sizes:?}");
    // Hand-made samples are what they hold.
    let m =
        Motion::from_samples(vec![0.0, 1.0], 2, vec![0.0; 4], vec![0.0; 4], vec![0.0; 4]).unwrap();
    assert_eq!(m.heap_bytes(), (2 + 3 * 4) * size_of::<f64>());
}

/// q = t³ (and 1 − 2t³) with exact q̇, q̈: the interpolation is exact
/// between samples, on a uniform and on an irregular grid; outside the grid
/// the end samples are held.
#[test]
fn sample_interpolates_between_samples() {
    for times in [
        vec![0.0, 0.1, 0.2, 0.3, 0.4],
        vec![0.0, 0.05, 0.2, 0.21, 0.4],
    ] {
        let n = times.len();
        let mut q = Vec::new();
        let mut qd = Vec::new();
        let mut qdd = Vec::new();
        for &t in &times {
            q.extend([t * t * t, 1.0 - 2.0 * t * t * t]);
            qd.extend([3.0 * t * t, -6.0 * t * t]);
            qdd.extend([6.0 * t, -12.0 * t]);
        }
        let m = Motion::from_samples(times.clone(), 2, q, qd, qdd).unwrap();
        assert_eq!(m.uniform_step().is_some(), times[1] == 0.1);
        let (mut a, mut b, mut c) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for t in [0.0, 0.013, 0.1, 0.137, 0.205, 0.29, 0.3999, 0.4] {
            assert_eq!(m.sample(t, &mut a, &mut b, &mut c), SampleAt::Inside);
            let expected = [
                t * t * t,
                1.0 - 2.0 * t * t * t,
                3.0 * t * t,
                -6.0 * t * t,
                6.0 * t,
                -12.0 * t,
            ];
            let got = [a[0], a[1], b[0], b[1], c[0], c[1]];
            for (g, e) in got.iter().zip(expected) {
                assert!(close(*g, e, 1e-13), "t = {t}: {got:?} vs {expected:?}");
            }
        }
        assert_eq!(m.sample(-1.0, &mut a, &mut b, &mut c), SampleAt::Before);
        assert_eq!((a, b, c), ([0.0, 1.0], [0.0, 0.0], [0.0, 0.0]));
        assert_eq!(m.sample(f64::NAN, &mut a, &mut b, &mut c), SampleAt::Before);
        assert_eq!(m.sample(0.5, &mut a, &mut b, &mut c), SampleAt::After);
        let last = times[n - 1];
        assert_eq!(a[0], last * last * last);
    }
    assert!(
        Motion::from_samples(vec![0.0, 0.0], 1, vec![0.0; 2], vec![0.0; 2], vec![0.0; 2]).is_err()
    );
    assert!(
        Motion::from_samples(vec![0.0, 1.0], 1, vec![0.0; 2], vec![0.0; 1], vec![0.0; 2]).is_err()
    );
}

#[test]
fn errors_are_values_with_places() {
    let e: MotionError = Table::parse("Coordinates\nendheader\ntime\ta\n0\tx\n").unwrap_err();
    assert_eq!((e.line, e.column), (Some(4), Some(3)));
}
