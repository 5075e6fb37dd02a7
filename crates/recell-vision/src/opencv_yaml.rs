//! A reader for the YAML that OpenCV's `cv::FileStorage` writes.
//!
//! OpenCV writes a small, regular subset of YAML: a `%YAML:1.0` (OpenCV 3
//! and 4) or `%YAML 1.2` (OpenCV 5) directive that general YAML parsers
//! refuse, an optional `---`, then block mappings indented by three spaces,
//! plain or double-quoted scalars, flow sequences (`[ 1, 2, 3 ]`, possibly
//! over several lines) and `!!opencv-matrix` tags. This module reads exactly
//! that and keeps each key's line, so that a bad value can be reported as
//! "line 7: marker_3: …". Anything outside the subset (block sequences,
//! anchors, multi-document files) is refused with its line. A key repeated
//! in one mapping is kept twice; [`get`] returns the first, as OpenCV does
//! (`ArucoDetector::write` writes `errorCorrectionRate` twice).

use crate::VisionError;

/// A value in the file.
#[derive(Debug, Clone, PartialEq)]
pub enum Node {
    /// A scalar as written, quotes removed.
    Scalar(String),
    /// A flow sequence of scalars.
    Seq(Vec<String>),
    /// A block mapping, in file order.
    Map(Vec<Entry>),
}

/// One `key: value` of a mapping.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The key.
    pub key: String,
    /// The 1-based line the key is on.
    pub line: usize,
    /// The value.
    pub value: Node,
}

fn syntax(line: usize, reason: impl Into<String>) -> VisionError {
    VisionError::FileField { line, field: String::new(), reason: reason.into() }
}

/// Parses a FileStorage YAML text into its top-level mapping.
pub fn parse(text: &str) -> Result<Vec<Entry>, VisionError> {
    // Logical lines: (line number, indent, content without comment).
    let mut lines: Vec<(usize, usize, String)> = Vec::new();
    let mut seen_content = false;
    let mut pending_flow: Option<(usize, usize, String)> = None;
    for (i, raw) in text.lines().enumerate() {
        let number = i + 1;
        let content = strip_comment(raw);
        if let Some((n, indent, mut acc)) = pending_flow.take() {
            acc.push(' ');
            acc.push_str(content.trim());
            if acc.contains(']') {
                lines.push((n, indent, acc));
            } else {
                pending_flow = Some((n, indent, acc));
            }
            continue;
        }
        let trimmed = content.trim_end();
        if trimmed.trim().is_empty() {
            continue;
        }
        if !seen_content && (trimmed.starts_with("%YAML") || trimmed == "---") {
            continue;
        }
        if trimmed == "---" || trimmed == "..." {
            if trimmed == "..." {
                break;
            }
            return Err(syntax(number, "a second YAML document ('---'); one document per file is read"));
        }
        if trimmed.starts_with('%') {
            return Err(syntax(number, format!("unexpected directive '{trimmed}'")));
        }
        if trimmed[..trimmed.len() - trimmed.trim_start().len()].contains('\t') {
            return Err(syntax(number, "indentation with a tab"));
        }
        seen_content = true;
        let indent = trimmed.len() - trimmed.trim_start().len();
        let body = trimmed.trim_start().to_string();
        if body.contains('[') && !body.contains(']') {
            pending_flow = Some((number, indent, body));
        } else {
            lines.push((number, indent, body));
        }
    }
    if let Some((n, _, _)) = pending_flow {
        return Err(syntax(n, "a '[' sequence that is never closed with ']'"));
    }
    let mut pos = 0;
    let top = parse_map(&lines, &mut pos, 0)?;
    if let Some((n, _, _)) = lines.get(pos) {
        return Err(syntax(*n, "indentation does not match any open mapping"));
    }
    Ok(top)
}

