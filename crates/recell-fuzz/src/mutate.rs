//! Structure-aware mutators: they change what a parser reads (numbers,
//! lines, rows, quoted strings, nesting, record and chunk lengths, image
//! dimensions, sequence lengths) rather than random bytes only, so that most
//! cases get past the syntax and reach the checks of every field.

use rand::Rng;
use rand::seq::IndexedRandom;

/// How a target's input is built, which picks the mutations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// TOML text.
    Toml,
    /// CSV text.
    Csv,
    /// XML text (URDF).
    Xml,
    /// A PNG image (chunks with CRCs, fixed after a change).
    Png,
    /// A JPEG image (segments, start-of-frame dimensions).
    Jpeg,
    /// An MCAP recording (opcode + u64 length records).
    Mcap,
    /// A CDR payload (u32 sequence and string lengths, f64 values).
    Cdr,
    /// An XLSX workbook: its XML parts are mutated as text inside the zip
    /// container, which is rebuilt (deflated or stored); or the container's bytes.
    Xlsx,
    /// YAML text (OpenCV `FileStorage` files).
    Yaml,
    /// JSON text.
    Json,
}

/// Largest input a mutation may produce, bytes.
pub const MAX_LEN: usize = 1 << 18;

/// Numbers that break parsers and models: extremes, non-finite values,
/// integer limits and sizes just past them.
pub const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "0.5",
    "1e308",
    "-1e308",
    "1e-320",
    "-1e-320",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "+inf",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "4294967296",
    "4294967295",
    "2147483648",
    "65536",
    "1e16",
    "1e6",
    "1e9",
    "100000000",
    "1e-9",
];

/// Byte strings that break syntax: invalid UTF-8, quotes, brackets, separators.
const TOKENS: &[&[u8]] = &[
    b"\xff",
    b"\xc3",
    b"\xe2\x82",
    b"\"",
    b"'",
    b"[",
    b"]",
    b"[[",
    b"]]",
    b"{",
    b"}",
    b"=",
    b",",
    b";",
    b"\n",
    b"\r\n",
    b"#",
    b"<",
    b">",
    b"/>",
    b"</",
    b"<!--",
    b"\0",
    b"\t",
    b" ",
    b"\"\"\"",
    b"\\",
];

/// One mutated case made from `seed` (one to four mutations stacked).
pub fn mutate(rng: &mut impl Rng, seed: &[u8], format: Format) -> Vec<u8> {
    let mut data = Vec::new();
    mutate_into(rng, seed, format, &mut data);
    data
}

/// [`mutate`] into `data`, whose allocation is reused from case to case.
pub fn mutate_into(rng: &mut impl Rng, seed: &[u8], format: Format, data: &mut Vec<u8>) {
    data.clear();
    data.extend_from_slice(seed);
    for _ in 0..rng.random_range(1..=4) {
        match format {
            Format::Toml | Format::Csv | Format::Xml | Format::Yaml | Format::Json => text_mutation(rng, data, format),
            Format::Png if rng.random_bool(0.7) => png_mutation(rng, data),
            Format::Jpeg if rng.random_bool(0.6) => jpeg_mutation(rng, data),
            Format::Mcap if rng.random_bool(0.7) => mcap_mutation(rng, data),
            Format::Cdr if rng.random_bool(0.7) => cdr_mutation(rng, data),
            Format::Xlsx if rng.random_bool(0.8) => xlsx_mutation(rng, data),
            _ => byte_mutation(rng, data),
        }
        data.truncate(MAX_LEN);
    }
}

