//! A nesting-depth limit for XML, checked before a recursive parser sees the text.

/// The deepest element nesting ikseed accepts in an XML input (URDF, SRDF, COLLADA meshes). Real
/// robot descriptions nest fewer than 10 levels; recursive parsers overflow the stack somewhere
/// between ten and thirty thousand.
pub const MAX_XML_DEPTH: usize = 256;

/// An XML text nested deeper than the limit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TooDeep {
    /// The limit that was passed.
    pub limit: usize,
    /// The 1-based line of the element that went past it.
    pub line: usize,
}

impl std::fmt::Display for TooDeep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}: elements are nested more than {} levels deep", self.line, self.limit)
    }
}

impl std::error::Error for TooDeep {}

/// Checks that no element of an XML text is nested more than `limit` levels deep, in one pass
/// over the bytes with no recursion.
///
/// It is a guard, not a parser: it skips comments, CDATA sections, processing instructions,
/// declarations and quoted attribute values, counts `<name` as one level down and `</name>` or
/// `/>` as one up. It never reports a well-formed document as deeper than it is; malformed text
/// that it miscounts is left to the parser to reject.
///
/// ```
/// use ikseed_fs::xml::check_depth;
/// assert!(check_depth("<robot><link name='a'/><joint><parent/></joint></robot>", 2).is_ok());
/// let deep = "<a>".repeat(300);
/// assert_eq!(check_depth(&deep, 256).unwrap_err().to_string(),
///            "line 1: elements are nested more than 256 levels deep");
/// ```
pub fn check_depth(text: &str, limit: usize) -> Result<(), TooDeep> {
    let b = text.as_bytes();
    let mut depth = 0usize;
    let mut line = 1usize;
    let mut i = 0usize;
    // Advances to just past the first occurrence of `end` from `i`, counting lines.
    let skip_to = |i: &mut usize, line: &mut usize, end: &[u8]| {
        while *i < b.len() {
            if b[*i..].starts_with(end) {
                *i += end.len();
                return;
            }
            if b[*i] == b'\n' {
                *line += 1;
            }
            *i += 1;
        }
    };
    while i < b.len() {
        match b[i] {
            b'\n' => {
                line += 1;
                i += 1;
            }
            b'<' => {
                let rest = &b[i..];
                if rest.starts_with(b"<!--") {
                    i += 4;
                    skip_to(&mut i, &mut line, b"-->");
                } else if rest.starts_with(b"<![CDATA[") {
                    i += 9;
                    skip_to(&mut i, &mut line, b"]]>");
                } else if rest.starts_with(b"<?") {
                    i += 2;
                    skip_to(&mut i, &mut line, b"?>");
                } else if rest.starts_with(b"<!") {
                    // A declaration (DOCTYPE): its internal subset may hold '>' inside brackets.
                    i += 2;
                    let mut brackets = 0usize;
                    while i < b.len() {
                        match b[i] {
                            b'[' => brackets += 1,
                            b']' => brackets = brackets.saturating_sub(1),
                            b'>' if brackets == 0 => break,
                            b'\n' => line += 1,
                            _ => {}
                        }
                        i += 1;
                    }
                    i += 1;
                } else if rest.starts_with(b"</") {
                    depth = depth.saturating_sub(1);
                    i += 2;
                    skip_to(&mut i, &mut line, b">");
                } else {
                    // A start tag: to its '>' outside quotes; '/>' closes it at once.
                    let start_line = line;
                    i += 1;
                    let mut quote: Option<u8> = None;
                    let mut self_closing = false;
                    while i < b.len() {
                        let c = b[i];
                        if c == b'\n' {
                            line += 1;
                        }
                        match quote {
                            Some(q) if c == q => quote = None,
                            Some(_) => {}
                            None if c == b'"' || c == b'\'' => quote = Some(c),
                            None if c == b'>' => {
                                self_closing = i > 0 && b[i - 1] == b'/';
                                break;
                            }
                            None => {}
                        }
                        i += 1;
                    }
                    i += 1;
                    if !self_closing {
                        depth += 1;
                        if depth > limit {
                            return Err(TooDeep { limit, line: start_line });
                        }
                    }
                }
            }
            _ => i += 1,
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_counts_elements_and_skips_everything_else() {
        let doc = r#"<?xml version="1.0"?>
<!DOCTYPE robot [ <!ENTITY x "<a><b><c>"> ]>
<!-- <a><b><c><d> -->
<robot name="r>x" a='<b>'>
  <![CDATA[ <a><b><c><d> ]]>
  <link name="a"/>
  <joint name="j"><parent link="a"/><child link="b"></child></joint>
</robot>"#;
        assert!(check_depth(doc, 3).is_ok());
        assert_eq!(check_depth(doc, 2).unwrap_err(), TooDeep { limit: 2, line: 7 });
        // Siblings do not add up.
        assert!(check_depth(&"<a></a>".repeat(10_000), 1).is_ok());
    }

    #[test]
    fn a_deep_document_is_refused_with_the_line_and_a_shallow_one_passes() {
        let deep = format!("<robot>\n{}{}</robot>", "<a>\n".repeat(100_000), "</a>".repeat(100_000));
        let e = check_depth(&deep, MAX_XML_DEPTH).unwrap_err();
        assert_eq!(e.line, MAX_XML_DEPTH + 1);
        let ok = format!("{}{}", "<a>".repeat(MAX_XML_DEPTH), "</a>".repeat(MAX_XML_DEPTH));
        assert!(check_depth(&ok, MAX_XML_DEPTH).is_ok());
        // Unterminated constructs end the scan without a panic.
        for t in ["<", "<!--", "<![CDATA[", "<?", "<!", "</", "<a b='", "<a", "<a/"] {
            let _ = check_depth(t, 1);
        }
    }
}
