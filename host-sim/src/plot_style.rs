//! The figures' shared look: one embedded typeface (a figure renders the same on every machine,
//! with no system font needed) and one colour per controller in every figure (the run plots,
//! the campaign figures and the margins plot).

use plotters::prelude::*;
use std::sync::OnceLock;

/// The family every figure's text uses (Ubuntu Light, embedded).
pub(crate) const FONT: &str = "sans-serif";

/// Registers the embedded typefaces once per process: [`FONT`] and `monospace` (Hack).
pub(crate) fn register_fonts() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .map_err(|_| {
                "Ubuntu-Light from epaint_default_fonts is not a valid font".to_string()
            })?;
        plotters::style::register_font(
            "monospace",
            FontStyle::Normal,
            epaint_default_fonts::HACK_REGULAR,
        )
        .map_err(|_| "Hack-Regular from epaint_default_fonts is not a valid font".to_string())
    })
    .clone()
}

/// Black text of `size` px in [`FONT`].
pub(crate) fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Palette of controllers beyond the known ones.
const PALETTE: [RGBColor; 6] = [
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
];

/// The colour of controller `name` in every figure; `index` picks one for an unknown name.
pub(crate) fn controller_color(name: &str, index: usize) -> RGBColor {
    match name {
        "csmc" => RGBColor(214, 39, 40),
        "adaptive-t2" => RGBColor(255, 127, 14),
        "pt2fasmc" => RGBColor(31, 119, 180),
        "pt2fasmc-type1" => RGBColor(44, 160, 44),
        "csmc-paper" => RGBColor(140, 86, 75),
        "csmc-dob" => RGBColor(148, 103, 189),
        "pt2fasmc-usd" => RGBColor(23, 190, 207),
        _ => PALETTE[index % PALETTE.len()],
    }
}
