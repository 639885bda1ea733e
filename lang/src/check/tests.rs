//! Unit tests of the checker: typing, units, shorthands, topology, rigs,
//! loops, laws and overrides, each on a small model.

use super::*;
use crate::diag::render_all;

/// A loader over an in-memory set of files.
pub(crate) struct MemFiles(pub Vec<(String, String)>);

impl Loader for MemFiles {
    fn load(&mut self, path: &str) -> Result<String, String> {
        self.0.iter().find(|(p, _)| p == path).map(|(_, t)| t.clone()).ok_or_else(|| format!("no file `{path}`"))
    }
}

fn run(text: &str) -> (SourceMap, CheckOutput) {
    check_text("t.hil", text, &CheckOptions::default())
}

fn ok(text: &str) -> Model {
    let (sm, out) = run(text);
    match out.model {
        Some(m) if !out.has_errors() => m,
        _ => panic!("expected no errors, got:\n{}", render_all(&out.diagnostics, &sm)),
    }
}

/// The rendered diagnostics of a model that must fail.
fn errs(text: &str) -> String {
    let (sm, out) = run(text);
    assert!(out.model.is_none(), "expected errors");
    render_all(&out.diagnostics, &sm)
}

const PENDULUM: &str = "model p {\n  body bob { mass 1 kg; com [0, -1, 0] m; inertia diag(0, 0, 0) kg*m^2; }\n  joint pivot: ground -> bob { rotate z free theta = 30 deg; }\n}\n";

#[test]
fn the_pendulum_checks() {
    let m = ok(PENDULUM);
    assert_eq!(m.bodies.len(), 1);
    assert_eq!(m.free_coords().len(), 1);
    assert_eq!(m.joint_order, vec![JointId(0)]);
    let CoordKind::Free { initial } = m.coords[0].kind else { panic!() };
    let v = crate::eval::eval(&m.exprs, &m.fns, &[], initial).unwrap().scalar();
    assert!((v - 30f64.to_radians()).abs() < 1e-15);
}

#[test]
fn repo_models_check() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../models");
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let path = e.path();
        if path.extension().and_then(|x| x.to_str()) != Some("hil") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let mut files = Vec::new();
        if let Ok(data) = std::fs::read_dir(format!("{dir}/data")) {
            for d in data.flatten() {
                let name = format!("models/data/{}", d.file_name().to_string_lossy());
                files.push((name, std::fs::read_to_string(d.path()).unwrap_or_default()));
            }
        }
        let mut sm = SourceMap::new();
        let name = format!("models/{}", path.file_name().unwrap().to_string_lossy());
        let root = sm.add(name.clone(), text);
        let out = check(&mut sm, root, &mut MemFiles(files), &CheckOptions::default());
        assert!(out.model.is_some() && out.diagnostics.is_empty(), "{name}:\n{}", render_all(&out.diagnostics, &sm));
    }
}