/// XLSX: one XML part (the sheet and the shared strings most often) gets a
/// text mutation, and the container is rebuilt around it, deflated or
/// stored, so that the spreadsheet reader sees well-formed zip around bad
/// cells, rows, references and strings.
fn xlsx_mutation(rng: &mut impl Rng, data: &mut Vec<u8>) {
    use std::io::{Read, Write};
    let read = |data: &[u8]| -> Option<Vec<(String, Vec<u8>)>> {
        let mut archive = zip::ZipArchive::new(std::io::Cursor::new(data)).ok()?;
        let mut parts = Vec::with_capacity(archive.len());
        for i in 0..archive.len() {
            let mut entry = archive.by_index(i).ok()?;
            let name = entry.name().to_string();
            let mut bytes = Vec::new();
            (&mut entry).take(MAX_LEN as u64).read_to_end(&mut bytes).ok()?;
            parts.push((name, bytes));
        }
        Some(parts)
    };
    let Some(mut parts) = read(data) else { return byte_mutation(rng, data) };
    let xml: Vec<usize> =
        (0..parts.len()).filter(|&i| parts[i].0.ends_with(".xml") || parts[i].0.ends_with(".rels")).collect();
    let cells: Vec<usize> = xml
        .iter()
        .copied()
        .filter(|&i| parts[i].0.contains("sheet1") || parts[i].0.contains("sharedStrings"))
        .collect();
    let pick = if !cells.is_empty() && rng.random_bool(0.7) { cells.choose(rng) } else { xml.choose(rng) };
    let Some(&k) = pick else { return byte_mutation(rng, data) };
    text_mutation(rng, &mut parts[k].1, Format::Xml);
    // Mostly stored: deflating every case would cost more than reading it.
    let options = if rng.random_bool(0.2) {
        zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .compression_level(Some(1))
    } else {
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored)
    };
    let mut out = zip::ZipWriter::new(std::io::Cursor::new(Vec::with_capacity(data.len() * 2)));
    for (name, bytes) in &parts {
        if out.start_file(name.as_str(), options).is_err() || out.write_all(bytes).is_err() {
            return byte_mutation(rng, data);
        }
    }
    match out.finish() {
        Ok(c) => *data = c.into_inner(),
        Err(_) => byte_mutation(rng, data),
    }
}

