//! The one font of every figure: DejaVu Sans, embedded (the `dejavu` crate), registered as
//! the `sans-serif` family plotters asks for, so no figure depends on the fonts a machine has.

use std::sync::Once;

use plotters::style::FontStyle;

pub fn ensure_registered() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans is a valid font"));
    });
}
