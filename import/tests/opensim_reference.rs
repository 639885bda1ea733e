//! The imported Gait2392 (right leg, pelvis, torso) against OpenSim 4.6's
//! own numbers at 200 poses over the coordinates' ranges
//! (`tests/data/gait2392_opensim_reference.json`, written by
//! `tools/opensim_reference.py`; its `produced_by` says how): body origins
//! and orientations in ground to 1e-9, every muscle's length and its moment
//! arms about every coordinate within 0.1 mm median and 0.5 mm worst.
//! The per-muscle table it prints is the one in docs/import.md.

use super::support::{data, fresh_dir, import_text, load_and_compile, options, write};
use hilc_compiler::Engine;
use hilc_import::Side;
use hilc_import::read::read_osim;
use hilc_lang::FileId;
use hilc_lang::model::{BodyId, MuscleId};
use serde_json::Value;
use std::collections::HashMap;

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[test]
fn gait2392_agrees_with_opensim() {
    let text = std::fs::read_to_string(data("gait2392_thelen2003muscle.osim")).expect("the model");
    let fixture: Value = serde_json::from_str(
        &std::fs::read_to_string(data("gait2392_opensim_reference.json")).expect("the fixture"),
    )
    .expect("JSON");
    let opts = options("gait2392", Some(Side::Right));
    let imported = import_text("gait2392.osim", &text, &opts).unwrap_or_else(|e| panic!("{e}"));
    let dir = fresh_dir("reference");
    let hil = write(&dir, "gait2392", &imported);
    let (_, compiled) = load_and_compile(&hil);
    let names = compiled.names().clone();
    let (osim, _) = read_osim(FileId(0), &text);
    let osim = osim.expect("the model reads");

    let coords: Vec<String> = fixture["coordinates"]
        .as_array()
        .expect("coordinates")
        .iter()
        .map(|c| c.as_str().expect("a name").to_string())
        .collect();
    // Every free coordinate of the import is one OpenSim sampled, by name.
    let mut slot = Vec::new();
    for free in &names.free_coords {
        slot.push(
            coords
                .iter()
                .position(|c| c == free)
                .unwrap_or_else(|| panic!("`{free}` is not in the fixture")),
        );
    }
    assert_eq!(slot.len(), coords.len(), "the same coordinates");
    let poses: Vec<Vec<f64>> = fixture["poses"]
        .as_array()
        .expect("poses")
        .iter()
        .map(numbers)
        .collect();
    assert!(poses.len() >= 200);

    let bodies = fixture["bodies"].as_object().expect("bodies");
    let muscles = fixture["muscles"].as_object().expect("muscles");
    assert_eq!(bodies.len(), names.bodies.len(), "the same bodies");
    assert_eq!(muscles.len(), names.muscles.len(), "the same muscles");

    let mut data = compiled.new_data();
    let mut worst_position: (f64, String) = (0.0, String::new());
    let mut worst_rotation: (f64, String) = (0.0, String::new());
    let mut length_err: HashMap<String, Vec<f64>> = HashMap::new();
    let mut arm_err: HashMap<String, Vec<f64>> = HashMap::new();
    // About coordinates whose moment arm OpenSim finds zero at every pose.
    let mut worst_other: (f64, String) = (0.0, String::new());
    for (k, pose) in poses.iter().enumerate() {
        let q: Vec<f64> = slot.iter().map(|&i| pose[i]).collect();
        data.set_q(&q);
        compiled.run(&mut data, Engine::Jit);
        for (b, name) in names.bodies.iter().enumerate() {
            let kin = compiled.body(&data, BodyId(b as u32));
            let com = osim.body(name).expect("an OpenSim body").mass_center;
            let r = kin.rotation;
            let expected = numbers(&bodies[name][k]);
            for i in 0..3 {
                // The body origin: the centre of mass less its offset in ground axes.
                let origin =
                    kin.com_position[i] - (0..3).map(|j| r[3 * i + j] * com[j]).sum::<f64>();
                let d = (origin - expected[i]).abs();
                if d >= worst_position.0 {
                    worst_position = (d, format!("`{name}` at pose {k}"));
                }
            }
            for i in 0..9 {
                let d = (r[i] - expected[3 + i]).abs();
                if d >= worst_rotation.0 {
                    worst_rotation = (d, format!("`{name}` at pose {k}"));
                }
            }
        }
        for (m, name) in names.muscles.iter().enumerate() {
            let path = compiled.muscle(&data, MuscleId(m as u32));
            let reference = &muscles[name];
            let l = numbers(&reference["length"])[k];
            length_err
                .entry(name.clone())
                .or_default()
                .push((path.length - l).abs());
            let arms = reference["moment_arms"].as_object().expect("moment arms");
            for (c, free) in names.free_coords.iter().enumerate() {
                match arms.get(free) {
                    Some(a) => arm_err
                        .entry(name.clone())
                        .or_default()
                        .push((path.moment_arms[c] - numbers(a)[k]).abs()),
                    None => {
                        let d = path.moment_arms[c].abs();
                        if d >= worst_other.0 {
                            worst_other = (d, format!("`{name}` about `{free}`"));
                        }
                    }
                }
            }
        }
    }

    println!(
        "bodies: worst origin {:.1e} m ({}), worst rotation entry {:.1e} ({})",
        worst_position.0, worst_position.1, worst_rotation.0, worst_rotation.1
    );
    println!(
        "moment arms OpenSim finds zero: worst {:.1e} m ({})",
        worst_other.0, worst_other.1
    );
    println!(
        "| muscle | coordinates | length, median | length, worst | moment arms, median | moment arms, worst |"
    );
    println!("|---|---|---|---|---|---|");
    let mut failures = Vec::new();
    for name in &names.muscles {
        let mut l = length_err.remove(name).unwrap_or_default();
        let mut a = arm_err.remove(name).unwrap_or_default();
        let (lmax, amax) = (
            l.iter().copied().fold(0.0, f64::max),
            a.iter().copied().fold(0.0, f64::max),
        );
        let (lmed, amed) = (median(&mut l), median(&mut a));
        let spanned = muscles[name]["moment_arms"]
            .as_object()
            .map_or(0, |a| a.len());
        println!(
            "| `{name}` | {spanned} | {:.1e} mm | {:.1e} mm | {:.1e} mm | {:.1e} mm |",
            lmed * 1e3,
            lmax * 1e3,
            amed * 1e3,
            amax * 1e3
        );
        if lmed > 1e-4 || lmax > 5e-4 || amed > 1e-4 || amax > 5e-4 {
            failures.push(name.clone());
        }
    }
    assert!(
        worst_position.0 <= 1e-9 && worst_rotation.0 <= 1e-9,
        "bodies differ from OpenSim's: origin {:e} m ({}), rotation {:e} ({})",
        worst_position.0,
        worst_position.1,
        worst_rotation.0,
        worst_rotation.1
    );
    assert!(
        failures.is_empty(),
        "muscles beyond 0.1 mm median / 0.5 mm worst: {failures:?}"
    );
    assert!(
        worst_other.0 <= 5e-4,
        "a moment arm OpenSim finds zero is {:e} m ({})",
        worst_other.0,
        worst_other.1
    );
    let _ = std::fs::remove_dir_all(dir);
}
