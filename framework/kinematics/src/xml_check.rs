//! Checks of a URDF's text before urdf-rs reads it: the size limits, and XML well-formedness with
//! the line and column of the first fault (urdf-rs's XML reader says only "No elements found" for
//! an element that is never closed).
//!
//! The limits are far above any real robot (the in-tree ones have under 60 links and 10 kB of
//! text) and keep a hostile or generated file from holding the loader for minutes.

use quick_xml::Reader;
use quick_xml::events::Event;

use super::error::KinematicsError;

/// Largest URDF text accepted, in bytes (32 MiB).
pub const MAX_URDF_BYTES: usize = 32 << 20;

/// Most `<link>` elements a URDF may have.
pub const MAX_URDF_LINKS: usize = 100_000;

/// Most `<joint>` elements a URDF may have.
pub const MAX_URDF_JOINTS: usize = 100_000;

/// 1-based line and column (in characters) of byte `offset` of `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

fn too_large(source: &str, what: &str, limit: usize, actual: String) -> KinematicsError {
    KinematicsError::TooLarge {
        source_name: source.to_owned(),
        what: what.to_owned(),
        limit,
        actual,
    }
}

/// Fails when `len` bytes exceed [`MAX_URDF_BYTES`] (checked before a file is read).
pub(crate) fn check_size(len: u64, source: &str) -> Result<(), KinematicsError> {
    if len > MAX_URDF_BYTES as u64 {
        return Err(too_large(source, "bytes", MAX_URDF_BYTES, len.to_string()));
    }
    Ok(())
}

/// Checks that `text` is within the size limits and is well-formed XML, naming the line and
/// column of the first fault.
pub(crate) fn check_text(text: &str, source: &str) -> Result<(), KinematicsError> {
    check_size(text.len() as u64, source)?;
    let parse_error = |offset: u64, message: String| {
        let (line, column) = line_column(text, offset as usize);
        KinematicsError::Parse {
            source_name: source.to_owned(),
            message: format!("line {line}, column {column}: {message}"),
        }
    };
    let mut reader = Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    // Open elements: name and the offset of their `<`.
    let mut open: Vec<(String, u64)> = Vec::new();
    let (mut links, mut joints, mut roots) = (0usize, 0usize, 0usize);
    loop {
        let before = reader.buffer_position();
        let event = reader
            .read_event()
            .map_err(|e| parse_error(reader.error_position(), e.to_string()))?;
        let (name, empty) = match &event {
            Event::Start(e) => (e.name(), false),
            Event::Empty(e) => (e.name(), true),
            Event::End(_) => {
                open.pop();
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = String::from_utf8_lossy(name.as_ref()).into_owned();
        match open.len() {
            0 => roots += 1,
            1 if name == "link" => links += 1,
            1 if name == "joint" => joints += 1,
            _ => {}
        }
        if roots > 1 {
            return Err(parse_error(
                before,
                format!("a second root element `<{name}>` (a URDF has one `<robot>`)"),
            ));
        }
        if links > MAX_URDF_LINKS {
            return Err(too_large(
                source,
                "<link> elements",
                MAX_URDF_LINKS,
                format!("over {MAX_URDF_LINKS}"),
            ));
        }
        if joints > MAX_URDF_JOINTS {
            return Err(too_large(
                source,
                "<joint> elements",
                MAX_URDF_JOINTS,
                format!("over {MAX_URDF_JOINTS}"),
            ));
        }
        if !empty {
            open.push((name, before));
        }
    }
    if let Some((name, at)) = open.last() {
        let (line, column) = line_column(text, *at as usize);
        return Err(parse_error(
            text.len() as u64,
            format!(
                "the text ends inside `<{name}>` opened at line {line}, column {column} \
                 (expected `</{name}>`)"
            ),
        ));
    }
    if roots == 0 {
        return Err(parse_error(
            text.len() as u64,
            "no XML element found (expected `<robot name=\"…\">`)".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        check_text(text, "t.urdf").unwrap_err().to_string()
    }

    #[test]
    fn positions_are_lines_and_columns() {
        assert_eq!(line_column("ab\ncdé\nf", 0), (1, 1));
        assert_eq!(line_column("ab\ncdé\nf", 3), (2, 1));
        assert_eq!(line_column("ab\ncdé\nf", 7), (2, 4));
        assert_eq!(line_column("ab\ncdé\nf", 8), (3, 1));
    }

    #[test]
    fn unclosed_and_mismatched_elements_are_named_with_their_position() {
        let e = err("<robot name='x'>\n  <link name='a'>\n");
        assert!(e.contains("t.urdf"), "{e}");
        assert!(
            e.contains("`<link>` opened at line 2, column 3") && e.contains("`</link>`"),
            "{e}"
        );
        let e = err("<robot name='x'>\n<link name='a'></joint>\n</robot>");
        assert!(e.contains("line 2") && e.contains("link"), "{e}");
        let e = err("<robot name='x'><link name='a/></robot>");
        assert!(e.contains("line 1"), "{e}");
        let e = err("");
        assert!(e.contains("no XML element") && e.contains("<robot"), "{e}");
        assert!(check_text("<robot name='x'><link name='a'/></robot>", "t").is_ok());
    }

    #[test]
    fn counts_beyond_the_limits_are_refused() {
        let mut s = String::from("<robot name='x'>");
        for i in 0..=MAX_URDF_LINKS {
            s.push_str(&format!("<link name='l{i}'/>"));
        }
        s.push_str("</robot>");
        let e = err(&s);
        assert!(
            e.contains("t.urdf") && e.contains("100000 <link> elements"),
            "{e}"
        );
        let e = check_size(MAX_URDF_BYTES as u64 + 1, "big.urdf")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("big.urdf") && e.contains("33554433 bytes (the limit is 33554432)"),
            "{e}"
        );
    }
}
