//! Gait2392 with blocks of lines deleted (seeded, so a failure repeats):
//! the import never panics, and whenever it succeeds what it writes
//! checks. `HILC_FUZZ_CASES=N` runs N cases (default 24).

use super::support::{data, fresh_dir, import_text, options, write};

#[test]
fn damaged_models_fail_located_or_import_into_models_that_check() {
    let text = std::fs::read_to_string(data("gait2392_thelen2003muscle.osim")).expect("the model");
    let lines: Vec<&str> = text.lines().collect();
    let cases: usize = std::env::var("HILC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24);
    let mut state: u64 = 0x2392;
    let mut next = move || {
        // A 64-bit linear congruential generator (Knuth's MMIX constants).
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as usize
    };
    let dir = fresh_dir("mutations");
    let (mut imported, mut refused) = (0, 0);
    for case in 0..cases {
        let at = next() % lines.len();
        let len = 1 + next() % 6;
        let damaged: String = lines
            .iter()
            .enumerate()
            .filter(|(i, _)| *i < at || *i >= at + len)
            .map(|(_, l)| format!("{l}\n"))
            .collect();
        match import_text("damaged.osim", &damaged, &options("damaged", None)) {
            Ok(i) => {
                imported += 1;
                let hil = write(&dir, "damaged", &i);
                if let Err(f) = hilc_driver::load_model(&hil, &[]) {
                    panic!(
                        "case {case} (lines {}..{} deleted) imports but does not check:\n{}",
                        at + 1,
                        at + len + 1,
                        f.message
                    );
                }
            }
            Err(e) => {
                refused += 1;
                assert!(
                    e.contains("damaged.osim:"),
                    "case {case}: not located:\n{e}"
                );
            }
        }
    }
    assert_eq!(imported + refused, cases);
    let _ = std::fs::remove_dir_all(dir);
}
