//! The text layer of the text readers (Zemax, Integra DDR): decoding (UTF-8 or Latin-1, BOM
//! and DOS end marks dropped), lines ended by LF, CRLF or CR, and a lazy tokenizer with line
//! numbers and checked numbers and counts.

use super::excerpt;
use crate::error::{BrdfError, Location, Result};
use crate::model::axis::MAX_KNOTS;
use crate::model::table::MAX_VALUE;
use std::borrow::Cow;

/// The text of a file's bytes: a UTF-8 BOM and trailing DOS end-of-file marks (0x1A) dropped;
/// bytes that are not UTF-8 read as Latin-1. (Also the mesh readers' text layer, as
/// `gonio_brdf::io::decode_text`.)
///
/// ```
/// use gonio_brdf::io::decode_text;
/// assert_eq!(decode_text(b"\xef\xbb\xbfv 1 2 3\n\x1a"), "v 1 2 3\n");
/// assert_eq!(decode_text(b"caf\xe9"), "café"); // Latin-1
/// ```
pub fn decode(bytes: &[u8]) -> Cow<'_, str> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    // DOS editors end a text with 0x1A; anywhere else it is a (bad) token.
    let end = bytes.len() - bytes.iter().rev().take_while(|&&b| b == 0x1a).count();
    let bytes = &bytes[..end];
    match std::str::from_utf8(bytes) {
        Ok(text) => Cow::Borrowed(text),
        Err(_) => Cow::Owned(bytes.iter().map(|&b| b as char).collect()),
    }
}

/// How a format marks comments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Comments {
    /// Zemax: a line whose first non-blank character is `#`.
    HashLines,
    /// Integra: from `;` to the end of the line.
    Semicolon,
}

impl Comments {
    /// The part of a line that is not comment.
    pub fn strip(self, line: &str) -> &str {
        match self {
            Comments::HashLines if line.trim_start().starts_with('#') => "",
            Comments::HashLines => line,
            Comments::Semicolon => line.split(';').next().unwrap_or(""),
        }
    }
}

/// One whitespace-separated token and its 1-based line.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tok<'a> {
    pub text: &'a str,
    pub line: usize,
}

/// The lines of a text, ended by LF, CRLF or a lone CR (old Mac files): [`lines`].
#[derive(Debug, Clone)]
pub struct Lines<'a>(Option<&'a str>);

impl<'a> Iterator for Lines<'a> {
    type Item = &'a str;
    fn next(&mut self) -> Option<&'a str> {
        let r = self.0?;
        match r.find(['\n', '\r']) {
            Some(p) => {
                let skip = if r[p..].starts_with("\r\n") { 2 } else { 1 };
                self.0 = Some(&r[p + skip..]).filter(|r| !r.is_empty());
                Some(&r[..p])
            }
            None => {
                self.0 = None;
                Some(r)
            }
        }
    }
}

/// The lines of `text`, each ended by LF, CRLF or a lone CR (old Mac files), as every text
/// reader splits them (`gonio_brdf::io::text_lines`).
///
/// ```
/// use gonio_brdf::io::text_lines;
/// let l: Vec<&str> = text_lines("a\r\nb\rc\n\nd").collect();
/// assert_eq!(l, ["a", "b", "c", "", "d"]);
/// ```
pub fn lines(text: &str) -> Lines<'_> {
    Lines(Some(text).filter(|t| !t.is_empty()))
}

/// The file's tokens, read one at a time (a file of millions of values is never held as a
/// token list), skipping comments.
pub(crate) struct Tokens<'a> {
    lines: Lines<'a>,
    line: std::str::SplitWhitespace<'a>,
    /// 1-based number of the line `line` comes from (the last line at the end).
    line_no: usize,
    peeked: Option<Tok<'a>>,
    comments: Comments,
}

pub(crate) fn err(line: usize, msg: impl Into<String>) -> BrdfError {
    BrdfError::Parse {
        at: Location {
            file: None,
            line: Some(line),
        },
        msg: msg.into(),
    }
}

impl<'a> Tokens<'a> {
    pub fn new(text: &'a str, comments: Comments) -> Self {
        Tokens {
            comments,
            lines: lines(text),
            line: "".split_whitespace(),
            line_no: 0,
            peeked: None,
        }
    }

    pub fn peek(&mut self) -> Option<Tok<'a>> {
        if self.peeked.is_none() {
            self.peeked = loop {
                if let Some(text) = self.line.next() {
                    break Some(Tok {
                        text,
                        line: self.line_no,
                    });
                }
                let l = self.lines.next()?;
                self.line_no += 1;
                self.line = self.comments.strip(l).split_whitespace();
            };
        }
        self.peeked
    }

    /// The line the reader is on: the next token's, or the file's last at the end.
    pub fn last_line(&mut self) -> usize {
        self.peek().map_or(self.line_no.max(1), |t| t.line)
    }

    /// Drop the token `peek` returned.
    pub fn bump(&mut self) {
        self.peeked = None;
    }

    pub fn next(&mut self, what: &str) -> Result<Tok<'a>> {
        let t = self.peek().ok_or_else(|| {
            err(
                self.line_no.max(1),
                format!("the file ends early, while reading {what}"),
            )
        })?;
        self.bump();
        Ok(t)
    }

    pub fn number(&mut self, what: &str) -> Result<(f64, usize)> {
        let t = self.next(what)?;
        let v: f64 = t.text.parse().map_err(|_| {
            err(
                t.line,
                format!("expected a number for {what}, found {}", excerpt(t.text)),
            )
        })?;
        if !v.is_finite() {
            return Err(err(
                t.line,
                format!("{what} is {}, not a finite number", excerpt(t.text)),
            ));
        }
        // Checked here, on the value's own line, rather than when the table is built.
        if v.abs() > MAX_VALUE as f64 {
            return Err(err(
                t.line,
                format!(
                    "{what} is {}: values lie within ±{MAX_VALUE:e}",
                    excerpt(t.text)
                ),
            ));
        }
        Ok((v, t.line))
    }

    pub fn count(&mut self, what: &str) -> Result<usize> {
        let t = self.next(what)?;
        let n: usize = t.text.parse().map_err(|_| {
            err(
                t.line,
                format!(
                    "expected a whole number for {what}, found {}",
                    excerpt(t.text)
                ),
            )
        })?;
        if n == 0 || n > MAX_KNOTS {
            return Err(err(
                t.line,
                format!("{what} is {n}; it must lie in 1..={MAX_KNOTS}"),
            ));
        }
        Ok(n)
    }

    pub fn word(&mut self, what: &str) -> Result<Tok<'a>> {
        self.next(what)
    }
}
