//! `hilc check`'s verdict: the model checked and compiled, then every
//! scenario prepared as `hilc run` would prepare it — its `set` statements
//! applied, its motion file read, mapped and loop-checked, its rig block's
//! limits and channels bound — so a model `check` passes is one every
//! scenario of which `run` accepts.

use crate::{Failure, LoadedModel, compile_model, load_model, prepare};
use hilc_compiler::CompileOptions;
use std::path::Path;

/// A model that passed `check`, with what its scenarios were found to be.
pub struct CheckedScenarios {
    pub loaded: LoadedModel,
    /// Each scenario's name and what runs it (`rk4`, `inverse dynamics`, …).
    pub scenarios: Vec<(String, &'static str)>,
    /// Warnings of the model and of each scenario's variant of it, rendered.
    pub warnings: String,
}

/// Checks `file` with `--set` overrides and prepares each of its scenarios.
pub fn check_scenarios(
    file: &Path,
    sets: &[(String, String)],
) -> Result<CheckedScenarios, Failure> {
    let loaded = load_model(file, sets)?;
    let mut warnings = loaded.warnings_rendered();
    compile_model(&loaded, &CompileOptions::default())?;
    let mut scenarios = Vec::new();
    for sc in &loaded.model.scenarios {
        let prepared = prepare(file, Some(&sc.name), sets)?;
        // A scenario's own `set` statements make a model of their own,
        // which may warn where the model as written does not.
        if !sc.sets.is_empty() {
            let w = prepared.loaded.warnings_rendered();
            if !warnings.contains(&w) {
                warnings += &w;
            }
        }
        scenarios.push((sc.name.clone(), prepared.job.method()));
    }
    Ok(CheckedScenarios {
        loaded,
        scenarios,
        warnings,
    })
}