/// Parses the mapping whose keys sit at exactly `indent`.
fn parse_map(lines: &[(usize, usize, String)], pos: &mut usize, indent: usize) -> Result<Vec<Entry>, VisionError> {
    let mut out: Vec<Entry> = Vec::new();
    while let Some((number, line_indent, body)) = lines.get(*pos) {
        let (number, line_indent) = (*number, *line_indent);
        if line_indent < indent {
            break;
        }
        if line_indent > indent {
            return Err(syntax(number, "unexpected indentation"));
        }
        if body.starts_with("- ") || body == "-" {
            return Err(syntax(number, "block sequences ('- item') are not part of what OpenCV writes"));
        }
        let (key, rest) =
            split_key(body).ok_or_else(|| syntax(number, format!("expected 'key: value', got '{body}'")))?;
        *pos += 1;
        let rest = strip_tag(rest.trim());
        let value = if rest.is_empty() {
            // A nested mapping on the following, deeper lines (or an empty value).
            match lines.get(*pos) {
                Some((_, deeper, _)) if *deeper > indent => Node::Map(parse_map(lines, pos, *deeper)?),
                _ => Node::Scalar(String::new()),
            }
        } else if rest.starts_with('[') {
            Node::Seq(parse_flow_seq(rest, number)?)
        } else if rest.starts_with('{') {
            if rest.trim() == "{}" {
                Node::Map(Vec::new())
            } else {
                return Err(syntax(number, "flow mappings ('{ a: 1 }') are not part of what OpenCV writes"));
            }
        } else {
            Node::Scalar(parse_scalar(rest, number)?)
        };
        out.push(Entry { key, line: number, value });
    }
    Ok(out)
}

/// Splits `key: rest` (the key possibly quoted).
fn split_key(body: &str) -> Option<(String, &str)> {
    if let Some(quoted) = body.strip_prefix('"') {
        let end = quoted.find('"')?;
        let rest = quoted[end + 1..].trim_start().strip_prefix(':')?;
        return Some((quoted[..end].to_string(), rest));
    }
    let colon = body.find(": ").or_else(|| body.strip_suffix(':').map(|k| k.len()))?;
    let key = body[..colon].trim();
    if key.is_empty() {
        return None;
    }
    Some((key.to_string(), &body[colon + 1..]))
}

/// Drops a `!!opencv-matrix`-style tag in front of a value.
fn strip_tag(rest: &str) -> &str {
    if rest.starts_with("!!") { rest.find(' ').map_or("", |i| rest[i..].trim_start()) } else { rest }
}

fn parse_scalar(text: &str, line: usize) -> Result<String, VisionError> {
    let text = text.trim();
    if let Some(inner) = text.strip_prefix('"') {
        let mut out = String::new();
        let mut chars = inner.chars();
        while let Some(c) = chars.next() {
            match c {
                '"' => {
                    if !chars.as_str().trim().is_empty() {
                        return Err(syntax(line, "text after the closing quote"));
                    }
                    return Ok(out);
                }
                '\\' => match chars.next() {
                    Some('n') => out.push('\n'),
                    Some('t') => out.push('\t'),
                    Some('"') => out.push('"'),
                    Some('\\') => out.push('\\'),
                    Some(other) => return Err(syntax(line, format!("unknown escape '\\{other}'"))),
                    None => return Err(syntax(line, "a string ending in '\\'")),
                },
                c => out.push(c),
            }
        }
        return Err(syntax(line, "a string without its closing '\"'"));
    }
    if let Some(inner) = text.strip_prefix('\'') {
        return inner
            .strip_suffix('\'')
            .map(|s| s.replace("''", "'"))
            .ok_or_else(|| syntax(line, "a string without its closing \"'\""));
    }
    if text.starts_with('&') || text.starts_with('*') {
        return Err(syntax(line, "YAML anchors and aliases are not part of what OpenCV writes"));
    }
    Ok(text.to_string())
}

fn parse_flow_seq(text: &str, line: usize) -> Result<Vec<String>, VisionError> {
    let inner = text
        .trim()
        .strip_prefix('[')
        .and_then(|s| s.strip_suffix(']'))
        .ok_or_else(|| syntax(line, "a sequence must be written '[ a, b, … ]'"))?;
    if inner.trim().is_empty() {
        return Ok(Vec::new());
    }
    inner.split(',').map(|item| parse_scalar(item, line)).collect()
}

/// Removes a `#` comment that is not inside quotes.
fn strip_comment(line: &str) -> &str {
    let mut in_double = false;
    let mut in_single = false;
    let mut prev = ' ';
    for (i, c) in line.char_indices() {
        match c {
            '"' if !in_single && prev != '\\' => in_double = !in_double,
            '\'' if !in_double => in_single = !in_single,
            '#' if !in_double && !in_single && (prev == ' ' || i == 0) => return &line[..i],
            _ => {}
        }
        prev = c;
    }
    line
}

