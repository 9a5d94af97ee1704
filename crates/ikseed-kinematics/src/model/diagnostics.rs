//! What a load reports beyond its result: the warnings of what the loader tolerates (errors in
//! strict mode), and the message that names a URDF's number that is not one.

use crate::error::ModelError;

/// The warnings of one load, each with the place it concerns (0 for links, `1 + index` for the
/// joint of that index), or the first of them as an error in strict mode.
pub(super) struct Warnings {
    strict: bool,
    list: Vec<(usize, String)>,
}

impl Warnings {
    /// No warnings yet; `strict` makes each an error.
    pub(super) fn new(strict: bool) -> Warnings {
        Warnings { strict, list: Vec::new() }
    }

    /// In strict mode `error`; otherwise `warning` is kept and loading goes on.
    pub(super) fn tolerate(&mut self, place: usize, error: ModelError, warning: String) -> Result<(), ModelError> {
        if self.strict {
            return Err(error);
        }
        self.list.push((place, warning));
        Ok(())
    }

    /// The warnings in file order (links' first, then joints').
    pub(super) fn into_sorted(mut self) -> Vec<String> {
        self.list.sort_by_key(|(place, _)| *place);
        self.list.into_iter().map(|(_, w)| w).collect()
    }
}

/// Where a URDF that does not parse has a number that is not one: `joint 'j': <limit>: lower =
/// "abc" is not a number (line 12)`. The URDF reader's own message names neither the element nor
/// the joint or link; this finds the first numeric attribute (by the URDF schema) that does not
/// read as the numbers it needs. `None` when there is none (the error is elsewhere).
pub(super) fn bad_number(urdf: &str) -> Option<String> {
    let doc = roxmltree::Document::parse(urdf).ok()?;
    // (element, attribute, how many numbers).
    const NUMERIC: &[(&str, &str, usize)] = &[
        ("origin", "xyz", 3),
        ("origin", "rpy", 3),
        ("axis", "xyz", 3),
        ("limit", "lower", 1),
        ("limit", "upper", 1),
        ("limit", "effort", 1),
        ("limit", "velocity", 1),
        ("mimic", "multiplier", 1),
        ("mimic", "offset", 1),
        ("dynamics", "damping", 1),
        ("dynamics", "friction", 1),
        ("box", "size", 3),
        ("cylinder", "radius", 1),
        ("cylinder", "length", 1),
        ("capsule", "radius", 1),
        ("capsule", "length", 1),
        ("sphere", "radius", 1),
        ("mesh", "scale", 3),
        ("mass", "value", 1),
    ];
    for node in doc.descendants().filter(|n| n.is_element()) {
        let tag = node.tag_name().name();
        for &(element, attribute, count) in NUMERIC {
            if tag != element {
                continue;
            }
            let Some(value) = node.attribute(attribute) else { continue };
            let numbers: Vec<&str> = value.split_whitespace().collect();
            if numbers.len() == count && numbers.iter().all(|x| x.parse::<f64>().is_ok()) {
                continue;
            }
            let owner = node
                .ancestors()
                .find(|a| matches!(a.tag_name().name(), "joint" | "link"))
                .map(|a| format!("{} '{}': ", a.tag_name().name(), a.attribute("name").unwrap_or("?")))
                .unwrap_or_default();
            let line = doc.text_pos_at(node.range().start).row;
            let want = if count == 1 { "a number".to_string() } else { format!("{count} numbers") };
            return Some(format!("{owner}<{element}> {attribute}=\"{value}\" is not {want} (line {line})"));
        }
    }
    None
}