/// Spans of number-like tokens (`-1.5e3`, `42`, `nan`, `inf`).
fn number_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        let starts = c.is_ascii_digit()
            || ((c == b'-' || c == b'+' || c == b'.') && text.get(i + 1).is_some_and(u8::is_ascii_digit));
        let word = text[i..].starts_with(b"nan") || text[i..].starts_with(b"inf");
        let after_ident = i > 0 && (text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_');
        if (starts || word) && !after_ident {
            let mut j = i + 1;
            while j < text.len() && (text[j].is_ascii_alphanumeric() || matches!(text[j], b'.' | b'-' | b'+' | b'_')) {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn line_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &c) in text.iter().enumerate() {
        if c == b'\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < text.len() {
        out.push((start, text.len()));
    }
    out
}

fn random_number(rng: &mut impl Rng) -> String {
    let mantissa: f64 = rng.random_range(-10.0..10.0);
    let exp: i32 = rng.random_range(-12..=20);
    let v = mantissa * 10f64.powi(exp);
    if rng.random_bool(0.3) { format!("{}", v.round() as i64) } else { format!("{v}") }
}

fn splice(data: &mut Vec<u8>, (a, b): (usize, usize), with: &[u8]) {
    data.splice(a..b, with.iter().copied());
}

fn text_mutation(rng: &mut impl Rng, data: &mut Vec<u8>, format: Format) {
    // The kind first, so that the spans are only found when it needs them
    // (finding them is a pass over the whole input).
    let kind = rng.random_range(0..12);
    let numbers = if kind <= 3 { number_spans(data) } else { Vec::new() };
    let lines = if matches!(kind, 4..=6 | 10 | 11) { line_spans(data) } else { Vec::new() };
    match kind {
        // A number becomes an extreme.
        0..=2 if !numbers.is_empty() => {
            let span = *numbers.choose(rng).unwrap_or(&(0, 0));
            let with = NUMBERS.choose(rng).copied().unwrap_or("0");
            splice(data, span, with.as_bytes());
        }
        // A number becomes another magnitude.
        3 if !numbers.is_empty() => {
            let span = *numbers.choose(rng).unwrap_or(&(0, 0));
            splice(data, span, random_number(rng).as_bytes());
        }
        // A line goes, or is repeated, or two lines swap.
        4 if !lines.is_empty() => {
            let span = *lines.choose(rng).unwrap_or(&(0, 0));
            splice(data, span, &[]);
        }
        5 if !lines.is_empty() => {
            // Repeat a block of lines (rows, tables) up to 64 times.
            let i = rng.random_range(0..lines.len());
            let j = rng.random_range(i..lines.len().min(i + 8));
            let block = data[lines[i].0..lines[j].1].to_vec();
            let times = if rng.random_bool(0.8) { 1 } else { rng.random_range(2..=64) };
            let at = lines[j].1;
            let copies: Vec<u8> = block.iter().copied().cycle().take(block.len() * times).collect();
            splice(data, (at, at), &copies);
        }
        6 if lines.len() >= 2 => {
            let (i, j) = (rng.random_range(0..lines.len()), rng.random_range(0..lines.len()));
            let (a, b) = (lines[i.min(j)], lines[i.max(j)]);
            if a != b {
                let (la, lb) = (data[a.0..a.1].to_vec(), data[b.0..b.1].to_vec());
                splice(data, b, &la);
                splice(data, a, &lb);
            }
        }
        // Cut the file short.
        7 if !data.is_empty() => {
            let at = rng.random_range(0..data.len());
            data.truncate(at);
        }
        // A syntax token or an invalid byte somewhere.
        8 => {
            let at = rng.random_range(0..=data.len());
            let t = TOKENS.choose(rng).copied().unwrap_or(b"\xff");
            splice(data, (at, at), t);
        }
        // A quoted string changes: empty, long, a number, a path.
        9 => {
            let quotes: Vec<usize> = data.iter().enumerate().filter(|(_, c)| **c == b'"').map(|(i, _)| i).collect();
            if quotes.len() >= 2 {
                let k = rng.random_range(0..quotes.len() - 1);
                let (a, b) = (quotes[k] + 1, quotes[k + 1]);
                let with: Vec<u8> = match rng.random_range(0..5) {
                    0 => Vec::new(),
                    1 => vec![b'x'; rng.random_range(100..5000)],
                    2 => NUMBERS.choose(rng).copied().unwrap_or("0").as_bytes().to_vec(),
                    3 => b"/nonexistent/file.csv".to_vec(),
                    _ => b"bundled".to_vec(),
                };
                splice(data, (a, b), &with);
            }
        }
        // Format-specific: deep XML nesting, a CSV cell or an extra column.
        10 if format == Format::Xml => {
            let tags: Vec<usize> =
                data.windows(2).enumerate().filter(|(_, w)| w == b"<l" || w == b"<j").map(|(i, _)| i).collect();
            let at = tags.choose(rng).copied().unwrap_or(0);
            let depth = if rng.random_bool(0.9) { rng.random_range(1..100) } else { rng.random_range(100..20_000) };
            let open: Vec<u8> = b"<link name=\"n\">".iter().copied().cycle().take(15 * depth).collect();
            splice(data, (at, at), &open);
        }
        10 | 11 if format == Format::Csv && !lines.is_empty() => {
            let span = *lines.choose(rng).unwrap_or(&(0, 0));
            let line = data[span.0..span.1].to_vec();
            let mut cells: Vec<Vec<u8>> = line.split(|c| *c == b',').map(<[u8]>::to_vec).collect();
            let k = rng.random_range(0..cells.len());
            match rng.random_range(0..3) {
                0 => cells[k] = NUMBERS.choose(rng).copied().unwrap_or("0").as_bytes().to_vec(),
                1 => cells.insert(k, b"extra".to_vec()),
                _ => {
                    cells.remove(k);
                }
            }
            let mut joined = cells.join(&b","[..]);
            if line.ends_with(b"\n") && !joined.ends_with(b"\n") {
                joined.push(b'\n');
            }
            splice(data, span, &joined);
        }
        _ => byte_mutation(rng, data),
    }
}

const U32S: [u32; 8] = [0, 1, 2, 0x7f, 0x7fff_ffff, 0x8000_0000, 0xffff_ffff, 0x0010_0000];
const U64S: [u64; 7] = [0, 1, 0x7fff_ffff_ffff_ffff, u64::MAX, u64::MAX - 8, 1 << 32, 1 << 40];

/// Plain byte-level changes.
fn byte_mutation(rng: &mut impl Rng, data: &mut Vec<u8>) {
    if data.is_empty() {
        data.push(rng.random());
        return;
    }
    let i = rng.random_range(0..data.len());
    match rng.random_range(0..8) {
        0 => data[i] ^= 1 << rng.random_range(0..8),
        1 => data[i] = *[0u8, 1, 0x7f, 0x80, 0xff].choose(rng).unwrap_or(&0),
        2 => {
            let v = U32S.choose(rng).copied().unwrap_or(0).to_le_bytes();
            let end = (i + 4).min(data.len());
            data[i..end].copy_from_slice(&v[..end - i]);
        }
        3 => {
            let v = U64S.choose(rng).copied().unwrap_or(0).to_le_bytes();
            let end = (i + 8).min(data.len());
            data[i..end].copy_from_slice(&v[..end - i]);
        }
        4 => data.truncate(i),
        5 => {
            let j = rng.random_range(i..data.len().min(i + 256) + 1).min(data.len());
            data.drain(i..j);
        }
        6 => {
            let j = rng.random_range(i..data.len().min(i + 256) + 1).min(data.len());
            let copy = data[i..j].to_vec();
            data.splice(i..i, copy);
        }
        _ => {
            let n = rng.random_range(1..16);
            let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            data.splice(i..i, bytes);
        }
    }
}

/// PNG: a chunk's length, or IHDR's width, height, depth or colour type,
/// or a chunk's data, with the chunk's CRC made right again so the decoder
/// reads on.
fn png_mutation(rng: &mut impl Rng, data: &mut [u8]) {
    let mut chunks = Vec::new();
    let mut at = 8;
    while at + 12 <= data.len() {
        let len = u32::from_be_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]]) as usize;
        if at + 12 + len > data.len() {
            break;
        }
        chunks.push((at, len));
        at += 12 + len;
    }
    let Some(&(at, len)) = chunks.choose(rng) else { return };
    let body = at + 8;
    match rng.random_range(0..4) {
        0 => data[at..at + 4].copy_from_slice(&U32S.choose(rng).copied().unwrap_or(0).to_be_bytes()),
        1 if &data[at + 4..at + 8] == b"IHDR" && len >= 13 => {
            let k = rng.random_range(0..2) * 4;
            let v = *[0u32, 1, 65_535, 1 << 20, 0x7fff_ffff, 0xffff_ffff].choose(rng).unwrap_or(&0);
            data[body + k..body + k + 4].copy_from_slice(&v.to_be_bytes());
        }
        2 if &data[at + 4..at + 8] == b"IHDR" && len >= 13 => {
            data[body + 8 + rng.random_range(0..5)] = *[0u8, 1, 2, 3, 4, 6, 8, 16, 255].choose(rng).unwrap_or(&0);
        }
        _ if len > 0 => data[body + rng.random_range(0..len)] ^= 1 << rng.random_range(0..8),
        _ => {}
    }
    if at + 12 + len <= data.len() {
        let crc = crc32fast::hash(&data[at + 4..at + 8 + len]);
        data[at + 8 + len..at + 12 + len].copy_from_slice(&crc.to_be_bytes());
    }
}

