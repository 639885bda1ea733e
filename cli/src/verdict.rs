//! The run's verdict beyond its stop reason: one warning line for each
//! kind of trouble the run met, counted over every step, so that nothing
//! the recording's `/status` flags is hidden behind exit status 0. With
//! `--strict` any warning fails the run (exit 3).

use hilc_runtime::run::{RunSummary, flags};

/// Largest KKT residual of static optimisation a run may report without a
/// warning (in the solver's scaled units; the solved steps reach 1e-9).
const KKT_WARNING: f64 = 1e-6;

/// Every warning the run earned, one line each (`warning: …`).
/// (The recorder's drops are said with the recording's line.)
pub fn warnings(s: &RunSummary) -> Vec<String> {
    let mut out = Vec::new();
    let steps = s.steps.max(1);
    let mut warn = |text: String| out.push(format!("warning: {text}"));
    if let Some(inv) = &s.inverse {
        if inv.loop_violations > 0 {
            warn(format!(
                "{} of {steps} steps violate the loop constraints beyond the run's tolerance (largest ‖g‖ {:.3e}; `/status` flag {})",
                inv.loop_violations,
                s.max_constraint_error,
                flags::LOOP_VIOLATED
            ));
        }
        if inv.with_reserves > 0 {
            warn(format!(
                "{} of {steps} steps needed reserve actuators: the muscles could not meet the torques (largest ‖r‖ {:.3e} N·m; `/reserves`, `/status` flag {})",
                inv.with_reserves,
                inv.max_reserve_norm,
                flags::RESERVES_USED
            ));
        }
        if inv.numerical_failures > 0 {
            warn(format!(
                "{} of {steps} steps: the muscle solver failed numerically (`/status` solver 3); their activations are not to be used",
                inv.numerical_failures
            ));
        }
        if inv.iteration_limit > 0 {
            warn(format!(
                "{} of {steps} steps stopped at the solver's iteration limit (`/status` flag {})",
                inv.iteration_limit,
                flags::SOLVER_LIMIT
            ));
        }
        if inv.max_kkt > KKT_WARNING {
            warn(format!(
                "the static optimisation's largest KKT residual is {:.3e}, above {KKT_WARNING:e}",
                inv.max_kkt
            ));
        }
    }
    if let Some(r) = &s.rig {
        for (count, what) in [
            (r.late, "cycles got their measurement late"),
            (
                r.stale,
                "measurements answered a command too old and were not used",
            ),
            (r.held, "cycles held the robot"),
            (r.saturated, "commands were limited to the rig's range"),
            (r.rate_limited, "commands were limited in their rate"),
            (r.not_finite, "non-finite commands were held back"),
            (r.bad_measurements, "measurements were refused as unusable"),
            (r.deadline_misses, "cycles missed their deadline"),
        ] {
            if count > 0 {
                warn(format!("{count} of {} rig {what}", r.cycles));
            }
        }
        let dropped = r.link.dropped();
        if dropped > 0 {
            warn(format!("{dropped} packets of the rig link were dropped"));
        }
    }
    out
}