/// Looks a key up in a mapping (the first, when it is repeated).
pub fn get<'a>(map: &'a [Entry], key: &str) -> Option<&'a Entry> {
    map.iter().find(|e| e.key == key)
}

/// A scalar value as an integer, or an error naming the field.
pub fn as_int(entry: &Entry) -> Result<i64, VisionError> {
    let text = scalar(entry)?;
    text.parse::<i64>().map_err(|_| field_error(entry, format!("'{text}' is not an integer")))
}

/// A scalar value as a real number (OpenCV's `.Inf`, `.Nan` and `7.` included).
pub fn as_f64(entry: &Entry) -> Result<f64, VisionError> {
    let text = scalar(entry)?;
    let value = match text.to_ascii_lowercase().as_str() {
        ".inf" | "+.inf" => Some(f64::INFINITY),
        "-.inf" => Some(f64::NEG_INFINITY),
        ".nan" => Some(f64::NAN),
        _ => text.parse::<f64>().ok(),
    };
    value.ok_or_else(|| field_error(entry, format!("'{text}' is not a number")))
}

/// A scalar value as a boolean: OpenCV writes `true`/`false` (5.x) or `1`/`0` (4.x).
pub fn as_bool(entry: &Entry) -> Result<bool, VisionError> {
    let text = scalar(entry)?;
    match text.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(field_error(entry, format!("'{text}' is not a boolean (true/false or 1/0)"))),
    }
}

/// The text of a scalar value, or an error naming the field.
pub fn scalar(entry: &Entry) -> Result<&str, VisionError> {
    match &entry.value {
        Node::Scalar(s) => Ok(s),
        Node::Seq(_) => Err(field_error(entry, "is a sequence, expected a single value".into())),
        Node::Map(_) => Err(field_error(entry, "is a mapping, expected a single value".into())),
    }
}

/// An error about `entry`'s value.
pub fn field_error(entry: &Entry, reason: String) -> VisionError {
    VisionError::FileField { line: entry.line, field: entry.key.clone(), reason }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_what_filestorage_writes() {
        let text = "%YAML:1.0\n---\nname: \"0101\"\nn: 7.\nm:\n   a: 1\n   b: [ 1, 2,\n      3 ]\n   c: !!opencv-matrix\n      rows: 1\nlast: x # note\n";
        let top = parse(text).unwrap();
        assert_eq!(top.len(), 4);
        assert_eq!(top[0].value, Node::Scalar("0101".into()));
        assert_eq!(as_f64(&top[1]).unwrap(), 7.0);
        let Node::Map(m) = &top[2].value else { panic!("m is a mapping") };
        assert_eq!(m[1].value, Node::Seq(vec!["1".into(), "2".into(), "3".into()]));
        assert_eq!(m[1].line, 7);
        let Node::Map(c) = &m[2].value else { panic!("c is a mapping") };
        assert_eq!(as_int(&c[0]).unwrap(), 1);
        assert_eq!(top[3].value, Node::Scalar("x".into()));
        assert_eq!(top[3].line, 11);
    }

    #[test]
    fn refuses_what_it_does_not_read_with_the_line() {
        let cases = [
            ("a: \"open\n", 1, "closing"),
            ("a: 1\n  b: 2\n", 2, "indentation"),
            ("a:\n  - 1\n", 2, "block sequences"),
            ("a: [1, 2\n", 1, "never closed"),
            ("a: 1\n---\nb: 2\n", 2, "second YAML document"),
            ("just text\n", 1, "key: value"),
        ];
        for (text, line, words) in cases {
            match parse(text) {
                Err(VisionError::FileField { line: l, reason, .. }) => {
                    assert_eq!(l, line, "{text:?}");
                    assert!(reason.contains(words), "{text:?}: {reason}");
                }
                other => panic!("{text:?} gave {other:?}"),
            }
        }
    }

    #[test]
    fn typed_values_name_the_field() {
        let top = parse("k: abc\nb: 1\n").unwrap();
        let e = as_int(&top[0]).unwrap_err();
        assert_eq!(e.to_string(), "line 1: k: 'abc' is not an integer");
        assert!(as_bool(&top[1]).unwrap());
    }
}
