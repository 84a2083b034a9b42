//! A small seeded mutator: byte edits as libFuzzer makes them, plus the edits that reach past a
//! parser into the checks behind it (a number replaced by an extreme or non-finite one, a token
//! of the format inserted, a span duplicated or deleted).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Numbers that break ranges, casts, sizes and finiteness checks.
pub const EXTREME_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1",
    "2",
    "3",
    "nan",
    "inf",
    "-inf",
    "NaN",
    "1e308",
    "-1e308",
    "1e-320",
    "5e307",
    "0.0",
    "-0.0",
    "1e9",
    "65535",
    "65536",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999",
    "1.5",
    "0.5",
];

/// Tokens of TOML specs.
pub const TOML_TOKENS: &[&str] = &[
    "\n[camera]\n",
    "\n[scene]\n",
    "\n[[scene.objects]]\n",
    "\n[[expert.phase]]\n",
    "\n[success]\n",
    "\n[safety]\n",
    "\n[robot]\n",
    "\n[task]\n",
    "extends = \"franka_table.toml\"\n",
    "extends = \"../base/franka_table.toml\"\n",
    "= ",
    "[",
    "]",
    "{",
    "}",
    ",",
    "\"",
    "'''",
    "\n",
    "[]",
    "{}",
    "[nan, nan, nan]",
    "[inf, 0, 0]",
    "[1e308, 1e308, 1e308]",
    "[0, 0, 0]",
    "\"\"",
    "\"x\"",
    "true",
    "= [0.0, 0.0, 0.0, 0.0]",
    "width = 0\n",
    "count = 0\n",
    "name = \"\"\n",
];

/// Tokens of URDF (XML).
pub const URDF_TOKENS: &[&str] = &[
    "<",
    ">",
    "/>",
    "</",
    "\"",
    "=",
    "<link name=\"x\"/>",
    "<link name=\"panda_link0\"/>",
    "<joint name=\"j\" type=\"revolute\"><parent link=\"x\"/><child link=\"y\"/><limit lower=\"1\" upper=\"-1\" effort=\"1\" velocity=\"1\"/></joint>",
    "<joint name=\"j\" type=\"fixed\"><parent link=\"y\"/><child link=\"x\"/></joint>",
    "type=\"continuous\"",
    "type=\"prismatic\"",
    "type=\"floating\"",
    "type=\"planar\"",
    "type=\"unknown\"",
    "xyz=\"nan 0 0\"",
    "rpy=\"1e308 inf 0\"",
    "xyz=\"0 0\"",
    "<axis xyz=\"0 0 0\"/>",
    "<mimic joint=\"j\" multiplier=\"nan\"/>",
    "<limit lower=\"nan\" upper=\"inf\" effort=\"-1\" velocity=\"0\"/>",
    "<box size=\"-1 0 nan\"/>",
    "<cylinder radius=\"0\" length=\"-1\"/>",
    "<sphere radius=\"inf\"/>",
    "<mesh filename=\"/nonexistent.stl\"/>",
    "&amp;",
    "&bogus;",
    "<!--",
    "-->",
    "<![CDATA[",
    "]]>",
    "<?xml version=\"1.0\"?>",
    "<!DOCTYPE robot [<!ENTITY a \"aaaaaaaa\">]>",
];

/// Tokens of JSON (dataset `meta.json`, checkpoint metadata, safetensors headers).
pub const JSON_TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "\"",
    "null",
    "true",
    "false",
    "[]",
    "{}",
    "\"\"",
    "-",
    "1e400",
    "\"F32\"",
    "\"U8\"",
    "\"F64\"",
    "\"U16\"",
    "\"I64\"",
    "\"shape\"",
    "\"data_offsets\"",
    "\"dtype\"",
];

/// A seeded mutator.
#[derive(Debug)]
pub struct Mutator {
    rng: ChaCha8Rng,
    tokens: &'static [&'static str],
}

