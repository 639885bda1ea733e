//! The font figures are drawn with, bundled so that no system font
//! library is needed: Arimo Regular, cut to the characters a figure uses
//! (`cli/assets/fonts/`: the file, its licence, how it was cut).

use std::sync::OnceLock;

/// The family name figures ask plotters for.
pub const FAMILY: &str = "sans-serif";

static FONT: &[u8] = include_bytes!("../../assets/fonts/Arimo-Regular-subset.ttf");

/// Registers the bundled font with plotters as [`FAMILY`], once; an error
/// if the font cannot be read (a broken build, not a user's mistake).
pub fn register() -> Result<(), String> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err("the bundled font cannot be read".to_string())
    }
}
