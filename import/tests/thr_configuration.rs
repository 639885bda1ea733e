//! The THR configuration from the import: Gait2392 hung from its foot
//! (`--root calcn_r`, the chain reversed up to the pelvis) and the pelvis
//! and torso mass split between the sides (`--split-mass`).
//!
//! The reversed chain is compared with OpenSim's own body poses (the
//! fixture of `opensim_reference.rs`) carried into the calcaneus frame,
//! p' = R_cᵀ(p − p_c), R' = R_cᵀR: independent of the import's code.

use super::support::{data, fresh_dir, import_text, load_and_compile, options, write};
use hilc_compiler::Engine;
use hilc_import::Side;
use hilc_import::read::read_osim;
use hilc_lang::FileId;
use hilc_lang::model::BodyId;
use serde_json::Value;

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// Row-major 3×3 product aᵀ·b.
fn at_b(a: &[f64], b: &[f64]) -> [f64; 9] {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = (0..3).map(|k| a[3 * k + i] * b[3 * k + j]).sum();
        }
    }
    out
}

#[test]
fn the_chain_reversed_from_the_foot_puts_every_body_where_opensim_does() {
    let text = std::fs::read_to_string(data("gait2392_thelen2003muscle.osim")).expect("the model");
    let fixture: Value = serde_json::from_str(
        &std::fs::read_to_string(data("gait2392_opensim_reference.json")).expect("the fixture"),
    )
    .expect("JSON");
    let mut opts = options("thr", Some(Side::Right));
    opts.root = Some("calcn_r".into());
    let imported = import_text("gait2392.osim", &text, &opts).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        imported.hil.contains("joint ankle_r: talus_r -> tibia_r {")
            && imported
                .hil
                .contains("joint subtalar_r: ground -> talus_r {")
            && imported.hil.contains("joint mtp_r: ground -> toes_r {"),
        "{}",
        imported.hil
    );
    let dir = fresh_dir("reversed");
    let (_, compiled) = load_and_compile(&write(&dir, "thr", &imported));
    let names = compiled.names().clone();
    let (osim, _) = read_osim(FileId(0), &text);
    let osim = osim.expect("the model reads");
    let coords: Vec<String> = fixture["coordinates"]
        .as_array()
        .expect("coordinates")
        .iter()
        .map(|c| c.as_str().expect("a name").to_string())
        .collect();
    // The pelvis's six coordinates relative to the ground are gone.
    assert_eq!(names.free_coords.len(), coords.len() - 6);
    let slot: Vec<usize> = names
        .free_coords
        .iter()
        .map(|f| {
            coords
                .iter()
                .position(|c| c == f)
                .expect("a fixture coordinate")
        })
        .collect();
    let bodies = fixture["bodies"].as_object().expect("bodies");
    assert_eq!(
        names.bodies.len(),
        bodies.len() - 1,
        "all but the calcaneus"
    );
    let mut data = compiled.new_data();
    let mut worst: f64 = 0.0;
    for (k, pose) in fixture["poses"]
        .as_array()
        .expect("poses")
        .iter()
        .enumerate()
    {
        let pose = numbers(pose);
        let q: Vec<f64> = slot.iter().map(|&i| pose[i]).collect();
        data.set_q(&q);
        compiled.run(&mut data, Engine::Jit);
        let foot = numbers(&bodies["calcn_r"][k]);
        let (pc, rc) = (&foot[..3], &foot[3..]);
        for (b, name) in names.bodies.iter().enumerate() {
            let kin = compiled.body(&data, BodyId(b as u32));
            let com = osim.body(name).expect("an OpenSim body").mass_center;
            let r = kin.rotation;
            let theirs = numbers(&bodies[name][k]);
            let d: Vec<f64> = (0..3).map(|i| theirs[i] - pc[i]).collect();
            let expected_r = at_b(rc, &theirs[3..]);
            for i in 0..3 {
                let expected = (0..3).map(|j| rc[3 * j + i] * d[j]).sum::<f64>();
                let origin =
                    kin.com_position[i] - (0..3).map(|j| r[3 * i + j] * com[j]).sum::<f64>();
                worst = worst.max((origin - expected).abs());
            }
            for i in 0..9 {
                worst = worst.max((r[i] - expected_r[i]).abs());
            }
        }
    }
    assert!(worst < 1e-9, "worst difference {worst:e}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_split_mass_is_that_share_of_mass_and_inertia() {
    let text = std::fs::read_to_string(data("gait2392_thelen2003muscle.osim")).expect("the model");
    let mut opts = options("thr", Some(Side::Right));
    opts.mass_factors = vec![("pelvis".into(), 0.5), ("torso".into(), 0.5)];
    let imported = import_text("gait2392.osim", &text, &opts).unwrap_or_else(|e| panic!("{e}"));
    let dir = fresh_dir("split-mass");
    let (loaded, _) = load_and_compile(&write(&dir, "thr", &imported));
    let (osim, _) = read_osim(FileId(0), &text);
    let osim = osim.expect("the model reads");
    let m = &loaded.model;
    let params: Vec<_> = m.params.iter().map(|p| p.value).collect();
    for b in &m.bodies {
        let share = if b.name == "pelvis" || b.name == "torso" {
            0.5
        } else {
            1.0
        };
        let theirs = osim.body(&b.name).expect("an OpenSim body").mass;
        let ours = hilc_lang::eval::eval(&m.exprs, &m.fns, &params, b.mass)
            .expect("a constant")
            .scalar();
        assert!(
            (ours - share * theirs).abs() <= 1e-12 * theirs,
            "{}",
            b.name
        );
    }
    let mut bad = opts.clone();
    bad.mass_factors = vec![("pelvis".into(), 1.5)];
    let e = import_text("gait2392.osim", &text, &bad).expect_err("a share above 1");
    assert!(e.contains("expected a share in (0, 1]"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}