/// JPEG: the frame's height or width, a component count, or a segment length.
fn jpeg_mutation(rng: &mut impl Rng, data: &mut [u8]) {
    let markers: Vec<usize> = (0..data.len().saturating_sub(9))
        .filter(|&i| data[i] == 0xff && (0xc0..=0xfe).contains(&data[i + 1]))
        .collect();
    let Some(&m) = markers.choose(rng) else { return };
    let sof = matches!(data[m + 1], 0xc0..=0xc3);
    match rng.random_range(0..3) {
        0 if sof => {
            let k = m + 5 + 2 * rng.random_range(0..2);
            let v = *[0u16, 1, 2, 0x7fff, 0xffff, 8192].choose(rng).unwrap_or(&0);
            data[k..k + 2].copy_from_slice(&v.to_be_bytes());
        }
        1 if sof => data[m + 9] = *[0u8, 1, 3, 4, 255].choose(rng).unwrap_or(&0),
        _ => {
            let v = *[0u16, 1, 2, 0xffff, 0x8000].choose(rng).unwrap_or(&0);
            data[m + 2..m + 4].copy_from_slice(&v.to_be_bytes());
        }
    }
}

/// MCAP: a record's length (up to 2⁶⁴ − 1), a repeated or dropped record,
/// or a change inside one record.
fn mcap_mutation(rng: &mut impl Rng, data: &mut Vec<u8>) {
    let mut records = Vec::new();
    let mut at = 8;
    while at + 9 <= data.len() {
        let len = u64::from_le_bytes(data[at + 1..at + 9].try_into().unwrap_or([0; 8]));
        let Some(end) = usize::try_from(len).ok().and_then(|l| (at + 9).checked_add(l)) else { break };
        if end > data.len() {
            break;
        }
        records.push((at, end));
        at = end;
    }
    let Some(&(a, b)) = records.choose(rng) else { return byte_mutation(rng, data) };
    match rng.random_range(0..4) {
        0 => data[a + 1..a + 9].copy_from_slice(&U64S.choose(rng).copied().unwrap_or(0).to_le_bytes()),
        1 => {
            let copy = data[a..b].to_vec();
            data.splice(b..b, copy);
        }
        2 => {
            data.drain(a..b);
        }
        _ if b > a + 9 => {
            // Inside the record: string and map lengths are u32 prefixes.
            let i = rng.random_range(a + 9..b);
            let v = U32S.choose(rng).copied().unwrap_or(0).to_le_bytes();
            let end = (i + 4).min(b);
            data[i..end].copy_from_slice(&v[..end - i]);
        }
        _ => {}
    }
}

