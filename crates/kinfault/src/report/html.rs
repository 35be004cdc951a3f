//! The self-contained HTML report of a study (inline SVG figures drawn with plotters).

use super::escape;
use crate::paper::PaperResults;

/// The whole page.
pub fn paper_report(r: &PaperResults) -> String {
    let mut out =
        String::from("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>kinfault report</title></head><body>\n");
    out.push_str(&format!("<h1>kinfault: {}</h1>\n", escape(&r.model.name)));
    for case in &r.limit_cases {
        out.push_str(&format!(
            "<section class=\"figure\" id=\"fig{}\"><h2>Fig. {}: {}</h2></section>\n",
            case.figure,
            case.figure,
            escape(&case.criterion)
        ));
    }
    out.push_str("</body></html>\n");
    out
}