impl Mutator {
    /// A mutator seeded by `seed` that inserts the format's `tokens`.
    pub fn new(seed: u64, tokens: &'static [&'static str]) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            tokens,
        }
    }

    /// A number in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            self.rng.random_range(0..n)
        }
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.rng.random_bool(p)
    }

    /// `input` with 1 to 4 mutations.
    pub fn mutate(&mut self, input: &[u8]) -> Vec<u8> {
        let mut out = input.to_vec();
        let edits = 1 + self.below(4);
        for _ in 0..edits {
            self.edit(&mut out);
        }
        out
    }

    /// One mutation, in place.
    pub fn edit(&mut self, data: &mut Vec<u8>) {
        let len = data.len();
        match self.below(10) {
            // A number becomes an extreme one (the most productive edit for text formats).
            0..=2 => {
                let numbers = number_spans(data);
                if numbers.is_empty() {
                    self.insert_token(data);
                } else {
                    let (start, end) = numbers[self.below(numbers.len())];
                    let n = EXTREME_NUMBERS[self.below(EXTREME_NUMBERS.len())];
                    data.splice(start..end, n.bytes());
                }
            }
            3 => self.insert_token(data),
            4 if len > 0 => {
                let i = self.below(len);
                data[i] ^= 1 << self.below(8);
            }
            5 if len > 0 => {
                let i = self.below(len);
                data[i] = [0x00, 0xff, 0x7f, 0x80, b'0', b'9', b'-', b'.'][self.below(8)];
            }
            6 if len > 0 => {
                // Delete a span.
                let start = self.below(len);
                let end = (start + 1 + self.below(64)).min(len);
                data.drain(start..end);
            }
            7 if len > 0 => {
                // Duplicate a span (repeats elements, sections, tensors).
                let start = self.below(len);
                let end = (start + 1 + self.below(256)).min(len);
                let span = data[start..end].to_vec();
                let at = self.below(len + 1);
                data.splice(at..at, span);
            }
            8 if len > 0 => data.truncate(self.below(len)),
            _ => {
                let at = self.below(len + 1);
                let bytes: Vec<u8> = (0..1 + self.below(8)).map(|_| self.rng.random()).collect();
                data.splice(at..at, bytes);
            }
        }
    }

    fn insert_token(&mut self, data: &mut Vec<u8>) {
        if self.tokens.is_empty() {
            return;
        }
        let token = self.tokens[self.below(self.tokens.len())];
        let at = self.below(data.len() + 1);
        data.splice(at..at, token.bytes());
    }
}

/// Byte spans of the decimal numbers in `data` (digits with an optional sign, point and
/// exponent).
pub fn number_spans(data: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < data.len() {
        if data[i].is_ascii_digit() && (i == 0 || !data[i - 1].is_ascii_alphanumeric()) {
            let start = if i > 0 && data[i - 1] == b'-' {
                i - 1
            } else {
                i
            };
            let mut end = i;
            while end < data.len()
                && (data[end].is_ascii_digit()
                    || data[end] == b'.'
                    || data[end] == b'e'
                    || data[end] == b'E'
                    || ((data[end] == b'-' || data[end] == b'+')
                        && matches!(data[end - 1], b'e' | b'E')))
            {
                end += 1;
            }
            spans.push((start, end));
            i = end;
        } else {
            i += 1;
        }
    }
    spans
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_found_with_sign_and_exponent() {
        let text = b"a = -1.5e-3, b2 = 7 [0.1, 20]";
        let spans: Vec<&[u8]> = number_spans(text)
            .into_iter()
            .map(|(s, e)| &text[s..e])
            .collect();
        assert_eq!(spans, [&b"-1.5e-3"[..], &b"7"[..], &b"0.1"[..], &b"20"[..]]);
    }

    #[test]
    fn the_same_seed_gives_the_same_mutations() {
        let input = b"x = [1, 2, 3]\ny = \"text\"\n";
        let a: Vec<_> = {
            let mut m = Mutator::new(5, TOML_TOKENS);
            (0..20).map(|_| m.mutate(input)).collect()
        };
        let mut m = Mutator::new(5, TOML_TOKENS);
        let b: Vec<_> = (0..20).map(|_| m.mutate(input)).collect();
        assert_eq!(a, b);
        assert!(a.iter().any(|m| m != input));
    }
}