/// CDR: a u32 length at a 4-aligned offset, or a non-finite f64 at an
/// 8-aligned one (the first byte selects the message type and is kept).
fn cdr_mutation(rng: &mut impl Rng, data: &mut [u8]) {
    if data.len() < 9 {
        return;
    }
    if rng.random_bool(0.6) {
        let i = 1 + 4 * rng.random_range(0..(data.len() - 1) / 4);
        let v = U32S.choose(rng).copied().unwrap_or(0).to_le_bytes();
        let end = (i + 4).min(data.len());
        data[i..end].copy_from_slice(&v[..end - i]);
    } else {
        let i = 1 + 8 * rng.random_range(0..(data.len() - 1) / 8);
        let v = [f64::NAN, f64::INFINITY, -1e308, 1e308, 0.0].choose(rng).copied().unwrap_or(0.0).to_le_bytes();
        let end = (i + 8).min(data.len());
        data[i..end].copy_from_slice(&v[..end - i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn numbers_are_found_as_tokens_not_inside_names() {
        let spans = number_spans(b"rate_hz = 30.0\nstart = [-1.5e3, 2]\nq1 = nan\n");
        let found: Vec<&[u8]> =
            spans.iter().map(|&(a, b)| &b"rate_hz = 30.0\nstart = [-1.5e3, 2]\nq1 = nan\n"[a..b]).collect();
        assert_eq!(found, vec![&b"30.0"[..], b"-1.5e3", b"2", b"nan"]);
    }

    #[test]
    fn text_mutations_change_numbers_to_extremes() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let seed = b"a = 1.0\nb = 2.0\n";
        let extremes = (0..2000)
            .map(|_| mutate(&mut rng, seed, Format::Toml))
            .filter(|m| NUMBERS.iter().any(|n| m.windows(n.len()).any(|w| w == n.as_bytes()) && n.len() > 3))
            .count();
        assert!(extremes > 200, "{extremes} of 2000 cases carry an extreme number");
    }

    #[test]
    fn png_mutations_keep_chunk_crcs_valid() {
        let mut png = Vec::new();
        image::GrayImage::from_pixel(8, 8, image::Luma([7u8]))
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let mut chunks = Vec::new();
        let mut at = 8;
        while at + 12 <= png.len() {
            let len = u32::from_be_bytes(png[at..at + 4].try_into().unwrap()) as usize;
            chunks.push((at, len));
            at += 12 + len;
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        let mut changed = 0;
        for _ in 0..300 {
            let mut m = png.clone();
            png_mutation(&mut rng, &mut m);
            changed += usize::from(m != png);
            // Every chunk whose length was left alone has a CRC that matches its type and data.
            for &(at, len) in &chunks {
                if u32::from_be_bytes(m[at..at + 4].try_into().unwrap()) as usize == len {
                    let crc = u32::from_be_bytes(m[at + 8 + len..at + 12 + len].try_into().unwrap());
                    assert_eq!(crc, crc32fast::hash(&m[at + 4..at + 8 + len]));
                }
            }
        }
        assert!(changed > 150, "{changed} of 300 mutations changed the image");
    }
}
